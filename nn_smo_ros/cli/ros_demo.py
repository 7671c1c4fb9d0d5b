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
The ROS demo: plant simulator and observer as separate processes on loopback.

Starts ``plant_simulator_node`` and ``observer_node`` (with the shipped gain network) for a
fixed simulated horizon, gathers the true and estimated states from their topics, prints
the estimation metrics and writes the figure of true vs estimated states.
"""
from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Dict

import numpy as np
import rclpy

from ..config import Config
from ..core.metrics import estimation_metrics
from ..experiment import headline
from ..nodes.collector import TopicCollector, ros_environment, start_node, stop_node
from ..nodes.messages import ESTIMATED_STATE, TRUE_STATE
from ..plotting import plot_estimates


def run_ros_demo(cfg: Config, config_path: Path, out: Path, rate_factor: float = 2.0,
                 horizon: float = 20.0, startup_timeout: float = 30.0) -> Dict[str, Any]:
    """Run simulator + observer for ``horizon`` simulated seconds; returns the metrics."""
    out.mkdir(parents=True, exist_ok=True)
    env = ros_environment()
    common = ["--params-file", str(config_path), "-p", "qos.reliability:=reliable",
              "-p", "qos.depth:=200",
              "-p", f"simulation.horizon:={float(horizon)}"]
    rclpy.init()
    collector = TopicCollector([TRUE_STATE, ESTIMATED_STATE])
    logs = {"observer_node": "observer.log", "plant_simulator_node": "simulator.log"}
    observer, simulator = collector.start_observed_plant(
        lambda name, args: start_node(name, args, env, out / logs[name]),
        lambda: rclpy.spin_once(collector, timeout_sec=0.05), common,
        simulator_args=["-p", f"simulator.rate_factor:={float(rate_factor)}"],
        timeout=startup_timeout)
    try:
        deadline = time.monotonic() + startup_timeout + horizon / rate_factor + 30.0
        while simulator.poll() is None and time.monotonic() < deadline:
            rclpy.spin_once(collector, timeout_sec=0.05)
            if observer.poll() is not None:
                raise RuntimeError(f"observer_node exited with {observer.returncode}; "
                                   f"see {out / 'observer.log'}")
        # Drain the estimates still in flight.
        quiet_since = time.monotonic()
        while time.monotonic() - quiet_since < 0.5:
            before = collector.count(ESTIMATED_STATE)
            rclpy.spin_once(collector, timeout_sec=0.05)
            if collector.count(ESTIMATED_STATE) != before:
                quiet_since = time.monotonic()
    finally:
        stop_node(simulator)
        observer_code = stop_node(observer)
        t, x, xhat = collector.aligned(TRUE_STATE, ESTIMATED_STATE)
        counts = {topic: collector.count(topic) for topic in collector.samples}
        collector.destroy_node()
        rclpy.try_shutdown()
    if t.size < 10:
        raise RuntimeError(f"too few estimates arrived ({counts}); see {out}/*.log")
    t = t - t[0]
    plant = cfg.plant
    metrics = estimation_metrics(t, x[None], xhat[None], plant.state_names,
                                 cfg.evaluation.transient, cfg.evaluation.threshold)
    figure = plot_estimates(t, x, xhat, plant.state_names, out / "ros_demo_estimate.png",
                            title=f"{plant.name} over ROS 2: observer_node vs true_state",
                            measured=plant.measured_states)
    return {"headline": headline(metrics), "metrics": metrics, "messages": counts,
            "matched_samples": int(t.size), "observer_exit_code": observer_code,
            "figure": str(figure), "max_abs_error_final": float(np.abs(x[-1] - xhat[-1]).max())}
