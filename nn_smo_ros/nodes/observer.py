"""``observer_node``: the learned sliding-mode observer, one step per measurement.

Subscribes to ``measured_output`` and ``input`` (sensor_msgs/JointState, named as in the
plant definition); for each accepted measurement publishes ``estimated_state`` (x̂),
``estimated_output`` (ŷ = h(x̂)) and ``output_error`` (s = y − ŷ), stamped as the
measurement, then steps the observer (:mod:`nn_smo_ros.core.observer`). The decisions are
the core's (:mod:`~nn_smo_ros.core.online`: inputs by stamp, bad messages and stamps,
gaps and time jumps; :mod:`~nn_smo_ros.core.dropout`: open-loop prediction while the
sensor is silent); ``docs/observer_policies.md`` says what each does. ``~/reset``
(std_srvs/Trigger) re-initialises the estimate; ``/diagnostics`` reports rates, compute
time, rejections, the model, and ``ready`` with the endpoints the node has matched.
"""
from __future__ import annotations

import copy
import sys
import time
from typing import List, Optional

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_services_default
from rcl_interfaces.msg import SetParametersResult
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from ..config import Config, ConfigError
from ..core.diagnostics import EstimatorStatistics, ObserverStatus, RejectLog
from ..core.dropout import DropoutPrediction
from ..core.model_file import ModelFileWatch
from ..core.observer import MODES, Observer
from ..core.online import (MeasurementQueue, OnlineObserver, PublisherPolicy, Rejected,
                           StampGate)
from ..experiment import load_configured_model
from .messages import (ESTIMATED_OUTPUT, ESTIMATED_STATE, INPUT, MEASURED_OUTPUT, OUTPUT_ERROR,
                       diagnostic_array, estimate_qos, from_joint_state, measurement_qos,
                       to_joint_state)
from .parameters import ROS_OWN_PARAMETERS, declare_config
from .qos_events import endpoint_nodes, publisher_callbacks, subscription_callbacks
from .runner import run_node

#: Parameters that may change while the node runs; the rest need a restart.
RUNTIME_PARAMETERS = ("observer.k0", "observer.alpha", "observer.boundary_layer")


