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
A node that records named-vector topics in memory, and helpers to run the executables.

Used by the ROS demo (and the integration tests) to gather the true and estimated states
and line them up by stamp.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState

from .messages import ESTIMATED_STATE, MEASURED_OUTPUT, measurement_qos, stamp_to_seconds


class TopicCollector(Node):
    """
    Subscribes to JointState topics and keeps ``(stamp, values)`` per topic.

    Subscriptions are best effort, which matches both best-effort and reliable publishers,
    unless ``reliable`` (then nothing a reliable publisher sends is dropped on the way).
    """

    def __init__(self, topics: Sequence[str], node_name: str = "nn_smo_collector",
                 depth: int = 1000, reliable: bool = False, **node_kwargs) -> None:
        super().__init__(node_name, **node_kwargs)
        self.samples: Dict[str, List[Tuple[float, np.ndarray]]] = {t: [] for t in topics}
        self.names: Dict[str, List[str]] = {}
        self.last_arrival = time.monotonic()
        self.depth = depth
        self.reliability = "reliable" if reliable else "best_effort"
        for topic in topics:
            self.add_topic(topic)

    def add_topic(self, topic: str) -> None:
        """Start recording one more topic."""
        self.samples.setdefault(topic, [])
        self.create_subscription(JointState, topic, self._callback(topic),
                                 measurement_qos(self.reliability, self.depth))

    def _callback(self, topic: str):
        def on_message(msg: JointState) -> None:
            self.samples[topic].append((stamp_to_seconds(msg.header.stamp),
                                        np.asarray(msg.position, dtype=np.float64)))
            self.names.setdefault(topic, list(msg.name))
            self.last_arrival = time.monotonic()
        return on_message

    def start_observed_plant(self, start: Callable[[str, List[str]], subprocess.Popen],
                             spin_once: Callable[[], None], common: Sequence[str],
                             observer_args: Sequence[str] = (),
                             simulator_args: Sequence[str] = (), timeout: float = 30.0
                             ) -> Tuple[subprocess.Popen, subprocess.Popen]:
        """
        Start ``observer_node``, then ``plant_simulator_node``, so that no sample is missed.

        The simulator waits for two subscribers of ``measured_output``: the observer and
        this collector, which subscribes only once it has discovered the observer's
        estimates. ``start(name, ros_args)`` launches an executable; ``spin_once()`` spins
        this collector. Returns ``(observer, simulator)``.
        """
        observer = start("observer_node", [*common, *observer_args])
        deadline = time.monotonic() + timeout
        while (self.count_publishers(ESTIMATED_STATE) < 1 and observer.poll() is None
               and time.monotonic() < deadline):
            spin_once()
        self.add_topic(MEASURED_OUTPUT)
        simulator = start("plant_simulator_node", [
            *common, *simulator_args, "-p", "simulator.wait_for_subscribers:=2",
            "-p", f"simulator.wait_timeout:={float(timeout)}"])
        return observer, simulator

    def clear(self) -> None:
        """Forget what was collected so far (the subscriptions stay)."""
        for samples in self.samples.values():
            samples.clear()

    def count(self, topic: str) -> int:
        """Messages received on ``topic``."""
        return len(self.samples[topic])

    def aligned(self, a: str, b: str) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(t, values_a, values_b)`` at the stamps both topics have, sorted by time."""
        da = {round(t, 9): v for t, v in self.samples[a]}
        db = {round(t, 9): v for t, v in self.samples[b]}
        common = sorted(set(da) & set(db))
        if not common:
            return np.zeros(0), np.zeros((0, 0)), np.zeros((0, 0))
        return (np.asarray(common), np.stack([da[t] for t in common]),
                np.stack([db[t] for t in common]))


def ros_environment(domain_id: Optional[int] = None) -> Dict[str, str]:
    """
    Confine DDS to loopback, in this process and its children; returns the child env.

    Discovery is limited to localhost and, unless a domain id is given or already set, the
    domain is derived from this process's id, so that separate runs never hear each other.
    Call it before ``rclpy.init``.
    """
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.pop("ROS_STATIC_PEERS", None)
    if domain_id is not None:
        os.environ["ROS_DOMAIN_ID"] = str(domain_id)
    os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))
    env = dict(os.environ)
    env["PYTHONUNBUFFERED"] = "1"
    return env


def executable(name: str) -> List[str]:
    """
    Command line that starts one of this package's executables.

    The console script next to this interpreter when installed, else ``python -m``.
    """
    script = Path(sys.executable).parent / name
    if script.exists():
        return [str(script)]
    module = {"observer_node": "nn_smo_ros.nodes.observer",
              "plant_simulator_node": "nn_smo_ros.nodes.plant_simulator",
              "bag_recorder": "nn_smo_ros.nodes.recorder",
              "bag_player": "nn_smo_ros.nodes.player"}[name]
    return [sys.executable, "-m", module]


def start_node(name: str, ros_args: Sequence[str], env: Dict[str, str],
               log_path: Optional[Path] = None) -> subprocess.Popen:
    """Start an executable with ``--ros-args ...``; output to ``log_path`` (or inherited)."""
    out = open(log_path, "w") if log_path else None
    return subprocess.Popen(executable(name) + ["--ros-args", *ros_args], env=env,
                            stdout=out or None, stderr=subprocess.STDOUT if out else None)


def stop_node(proc: subprocess.Popen, timeout: float = 5.0) -> int:
    """SIGINT, then SIGKILL after ``timeout``; returns the exit code."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.returncode
