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
``fleet_observer_node``: one process observing many plants of the same system.

For each plant namespace ``<ns>`` (``fleet.namespaces``, or ``fleet.count`` plants named
``/<fleet.prefix><i>``) it subscribes to ``<ns>/measured_output`` and ``<ns>/input`` and
publishes ``<ns>/estimated_state``, ``<ns>/estimated_output`` and ``<ns>/output_error``,
exactly as ``observer_node`` does for one plant. Measurements are queued as they arrive
and, every ``fleet.tick_period`` (default: the model's dt), every plant with a new one is
stepped in one batched call, its bookkeeping done in arrays over plants
(:class:`~nn_smo_ros.core.fleet.FleetObserver`); the estimate keeps the measurement's
stamp. Bad messages (as ``observer_node`` judges them, far-future
stamps included) are counted per reason and skipped, incompatible QoS is warned per
topic; ``/diagnostics`` reports totals, the batch sizes, per-tick compute time and stale
plants. Unlike ``observer_node`` it publishes nothing for a plant whose measurements stop
(no open-loop prediction during a dropout: the plant is reported stale).

Start plants in their namespaces with ``--ros-args -r __ns:=/plant0``. A fleet too large
for one process is split with ``fleet.shard:=I/N`` over N of them, on one host or several
(``launch/fleet_shards.launch.py`` starts them; :mod:`~nn_smo_ros.core.shards`).
"""
from __future__ import annotations

import re
import sys
import time
from collections import deque
from typing import List, Optional

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import JointState

from ..config import Config, ConfigError
from ..core.diagnostics import EstimatorStatistics, RejectLog, fleet_report
from ..core.fleet import FleetObserver
from ..core.online import Rejected
from ..core.shards import shard_of
from ..experiment import configured_observer
from .endpoints import EstimatePublishers
from .messages import INPUT, MEASURED_OUTPUT, diagnostic_array, from_joint_state, measurement_qos
from .parameters import declare_config
from .qos_events import subscription_callbacks
from .runner import run_node

_NAMESPACE = re.compile(r"^(/[A-Za-z][A-Za-z0-9_]*)+$")


def fleet_namespaces(cfg: Config) -> List[str]:
    """
    Return the namespaces of the plants this process observes, from ``fleet.*``.

    The fleet's list (``fleet.namespaces``, or ``fleet.count`` counted ones), then this
    shard's share of it (``fleet.shard``, :mod:`~nn_smo_ros.core.shards`). ConfigError if
    there are none or they are bad.
    """
    names = list(cfg.fleet.namespaces) or [
        f"/{cfg.fleet.prefix}{i}" for i in range(cfg.fleet.count)]
    names = ["/" + n.strip("/") for n in names]
    if not names:
        raise ConfigError("the fleet has no plants: set fleet.namespaces (e.g. ['/plant0', "
                          "'/plant1']) or fleet.count")
    bad = [n for n in names if not _NAMESPACE.match(n)]
    if bad:
        raise ConfigError(f"fleet namespaces {bad} are not valid ROS namespaces (expected "
                          "/name or /a/b, names starting with a letter)")
    duplicated = sorted({n for n in names if names.count(n) > 1})
    if duplicated:
        raise ConfigError(f"fleet namespaces {duplicated} are listed twice")
    try:
        mine = shard_of(names, cfg.fleet.shard)
    except ValueError as err:
        raise ConfigError(str(err)) from None
    if not mine:
        raise ConfigError(f"fleet.shard '{cfg.fleet.shard}' has no plant: the fleet has "
                          f"only {len(names)}")
    return mine


class FleetObserverNode(Node):
    """Fleet observer node (see the module docstring)."""

    def __init__(self, node_name: str = "fleet_observer", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        self.cfg: Config = declare_config(self, "fleet_observer_node")
        cfg = self.cfg
        self.plant = cfg.plant
        built = configured_observer(cfg, self.get_logger().warn)
        settings, watch, self.model_id = built.settings, built.model_watch, built.model_id
        self.namespaces = fleet_namespaces(cfg)
        self.fleet = FleetObserver(built.observer, cfg.xhat0, len(self.namespaces),
                                   **cfg.online_policies())
        in_qos = measurement_qos(cfg.qos.reliability, cfg.qos.depth)
        self.publishers_by_plant = []
        self.stats = EstimatorStatistics()  # shared with observer_node, as its diagnostics
        self.reject_log = RejectLog()
        qos_incompatible = self.stats.qos_incompatible  # per topic, warned and counted
        for i, ns in enumerate(self.namespaces):
            topic = f"{ns}/{MEASURED_OUTPUT}"
            self.create_subscription(JointState, topic,
                                     lambda msg, i=i: self._on_measurement(i, msg), in_qos,
                                     event_callbacks=subscription_callbacks(
                                         self, topic, in_qos, qos_incompatible))
            if self.plant.p:
                topic = f"{ns}/{INPUT}"
                self.create_subscription(JointState, topic,
                                         lambda msg, i=i: self._on_input(i, msg), in_qos,
                                         event_callbacks=subscription_callbacks(
                                             self, topic, in_qos, qos_incompatible))
            self.publishers_by_plant.append(EstimatePublishers(
                self, self.plant, cfg.qos.depth, qos_incompatible, prefix=ns))
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.pending: list = []   # (plant index, stamp s, values, incoming header)
        self.last_arrival = np.full(len(self.namespaces), np.nan)  # monotonic s
        self.batch_sizes = deque(maxlen=2000)
        period = cfg.fleet.tick_period or settings.dt
        self.create_timer(period, self._tick)
        self.create_timer(cfg.observer.diagnostics_period, self._publish_diagnostics)
        self.get_logger().info(
            f"observing {len(self.namespaces)} plants {self.namespaces[:3]}"
            f"{' ...' if len(self.namespaces) > 3 else ''} of {self.plant!r}, mode "
            f"'{cfg.observer.mode}' ({built.description}), model "
            f"{watch.path if watch else 'none'}, "
            f"{'per-plant' if self.fleet.filters else 'batched'} {self.fleet.backend} step "
            f"every {period} s")

    def _reject(self, reason: str, detail: str, topic: str) -> None:
        self.stats.rejected[reason] += 1
        message = self.reject_log.message(topic, reason, detail)
        if message:
            self.get_logger().warn(message)

    def _on_input(self, index: int, msg: JointState) -> None:
        try:
            _, u = from_joint_state(msg, self.plant.input_names)
            self.fleet.set_input(index, u)
        except Rejected as r:
            self._reject(r.reason, r.detail, f"{self.namespaces[index]}/{INPUT}")

    def _on_measurement(self, index: int, msg: JointState) -> None:
        try:
            t, y = from_joint_state(msg, self.plant.output_names)
            self.fleet.plants[index].check_far_future(
                t, self.get_clock().now().nanoseconds * 1e-9,
                self.cfg.observer.future_tolerance)
        except Rejected as r:
            self._reject(r.reason, r.detail, f"{self.namespaces[index]}/{MEASURED_OUTPUT}")
            return
        self.pending.append((index, t, y, msg.header))
        self.last_arrival[index] = time.monotonic()

    def _tick(self) -> None:
        if not self.pending:
            return
        start = time.perf_counter()
        batch, self.pending = self.pending, []
        index, stamps, values, headers = zip(*batch)
        result = self.fleet.update_batch(np.array(index), np.array(stamps), np.stack(values))
        for j, rejected in result.rejected.items():
            self._reject(rejected.reason, rejected.detail,
                         f"{self.namespaces[index[j]]}/{MEASURED_OUTPUT}")
        for j in np.flatnonzero(result.accepted).tolist():
            self.publishers_by_plant[index[j]].publish(headers[j], result.published(j))
        self.stats.accepted += int(result.accepted.sum())
        for event, count in result.event_counts().items():
            if event not in ("ok", "first"):
                self.stats.events[event] += count
        self.batch_sizes.append(len(batch))
        self.stats.tick(start)

    def _publish_diagnostics(self) -> None:
        report = fleet_report(self.stats, self.namespaces, self.last_arrival,
                              self.cfg.observer.stale_after, self.batch_sizes,
                              self.fleet.backend)
        self.pub_diag.publish(diagnostic_array(
            report, f"{self.get_name()}: fleet state observer", self.model_id,
            self.get_clock().now().to_msg()))


def main(args: Optional[List[str]] = None) -> int:
    """Console-script entry point: ``fleet_observer_node [--ros-args ...]``."""
    return run_node(FleetObserverNode, "fleet_observer", args)


if __name__ == "__main__":
    sys.exit(main())
