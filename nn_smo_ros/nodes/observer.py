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
``observer_node``: the learned sliding-mode observer, one step per measurement.

For each accepted ``measured_output`` (with its ``input``; sensor_msgs/JointState) it
publishes ``estimated_state``, ``estimated_output`` and ``output_error``, stamped as the
measurement; in ``observer.mode: riccati`` the estimate is the filtered x̂(k|k). Every
decision is the core's (:mod:`~.core.online`, :mod:`~.core.dropout`,
:mod:`~.core.diagnostics`; ``docs/nodes.md``, ``docs/observer_policies.md``). ``~/reset``
re-initialises the estimate; ``/diagnostics`` reports rates, compute time, rejections,
the model, and ``ready`` with the matched endpoints.
"""
from __future__ import annotations

import sys
import time
from typing import List, Optional

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.parameter import Parameter
from rcl_interfaces.msg import SetParametersResult
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from ..config import Config
from ..core.diagnostics import EstimatorStatistics, ObserverStatus
from ..core.dropout import DropoutPrediction
from ..core.online import MeasurementQueue, OnlineObserver, Rejected
from ..experiment import configured_observer
from .endpoints import EstimatePublishers, MeasurementSubscriptions
from .messages import (INPUT, MEASURED_OUTPUT, diagnostic_array, from_joint_state, service_qos,
                       stamp_after)
from .parameters import declare_config, runtime_update
from .runner import run_node

#: Parameters that may change while the node runs; the rest need a restart.
RUNTIME_PARAMETERS = ("observer.k0", "observer.alpha", "observer.boundary_layer")


class ObserverNode(Node):
    """Observer node (see the module docstring)."""

    def __init__(self, node_name: str = "observer", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        self.cfg: Config = declare_config(self, "observer_node")
        cfg, self.plant = self.cfg, self.cfg.plant
        built = configured_observer(cfg, self.get_logger().warn)
        self.observer, self.model_watch, self.model_id = (built.observer, built.model_watch,
                                                          built.model_id)
        self.online = OnlineObserver(self.observer, cfg.xhat0, **cfg.online_policies())
        if cfg.observer.fast_path and self.online.backend != "numpy":
            self.get_logger().warn(f"NumPy fast path not used, stepping through torch: "
                                   f"{self.online.fast_path_problem}")
        self.online.warm_up()
        self.queue = MeasurementQueue(
            self.online, cfg.stamp_gate(self.online.dt), cfg.observer.input_wait,
            self._use_measurement,
            lambda t, item, detail: self._reject("stamp_outlier", detail, MEASURED_OUTPUT),
            self._take_pending_inputs)
        self.dropout = DropoutPrediction(self.online, cfg.observer.predict_after)
        self.stats = EstimatorStatistics()
        # Subscribed before anything is advertised: whoever sees estimated_state can rely
        # on the observer listening already (and on /diagnostics saying 'ready').
        self.inputs = MeasurementSubscriptions(
            self, self.plant, cfg.qos.reliability, cfg.qos.depth,
            cfg.observer.publisher_policy == "exclusive", self.stats.qos_incompatible,
            self._on_measurement, self._on_input, self.get_logger().warn)
        self.status = ObserverStatus(self.stats, self.dropout, self.queue, self.inputs.topics,
                                     cfg.observer.stale_after, self.inputs.policy)
        self.estimates = EstimatePublishers(self, self.plant, cfg.qos.depth,
                                            self.stats.qos_incompatible)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_service(Trigger, "~/reset", self._on_reset, qos_profile=service_qos())
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.create_timer(cfg.observer.diagnostics_period, self._publish_diagnostics)
        if self.queue.input_wait > 0:  # releases measurements whose input wait ran out
            self.create_timer(self.queue.input_wait, lambda: self.queue.poll(time.monotonic()))
        if cfg.observer.predict_after > 0:  # at the model rate on the node's clock
            self.create_timer(self.online.dt, self._predict_tick)
        self.info = {"model": self.model_id, "mode": cfg.observer.mode,  # for /diagnostics
                     "plant": f"{self.plant.name} (y = {', '.join(self.plant.output_names)})",
                     "step_backend": self.online.backend}
        self.get_logger().info(built.summary(cfg.observer.mode, self.online.backend))

    def _reject(self, reason: str, detail: str, topic: str) -> None:
        if message := self.status.rejected(reason, detail, topic):
            self.get_logger().warn(message)

    def _on_input(self, msg: JointState, release: bool = True) -> None:
        if refusal := self.inputs.refusal(INPUT):
            return self._reject("multiple_publishers", refusal, INPUT)
        try:
            t, u = from_joint_state(msg, self.plant.input_names)
            self.queue.input(u, t, time.monotonic() if release else None)
        except Rejected as r:
            self._reject(r.reason, r.detail, INPUT)

    def _take_pending_inputs(self) -> None:
        # A starved node may run a later measurement's callback (or the wait timer) while
        # the input a waiting measurement needs sits received, next in the executor's queue.
        for msg in self.inputs.take_pending(INPUT):
            self._on_input(msg, release=False)

    def _on_measurement(self, msg: JointState) -> None:
        if refusal := self.inputs.refusal(MEASURED_OUTPUT):
            return self._reject("multiple_publishers", refusal, MEASURED_OUTPUT)
        now = self.get_clock().now().nanoseconds
        try:
            t, y = from_joint_state(msg, self.plant.output_names)
            self.online.check_far_future(t, now * 1e-9, self.cfg.observer.future_tolerance)
        except Rejected as r:
            self._reject(r.reason, r.detail, MEASURED_OUTPUT)
            return
        # Used now, or once its input has come (observer.input_wait), or once its stamp
        # is confirmed (observer.time_jump): MeasurementQueue calls _use_measurement.
        self.queue.measurement(t, y, (msg, now), time.monotonic())

    def _use_measurement(self, t: float, y: np.ndarray, item) -> None:
        """Use ``y`` (m,) at ``t`` (s), released by the queue; ``item``: (message, arrival ns)."""
        msg, arrived_ns = item
        start = time.perf_counter()
        try:
            update = self.online.update(t, y)
        except Rejected as r:
            self._reject(r.reason, r.detail, MEASURED_OUTPUT)
            return
        if resumed := self.dropout.measured(arrived_ns, round(t * 1e9)):
            self.get_logger().info(resumed)
        self.last_header = msg.header  # stamp and frame of open-loop predictions
        self.estimates.publish(msg.header, update.published())
        if event := self.status.measured(update, self.observer.bounds.at_bound(update.xhat)):
            self.get_logger().warn(event, throttle_duration_sec=1.0)
        self.stats.tick(start)

    def _predict_tick(self) -> None:
        """Timer at the model rate: publish the open-loop estimate during a dropout."""
        # A starved node may run this timer while measurements sit received, next in the
        # executor's queue, or wait in self.queue for their input: neither is a dropout,
        # and a prediction published over them would go out stamped after them.
        for msg in self.inputs.take_pending(MEASURED_OUTPUT):
            self._on_measurement(msg)
        if self.queue.waiting:
            return
        preview, warning = self.dropout.due(self.get_clock().now().nanoseconds)
        if preview is not None:  # stamped whole model steps after the last measurement
            self.estimates.publish(self.last_header, (preview.xhat, preview.yhat), stamp_after(
                self.last_header.stamp, preview.steps, self.online.dt))
        if warning:
            self.get_logger().warn(warning)

    def _on_reset(self, request, response):
        self.queue.reset()
        self.dropout.reset()
        self.stats.events["service_reset"] += 1
        response.success, response.message = True, ("estimate re-initialised to xhat0 = "
                                                    f"{self.cfg.xhat0}")
        self.get_logger().info(response.message)
        return response

    def _on_set_parameters(self, params: List[Parameter]) -> SetParametersResult:
        new_cfg, reason = runtime_update(self.cfg, params, RUNTIME_PARAMETERS,
                                         Config.smc_settings_at_run_time)
        if new_cfg is not None and new_cfg is not self.cfg:  # else refused, or ROS's own
            self.observer.settings.take_smc_constants(new_cfg.smc_settings_at_run_time())
            self.cfg = new_cfg
        return SetParametersResult(successful=new_cfg is not None, reason=reason)

    def _publish_diagnostics(self) -> None:
        watch = self.model_watch
        if watch is not None and (warning := watch.check()):
            self.get_logger().warn(warning)
        endpoints = {**self.estimates.subscriber_counts(), **self.inputs.publisher_counts()}
        report = self.status.report(endpoints, watch.state if watch else None, self.info)
        self.pub_diag.publish(diagnostic_array(report, f"{self.get_name()}: state observer",
                                               self.model_id, self.get_clock().now().to_msg()))


def main(args: Optional[List[str]] = None) -> int:
    """Console-script entry point: ``observer_node [--ros-args ...]``."""
    return run_node(ObserverNode, "observer", args)


if __name__ == "__main__":
    sys.exit(main())
