# Copyright 2026 nn_smo_ros maintainers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
Integration-test harness.

Real node executables as subprocesses, a test node in its own rclpy context, and waiting
on topics with timeouts (never fixed sleeps).
"""
import time
from pathlib import Path
from typing import Callable, List

import rclpy
from rclpy.context import Context
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor

from nn_smo_ros.nodes.collector import TopicCollector, ros_environment, start_node, stop_node

REPO = Path(__file__).resolve().parent.parent


class RosHarness:
    """Starts nodes, collects their topics, and cleans everything up."""

    def __init__(self, tmp_path: Path, topics: List[str], reliable: bool = False,
                 depth: int = 1000) -> None:
        self.tmp_path = tmp_path
        self.env = ros_environment()  # loopback only, this process's domain (conftest)
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = TopicCollector(topics, node_name="test_harness", reliable=reliable,
                                   depth=depth, context=self.context)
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

    def start_observer(self, *ros_args: str, tag: str = "observer", node: str = "observer",
                       estimates_matched: bool = True, timeout: float = 60.0):
        """
        Start ``observer_node`` (``node`` its name) with /diagnostics every 0.2 s.

        Wait until they say it is ready and, if ``estimates_matched``, that it has matched this
        harness's reader of ``estimated_state`` on its own side (seeing its publisher from
        here is not enough). Returns ``(process, Diagnostics)``.
        """
        diag = Diagnostics(self, node)
        proc = self.start("observer_node", *ros_args, "-p", "observer.diagnostics_period:=0.2",
                          *(["-r", f"__node:={node}"] if node != "observer" else []), tag=tag)

        def ready():
            latest = diag.latest()
            return latest.get("ready") == "true" and (
                not estimates_matched or int(latest.get("subscribers.estimated_state", 0)) >= 1)
        self.spin_until(lambda: ready() or proc.poll() is not None, timeout, f"{node} to be ready")
        assert proc.poll() is None, self.log(tag)
        return proc, diag

    def log(self, tag: str) -> str:
        return self.procs[tag][1].read_text()

    def logs(self) -> str:
        return "\n".join(f"--- {tag} (exit {p.poll()}) ---\n{log.read_text()}"
                         for tag, (p, log) in self.procs.items())

    def spin_until(self, predicate: Callable[[], bool], timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline:
                raise AssertionError(
                    f"timed out after {timeout} s waiting for {what}\n{self.logs()}")
            self.executor.spin_once(timeout_sec=0.02)

    def call(self, client, request, timeout: float = 20.0, what: str = "a service"):
        """
        Call a service, re-sending if no answer comes within 2 s.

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


class Diagnostics:
    """The observer's /diagnostics as they arrive: ``latest()`` key -> value."""

    def __init__(self, ros, node_name="observer"):
        self.arrays = []
        self.prefix = f"{node_name}: "
        ros.node.create_subscription(DiagnosticArray, "/diagnostics", self.arrays.append, 100)

    def statuses(self):
        return [s for a in self.arrays for s in a.status if s.name.startswith(self.prefix)]

    def latest(self):
        st = self.statuses()
        return {kv.key: kv.value for kv in st[-1].values} if st else {}

    def latest_status(self):
        st = self.statuses()
        return st[-1] if st else None