class ObserverNode(Node):
    """Observer node (see the module docstring)."""

    def __init__(self, node_name: str = "observer", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        self.cfg: Config = declare_config(self, "observer_node")
        cfg = self.cfg
        self.plant = cfg.plant
        settings = cfg.observer_settings()
        gain_network, self.model_watch, self.model_id = None, None, "none"
        if MODES[settings.mode][0]:
            gain_network, path, sha256 = load_configured_model(cfg, settings)
            self.model_watch = ModelFileWatch(path, sha256)
            self.model_id = f"{path.name} sha256:{sha256[:12]}"
        self.observer = Observer(self.plant, settings, gain_network)
        self.online = OnlineObserver(self.observer, cfg.xhat0, cfg["observer.max_gap"],
                                     cfg["observer.gap_policy"], cfg["observer.backward_reset"],
                                     fast_path=cfg["observer.fast_path"])
        if cfg["observer.fast_path"] and self.online.backend != "numpy":
            self.get_logger().warn(f"NumPy fast path not used, stepping through torch: "
                                   f"{self.online.fast_path_problem}")
        self.online.warm_up()
        gate = StampGate(max(cfg["observer.time_jump"], 5 * settings.dt),
                         cfg["observer.backward_reset"], cfg["observer.time_jump_confirm"])
        self.queue = MeasurementQueue(self.online, gate, cfg["observer.input_wait"],
                                      self._use_measurement, self._refuse_outlier)
        self.dropout = DropoutPrediction(self.online, cfg["observer.predict_after"])
        self.stats = EstimatorStatistics()
        exclusive = cfg["observer.publisher_policy"] == "exclusive"
        self.publisher_policy = PublisherPolicy(exclusive, self.publisher_names)
        self.status = ObserverStatus(self.stats, self.dropout, self.queue,
                                     [MEASURED_OUTPUT] + ([INPUT] if self.plant.p else []),
                                     cfg["observer.stale_after"], exclusive)
        self.reject_log = RejectLog()
        if self.observer.bounds.active:
            self.get_logger().info(f"estimate saturated to observer.estimate_lower = "
                                   f"{list(self.observer.bounds.lower)}, estimate_upper = "
                                   f"{list(self.observer.bounds.upper)}")
        # Subscribed before anything is advertised: whoever sees estimated_state can rely
        # on the observer listening already (and on /diagnostics saying 'ready').
        qos = measurement_qos(cfg["qos.reliability"], cfg["qos.depth"])
        self.subscriptions_in = [self.create_subscription(
            JointState, topic, callback, qos, event_callbacks=subscription_callbacks(
                self, topic, qos, self.stats.qos_incompatible, self._on_publishers_matched))
            for topic, callback in ((MEASURED_OUTPUT, self._on_measurement),
                                    (INPUT, self._on_input))[:2 if self.plant.p else 1]]
        self.input_topics = [sub.topic_name for sub in self.subscriptions_in]  # resolved once
        out_qos = estimate_qos(cfg["qos.depth"])
        self.pub_x, self.pub_y, self.pub_s = (
            self.create_publisher(JointState, topic, out_qos, event_callbacks=publisher_callbacks(
                self, topic, out_qos, self.stats.qos_incompatible))
            for topic in (ESTIMATED_STATE, ESTIMATED_OUTPUT, OUTPUT_ERROR))
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        # A deep request queue: the default (10) dropped 79-90 of 100 back-to-back calls.
        reset_qos = copy.copy(qos_profile_services_default)
        reset_qos.depth = 1000
        self.create_service(Trigger, "~/reset", self._on_reset, qos_profile=reset_qos)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.create_timer(cfg["observer.diagnostics_period"], self._publish_diagnostics)
        if self.queue.input_wait > 0:  # releases measurements whose input wait ran out
            self.create_timer(self.queue.input_wait, lambda: self.queue.poll(time.monotonic()))
        if cfg["observer.predict_after"] > 0:  # at the model rate on the node's clock
            self.create_timer(settings.dt, self._predict_tick)
        self.get_logger().info(
            f"observing {self.plant!r} in mode '{settings.mode}' (K0 = {settings.k0}, "
            f"alpha = {settings.alpha}, dt = {settings.dt} s, {settings.integrator}), model "
            f"{self.model_watch.path if self.model_watch else 'none'}, {self.online.backend} step")

    def _reject(self, reason: str, detail: str, topic: str) -> None:
        self.stats.rejected[reason] += 1
        self.status.rejected_on[topic] += 1
        message = self.reject_log.message(topic, reason, detail)
        if message:
            self.get_logger().warn(message)

    def _on_publishers_matched(self, topic: str, count: int) -> None:
        warning = self.publisher_policy.matched(topic, count)
        if warning:
            self.get_logger().warn(warning)

    def publisher_names(self, topic: str) -> str:
        """The nodes publishing on ``topic``, for logs and diagnostics."""
        return ", ".join(endpoint_nodes(self.get_publishers_info_by_topic(topic))) or \
            "not discovered yet"

    def _refused_for_publishers(self, topic: str, resolved: str) -> bool:
        refusal = self.publisher_policy.refusal(resolved)
        if refusal:
            self._reject("multiple_publishers", refusal, topic)
        return refusal is not None

    def _on_input(self, msg: JointState) -> None:
        if self._refused_for_publishers(INPUT, self.input_topics[-1]):
            return
        try:
            t, u = from_joint_state(msg, self.plant.input_names)
            self.queue.input(u, t, time.monotonic())
        except Rejected as r:
            self._reject(r.reason, r.detail, INPUT)

    def _on_measurement(self, msg: JointState) -> None:
        if self._refused_for_publishers(MEASURED_OUTPUT, self.input_topics[0]):
            return
        now = self.get_clock().now().nanoseconds
        try:
            t, y = from_joint_state(msg, self.plant.output_names)
            self.online.check_far_future(t, now * 1e-9, self.cfg["observer.future_tolerance"])
        except Rejected as r:
            self._reject(r.reason, r.detail, MEASURED_OUTPUT)
            return
        # Used now, or once its input has come (observer.input_wait), or once its stamp
        # is confirmed (observer.time_jump): MeasurementQueue calls _use_measurement.
        self.queue.measurement(t, y, (msg, now), time.monotonic())

    def _refuse_outlier(self, t: float, item) -> None:
        base = self.online.t_last
        self._reject("stamp_outlier", f"stamp {t:.6f} s is "
                     f"{'?' if base is None else f'{t - base:+.3f}'} s from the time base and "
                     "the measurements after it did not confirm it (observer.time_jump, "
                     "observer.time_jump_confirm)", MEASURED_OUTPUT)

    def _publish(self, pubs, header, values, stamp=None) -> None:
        names = (self.plant.state_names, self.plant.output_names, self.plant.output_names)
        for pub, n, v in zip(pubs, names, values):
            # Nobody listening: no message build and serialisation (each ~0.1 ms in rclpy).
            if pub.get_subscription_count() == 0:
                continue
            out = to_joint_state(0.0, n, v, header.frame_id)
            out.header.stamp = stamp or header.stamp
            pub.publish(out)

    def _use_measurement(self, t: float, y: np.ndarray, item) -> None:
        """One measurement ``y`` (m,) at ``t`` (s) that MeasurementQueue released; ``item``
        is ``(message, node clock at its arrival in ns)``."""
        msg, arrived_ns = item
        start = time.perf_counter()
        try:
            update = self.online.update(t, y)
        except Rejected as r:
            self._reject(r.reason, r.detail, MEASURED_OUTPUT)
            return
        resumed = self.dropout.measured(arrived_ns)
        if resumed:
            self.get_logger().info(resumed)
        self.last_header = msg.header  # stamp and frame of open-loop predictions
        self._publish((self.pub_x, self.pub_y, self.pub_s), msg.header,
                      (update.xhat, update.yhat, update.s))
        self.stats.accepted += 1
        self.status.measured(update, self.observer.bounds.at_bound(update.xhat))
        if update.event not in ("ok", "first"):
            self.stats.events[update.event] += 1
            steps = (f" ({update.predicted_steps} predicted steps)"
                     if update.predicted_steps else "")
            self.get_logger().warn(f"{update.event} at t = {t:.3f} s{steps}",
                                   throttle_duration_sec=1.0)
        self.stats.tick(start)

    def _predict_tick(self) -> None:
        """Timer at the model rate: publish the open-loop estimate during a dropout."""
        preview, warning = self.dropout.due(self.get_clock().now().nanoseconds)
        if preview is not None:
            # Whole steps after the last stamp, in integer ns (a float of epoch seconds
            # resolves only about 0.2 us).
            stamp = self.last_header.stamp
            ns = (stamp.sec * 1_000_000_000 + stamp.nanosec
                  + preview.steps * int(round(self.online.dt * 1e9)))
            out_stamp = copy.copy(stamp)
            out_stamp.sec, out_stamp.nanosec = divmod(ns, 1_000_000_000)
            self._publish((self.pub_x, self.pub_y), self.last_header,
                          (preview.xhat, preview.yhat), out_stamp)
        if warning:
            self.get_logger().warn(warning)

    def _on_reset(self, request, response):
        self.online.reset()
        self.queue.gate.pending.clear()  # held stamps belonged to the old estimate
        self.dropout.reset()
        self.stats.events["service_reset"] += 1
        response.success = True
        response.message = f"estimate re-initialised to xhat0 = {self.cfg.xhat0}"
        self.get_logger().info(response.message)
        return response

    def _on_set_parameters(self, params: List[Parameter]) -> SetParametersResult:
        changes = {}
        for p in params:
            if p.name in ROS_OWN_PARAMETERS:  # e.g. use_sim_time: rclpy's time source acts
                continue
            if p.name not in RUNTIME_PARAMETERS:
                return SetParametersResult(
                    successful=False,
                    reason=f"'{p.name}' cannot change at run time (restart the node); "
                           f"these can: {list(RUNTIME_PARAMETERS)}")
            changes[p.name] = p.value
        try:
            new_cfg = self.cfg.with_overrides(changes)
            settings = new_cfg.observer_settings()
        except ConfigError as err:
            return SetParametersResult(successful=False, reason=str(err))
        st = self.observer.settings
        st.k0, st.alpha, st.boundary_layer = settings.k0, settings.alpha, settings.boundary_layer
        self.cfg = new_cfg
        return SetParametersResult(successful=True)

    def _publish_diagnostics(self) -> None:
        if self.model_watch is not None:
            warning = self.model_watch.check()
            if warning:
                self.get_logger().warn(warning)
        endpoints = {
            **{f"subscribers.{pub.topic_name.lstrip('/')}": str(pub.get_subscription_count())
               for pub in (self.pub_x, self.pub_y, self.pub_s)},
            **{f"publishers.{sub.topic_name.lstrip('/')}":
               str(self.count_publishers(sub.topic_name)) for sub in self.subscriptions_in}}
        info = {"model": self.model_id,
                "plant": f"{self.plant.name} (y = {', '.join(self.plant.output_names)})",
                "mode": self.observer.settings.mode, "step_backend": self.online.backend}
        model_state = self.model_watch.state if self.model_watch else None
        report = self.status.report(self.publisher_policy.count, self.publisher_names,
                                    endpoints, model_state, info)
        self.pub_diag.publish(diagnostic_array(report, f"{self.get_name()}: state observer",
                                               self.model_id, self.get_clock().now().to_msg()))


def main(args: Optional[List[str]] = None) -> int:
    """Console-script entry point: ``observer_node [--ros-args ...]``."""
    return run_node(ObserverNode, "observer", args)


if __name__ == "__main__":
    sys.exit(main())
