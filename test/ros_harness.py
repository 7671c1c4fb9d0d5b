"""Integration-test harness: real node executables as subprocesses, a test node in its own
rclpy context, and waiting on topics with timeouts (never fixed sleeps)."""
import time
from pathlib import Path
from typing import Callable, List

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor

from nn_smo_ros.nodes.collector import TopicCollector, ros_environment, start_node, stop_node

REPO = Path(__file__).resolve().parent.parent


class RosHarness:
    """Starts nodes, collects their topics, and cleans everything up."""

    def __init__(self, tmp_path: Path, topics: List[str], reliable: bool = False) -> None:
        self.tmp_path = tmp_path
        self.env = ros_environment()  # loopback only, this process's domain (conftest)
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = TopicCollector(topics, node_name="test_harness", reliable=reliable,
                                   context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.procs = {}

    def start(self, name: str, *ros_args: str, tag: str = ""):
        log = self.tmp_path / f"{tag or name}.log"
        proc = start_node(name, list(ros_args), self.env, log)
        self.procs[tag or name] = (proc, log)
        return proc

    def start_observed_plant(self, common, observer_args=(), simulator_args=()):
        """Observer, then simulator, with the collector's no-sample-missed handshake."""
        return self.node.start_observed_plant(
            lambda name, args: self.start(name, *args),
            lambda: self.executor.spin_once(timeout_sec=0.02), common, observer_args,
            simulator_args)

    def log(self, tag: str) -> str:
        return self.procs[tag][1].read_text()

    def logs(self) -> str:
        return "\n".join(f"--- {tag} (exit {p.poll()}) ---\n{log.read_text()}"
                         for tag, (p, log) in self.procs.items())

    def spin_until(self, predicate: Callable[[], bool], timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out after {timeout} s waiting for {what}\n{self.logs()}")
            self.executor.spin_once(timeout_sec=0.02)

    def call(self, client, request, timeout: float = 20.0, what: str = "a service"):
        """Call a service, re-sending if no answer comes within 2 s.

        A client can see the server before the server's reply path is matched (a known
        DDS discovery race), and then the first request's reply never arrives.
        """
        self.spin_until(client.service_is_ready, timeout, f"{what} to be available")
        deadline = time.monotonic() + timeout
        while True:
            future = client.call_async(request)
            resend = min(time.monotonic() + 2.0, deadline)
            while not future.done() and time.monotonic() < resend:
                self.executor.spin_once(timeout_sec=0.02)
            if future.done():
                return future.result()
            client.remove_pending_request(future)
            if time.monotonic() >= deadline:
                raise AssertionError(f"no reply from {what} within {timeout} s\n{self.logs()}")

    def wait_exit(self, tag: str, timeout: float) -> int:
        proc = self.procs[tag][0]
        self.spin_until(lambda: proc.poll() is not None, timeout, f"{tag} to exit")
        return proc.returncode

    def stop_all(self) -> None:
        """Stop every process started so far (their logs stay readable)."""
        for proc, _ in self.procs.values():
            stop_node(proc)

    def close(self) -> None:
        self.stop_all()
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)
