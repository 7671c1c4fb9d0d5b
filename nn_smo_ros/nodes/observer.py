"""``observer_node``: the learned sliding-mode observer, one step per measurement.

Subscribes to ``measured_output`` and ``input`` (sensor_msgs/JointState, named as in the
plant definition). For each accepted measurement it publishes, stamped with the
measurement's stamp:

* ``estimated_state``: ``xhat`` at that time
* ``estimated_output``: ``yhat = h(xhat)``
* ``output_error``: ``s = y - yhat``

and then steps the observer (network gain + adaptive SMC, :mod:`nn_smo_ros.core.observer`).
Inputs are matched to measurements by stamp: each measurement uses the input in force at
its stamp (zero-order hold by stamp), waiting up to ``observer.input_wait`` for it. Bad
messages (NaN/Inf, wrong length or names; zero, negative, unnormalised, repeated,
backwards or far-future stamps) are counted, logged (throttled) and skipped; they never
touch the estimate. A stamp far off the time base is used only once
``observer.time_jump_confirm`` measurements confirm it (else ``stamp_outlier``). More
than one publisher on an input topic is a WARN (``observer.publisher_policy``).
``~/reset`` (std_srvs/Trigger) re-initialises the estimate; ``/diagnostics`` reports
rates, per-tick compute time, rejections, the model, and ``ready`` with the endpoints the
node has matched.

Faults it reports rather than dies of (``docs/faults.md``): a sensor dropout (after
``observer.predict_after`` s without a measurement it publishes open-loop predicted
``estimated_state`` / ``estimated_output`` at the model rate, up to ``observer.max_gap``,
and ``/diagnostics`` says stale), a publisher or subscriber with incompatible QoS
(warned, counted), and the model file changing on disk (warned once; the loaded model
stays in use).
"""
from __future__ import annotations

import copy
import os
import sys
import time
from collections import Counter, deque
from pathlib import Path
from typing import List, Optional, Tuple

import numpy as np
import torch
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_services_default
from rcl_interfaces.msg import SetParametersResult
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from ..config import Config, ConfigError, resolve_share_file
from ..core.model_file import ModelFileError, check_model, load_model_file, sha256_of
from ..core.observer import MODES, Observer
from ..core.online import REJECT_REASONS, MeasurementQueue, OnlineObserver, Rejected, StampGate
from .messages import (ESTIMATED_OUTPUT, ESTIMATED_STATE, INPUT, MEASURED_OUTPUT, OUTPUT_ERROR,
                       estimate_qos, from_joint_state, measurement_qos, to_joint_state)
from .qos_events import endpoint_nodes, publisher_callbacks, subscription_callbacks
from .parameters import ROS_OWN_PARAMETERS, declare_config
from .runner import run_node

#: Parameters that may change while the node runs; the rest need a restart.
RUNTIME_PARAMETERS = ("observer.k0", "observer.alpha", "observer.boundary_layer")


def load_configured_model(cfg: Config, settings) -> Tuple[torch.nn.Module, Path, str]:
    """The gain network named by ``observer.model``, from that path only (or the package's
    ``share/nn_smo_ros/models``), its SHA-256 checked against ``observer.model_sha256`` when
    set and its metadata against the configured plant, before anything is used. Returns
    ``(module, path, sha256 of the bytes loaded)``.

    Raises ModelFileError naming the file and what is wrong.
    """
    name = cfg["observer.model"]
    if not name:
        raise ModelFileError(f"observer mode '{settings.mode}' needs observer.model "
                             "(a model file path or a name under share/nn_smo_ros/models)")
    try:
        path = resolve_share_file(name, "models")
    except ConfigError as err:
        raise ModelFileError(f"model file not found: {err}") from None
    loaded = load_model_file(path, cfg["observer.model_sha256"])
    check_model(loaded.metadata, cfg.plant, settings.dt, settings.integrator,
                source=f"model file '{path}'")
    return loaded.module, path, loaded.sha256


class ObserverNode(Node):
    """Observer node (see the module docstring)."""

    def __init__(self, node_name: str = "observer", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        self.cfg: Config = declare_config(self)
        cfg = self.cfg
        self.plant = cfg.plant
        settings = cfg.observer_settings()
        self.model_path: Optional[Path] = None
        self.model_id = "none"
        gain_network = None
        if MODES[settings.mode][0]:
            gain_network = self._load_model(cfg, settings)
        self.observer = Observer(self.plant, settings, gain_network)
        self.online = OnlineObserver(self.observer, cfg.xhat0, cfg["observer.max_gap"],
                                     cfg["observer.gap_policy"], cfg["observer.backward_reset"],
                                     fast_path=cfg["observer.fast_path"])
        if cfg["observer.fast_path"] and self.online.backend != "numpy":
            self.get_logger().warn(f"NumPy fast path not used, stepping through torch: "
                                   f"{self.online.fast_path_problem}")
        self.online.warm_up()
        # Measurements wait for the input of their stamp, and a stamp far off the time
        # base waits for confirmation (docs/faults.md: inputs by stamp, one bad stamp).
        gate = StampGate(max(cfg["observer.time_jump"], 5 * settings.dt),
                         cfg["observer.backward_reset"], cfg["observer.time_jump_confirm"])
        self.queue = MeasurementQueue(self.online, gate, cfg["observer.input_wait"],
                                      self._use_measurement, self._refuse_outlier)
        if self.observer.bounds.active:
            self.get_logger().info(f"estimate saturated to observer.estimate_lower = "
                                   f"{list(self.observer.bounds.lower)}, estimate_upper = "
                                   f"{list(self.observer.bounds.upper)}")
        # Incompatible QoS on any of these: warned and counted per topic (diagnostics).
        self.qos_incompatible = Counter()
        qos = measurement_qos(cfg["qos.reliability"], cfg["qos.depth"])
        # Subscribed before anything is advertised: whoever sees estimated_state can rely
        # on the observer listening already (and on /diagnostics saying 'ready').
        self.publishers_on = {}  # resolved input topic -> matched publishers (DDS event)
        self.exclusive = cfg["observer.publisher_policy"] == "exclusive"
        self.subscriptions_in = [self.create_subscription(
            JointState, MEASURED_OUTPUT, self._on_measurement, qos,
            event_callbacks=subscription_callbacks(self, MEASURED_OUTPUT, qos,
                                                   self.qos_incompatible,
                                                   self._on_publishers_matched))]
        if self.plant.p:
            self.subscriptions_in.append(self.create_subscription(
                JointState, INPUT, self._on_input, qos,
                event_callbacks=subscription_callbacks(self, INPUT, qos, self.qos_incompatible,
                                                       self._on_publishers_matched)))
        # Resolved once (namespace, remapping): read on every message.
        self.input_topics = [sub.topic_name for sub in self.subscriptions_in]
        out_qos = estimate_qos(cfg["qos.depth"])
        self.pub_x, self.pub_y, self.pub_s = (
            self.create_publisher(JointState, topic, out_qos, event_callbacks=publisher_callbacks(
                self, topic, out_qos, self.qos_incompatible))
            for topic in (ESTIMATED_STATE, ESTIMATED_OUTPUT, OUTPUT_ERROR))
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        # A deep request queue: the default (10) dropped 79-90 of 100 back-to-back calls.
        reset_qos = copy.copy(qos_profile_services_default)
        reset_qos.depth = 1000
        self.create_service(Trigger, "~/reset", self._on_reset, qos_profile=reset_qos)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        # Statistics for /diagnostics.
        self.rejected = Counter({r: 0 for r in REJECT_REASONS})
        self.rejected_on = Counter({MEASURED_OUTPUT: 0, **({INPUT: 0} if self.plant.p else {})})
        self._reject_logged = {}  # (topic, reason) -> (monotonic time logged, not logged since)
        self.events = Counter()
        self.accepted = 0
        self.gap_predicted_steps = 0   # open-loop steps that bridged gaps inside update()
        self.missed_samples = 0        # sensor periods with no accepted measurement (stamps)
        self.saturated_estimates = 0   # estimates held on an observer.estimate_* bound
        # Dropout prediction: open-loop estimates published while no measurement arrives.
        self.predicted_ticks = 0
        self._last_measurement_ros: Optional[int] = None  # node clock at the last one, ns
        self._last_header = None       # of the last measurement (stamp, frame of predictions)
        self._preview_steps = 0        # steps of the last predicted estimate published
        self._predicting = False
        self._prediction_stopped = False
        self._accepted_at_last_report = 0
        self._last_report = time.monotonic()
        self._last_measurement_wall: Optional[float] = None
        self.tick_us = deque(maxlen=2000)
        self.last_error_norm = float("nan")
        self._events_at_last_report = Counter()
        self._expired_at_last_report = 0
        self.create_timer(cfg["observer.diagnostics_period"], self._publish_diagnostics)
        if self.queue.input_wait > 0:  # releases measurements whose input wait ran out
            self.create_timer(self.queue.input_wait, lambda: self.queue.poll(time.monotonic()))
        if cfg["observer.predict_after"] > 0:
            # At the model rate on the node's clock (follows use_sim_time).
            self.create_timer(settings.dt, self._predict_tick)
        self.get_logger().info(
            f"observing {self.plant!r} in mode '{settings.mode}' (K0 = {settings.k0}, "
            f"alpha = {settings.alpha}, dt = {settings.dt} s, {settings.integrator}), "
            f"model {self.model_path or 'none'}, {self.online.backend} step")

    # ---- start-up -------------------------------------------------------------------
    def _load_model(self, cfg: Config, settings) -> torch.nn.Module:
        module, path, sha256 = load_configured_model(cfg, settings)
        self.model_path = path
        self.model_sha256 = sha256  # of the bytes loaded, not of a second read
        self.model_id = f"{path.name} sha256:{self.model_sha256[:12]}"
        # Watched on the diagnostics timer: size and mtime first, SHA-256 only if they moved.
        self._model_seen = self._model_signature()
        self._model_state = "unchanged"
        self._model_warned: set = set()
        return module

    def _model_signature(self):
        try:
            st = os.stat(self.model_path)
            return (st.st_size, st.st_mtime_ns)
        except OSError:
            return None

    def _check_model_file(self) -> None:
        """Warn once per new content if the loaded model file changed on disk (it is
        never reloaded: the node keeps the model it validated at start-up)."""
        seen = self._model_signature()
        if seen == self._model_seen:
            return
        self._model_seen = seen
        try:
            now = sha256_of(self.model_path) if seen is not None else None
        except OSError:
            now = None
        if now == self.model_sha256:
            self._model_state = "unchanged"  # touched, or put back: same content
            return
        self._model_state = (f"changed on disk (sha256 {now})" if now
                             else "missing on disk")
        if now not in self._model_warned:
            self._model_warned.add(now)
            what = (f"changed on disk since it was loaded (loaded sha256 {self.model_sha256}, "
                    f"now {now})" if now else
                    f"is gone since it was loaded (loaded sha256 {self.model_sha256})")
            self.get_logger().warn(f"model file {self.model_path} {what}; still using the "
                                   "loaded model; restart to use the new one")

    # ---- callbacks ------------------------------------------------------------------
    def _reject(self, reason: str, detail: str, topic: str) -> None:
        self.rejected[reason] += 1
        self.rejected_on[topic] += 1
        # Throttled per topic and reason (rclpy's throttle is per call site: one NaN a
        # second would hide every other reason), with the count of those not logged.
        now = time.monotonic()
        last, quiet = self._reject_logged.get((topic, reason), (-1e9, 0))
        if now - last < 1.0:
            self._reject_logged[(topic, reason)] = (last, quiet + 1)
            return
        self._reject_logged[(topic, reason)] = (now, 0)
        more = f" (and {quiet} more since the last such warning)" if quiet else ""
        self.get_logger().warn(f"skipped a message on {topic} ({reason}): {detail}{more}")

    def _on_publishers_matched(self, topic: str, count: int) -> None:
        self.publishers_on[topic] = count
        if count > 1:
            self.get_logger().warn(
                f"{count} publishers on {topic} ({self._publisher_names(topic)}): " + (
                    "refusing its messages until one is left (observer.publisher_policy "
                    "'exclusive')" if self.exclusive else
                    "using every message; a second sensor or a stray node mixes into the "
                    "estimate (observer.publisher_policy 'exclusive' refuses them)"))

    def _publisher_names(self, topic: str) -> str:
        return ", ".join(endpoint_nodes(self.get_publishers_info_by_topic(topic))) or \
            "not discovered yet"

    def _refused_for_publishers(self, topic: str, resolved: str) -> bool:
        count = self.publishers_on.get(resolved, 0)
        if count > 1 and self.exclusive:
            self._reject("multiple_publishers", f"{count} publishers on {resolved} and "
                         "observer.publisher_policy is 'exclusive'", topic)
            return True
        return False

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
        # accepted + missed_samples spans the sensor's record.
        self.missed_samples += update.missed_samples
        self._measurement_resumed(arrived_ns, msg)
        self.gap_predicted_steps += update.predicted_steps
        if self.observer.bounds.at_bound(update.xhat):
            self.saturated_estimates += 1
        stamp = msg.header.stamp
        for pub, names, values in ((self.pub_x, self.plant.state_names, update.xhat),
                                   (self.pub_y, self.plant.output_names, update.yhat),
                                   (self.pub_s, self.plant.output_names, update.s)):
            # A topic nobody subscribes to costs a message build and a serialisation for
            # nothing (each ~0.1 ms in rclpy); the count is one C call.
            if pub.get_subscription_count() == 0:
                continue
            out = to_joint_state(0.0, names, values, msg.header.frame_id)
            out.header.stamp = stamp
            pub.publish(out)
        self.accepted += 1
        self._last_measurement_wall = time.monotonic()
        self.last_error_norm = float(np.linalg.norm(update.s))
        if update.event not in ("ok", "first"):
            self.events[update.event] += 1
            self.get_logger().warn(
                f"{update.event} at t = {t:.3f} s"
                + (f" ({update.predicted_steps} predicted steps)"
                   if update.predicted_steps else ""),
                throttle_duration_sec=1.0)
        self.tick_us.append((time.perf_counter() - start) * 1e6)

    # ---- dropout: open-loop prediction --------------------------------------------------
    def _measurement_resumed(self, now_ns: int, msg: JointState) -> None:
        if self._predicting:
            gap = (now_ns - self._last_measurement_ros) * 1e-9
            self.get_logger().info(f"measurements resumed after {gap:.2f} s "
                                   f"({self._preview_steps} steps predicted open loop)")
        self._last_measurement_ros = now_ns
        self._last_header = msg.header  # read only if a prediction is published
        self._preview_steps = 0
        self._predicting = self._prediction_stopped = False

    def _predict_tick(self) -> None:
        """Timer at the model rate: with no measurement for more than
        ``observer.predict_after`` s, publish the open-loop estimate at the last whole step
        (sensor time base: last stamp + elapsed time on this node's clock), never touching
        the filter (:meth:`OnlineObserver.preview`)."""
        if self._last_measurement_ros is None or self.online.t_last is None:
            return
        elapsed = (self.get_clock().now().nanoseconds - self._last_measurement_ros) * 1e-9
        if elapsed <= self.cfg["observer.predict_after"]:
            return
        preview = self.online.preview(self.online.t_last + elapsed)
        if preview is None:
            if self._predicting and not self._prediction_stopped:
                self._prediction_stopped = True
                why = (f"after observer.max_gap = {self.online.max_gap} s"
                       if elapsed > self.online.max_gap else "the prediction diverged")
                self.get_logger().warn(
                    f"no measurement for {elapsed:.2f} s: stopped predicting, {why} "
                    f"({self._preview_steps} steps predicted)")
            return
        if preview.steps <= self._preview_steps:
            return  # this step is out already
        # Whole steps after the last stamp, in integer ns (a float of epoch seconds
        # resolves only about 0.2 us).
        stamp = self._last_header.stamp
        ns = (stamp.sec * 1_000_000_000 + stamp.nanosec
              + preview.steps * int(round(self.online.dt * 1e9)))
        for pub, names, values in ((self.pub_x, self.plant.state_names, preview.xhat),
                                   (self.pub_y, self.plant.output_names, preview.yhat)):
            out = to_joint_state(0.0, names, values, self._last_header.frame_id)
            out.header.stamp.sec, out.header.stamp.nanosec = divmod(ns, 1_000_000_000)
            pub.publish(out)
        self._preview_steps = preview.steps
        self.predicted_ticks += 1
        if not self._predicting:
            self._predicting = True
            self.get_logger().warn(f"no measurement for {elapsed:.2f} s after t = "
                                   f"{self.online.t_last:.3f} s: predicting open loop")

    def _on_reset(self, request, response):
        self.online.reset()
        self.queue.gate.pending.clear()  # held stamps belonged to the old estimate
        # No time base any more: no prediction until the next measurement.
        self._last_measurement_ros = None
        self._predicting = self._prediction_stopped = False
        self.events["service_reset"] += 1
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

    # ---- diagnostics -----------------------------------------------------------------
    def _publish_diagnostics(self) -> None:
        now = time.monotonic()
        period = max(now - self._last_report, 1e-9)
        rate = (self.accepted - self._accepted_at_last_report) / period
        self._accepted_at_last_report, self._last_report = self.accepted, now
        ticks = np.asarray(self.tick_us) if self.tick_us else np.asarray([np.nan])
        age = None if self._last_measurement_wall is None else now - self._last_measurement_wall
        stale = age is None or age > self.cfg["observer.stale_after"]
        if self.model_path is not None:
            self._check_model_file()
        problems = []
        if age is None:
            problems.append("stale: no measurements")
        elif stale:
            problems.append(f"stale: no measurement for {age:.2f} s" + (
                ", predicting open loop" if self._predicting and not self._prediction_stopped
                else ", prediction stopped at observer.max_gap" if self._prediction_stopped
                else ""))
        if self.model_path is not None and self._model_state != "unchanged":
            problems.append(f"model file {self._model_state}; still using the loaded model")
        if self.qos_incompatible:
            problems.append("incompatible QoS on " + ", ".join(sorted(self.qos_incompatible)))
        errors = []
        for topic, count in sorted(self.publishers_on.items()):
            if count > 1:
                (errors if self.exclusive else problems).append(
                    f"{count} publishers on {topic} ({self._publisher_names(topic)})"
                    + (": its messages refused" if self.exclusive else ""))
        # Resets and divergences since the last report: an estimate that was thrown away.
        recent = self.events - self._events_at_last_report
        self._events_at_last_report = Counter(self.events)
        if recent["diverged_reset"]:
            errors.append(f"{recent['diverged_reset']} diverged estimate(s) reset in the last "
                          f"{period:.1f} s")
        resets = {k: v for k, v in recent.items()
                  if k.endswith("_reset") and k != "diverged_reset"}
        if resets:
            problems.append("re-initialised in the last period: " + ", ".join(
                f"{k} {v}" for k, v in sorted(resets.items())))
        expired = self.queue.input_wait_expired - self._expired_at_last_report
        self._expired_at_last_report = self.queue.input_wait_expired
        if expired:
            problems.append(f"{expired} measurement(s) used without the input of their stamp "
                            f"after observer.input_wait = {self.queue.input_wait} s")
        problems = errors + problems
        status = DiagnosticStatus(name=f"{self.get_name()}: state observer",
                                  hardware_id=self.model_id)
        status.level = (DiagnosticStatus.ERROR if errors else
                        DiagnosticStatus.WARN if problems else DiagnosticStatus.OK)
        status.message = "; ".join(problems) if problems else "estimating"
        values = {
            "update_rate_hz": f"{rate:.2f}",
            "tick_compute_us_median": f"{np.median(ticks):.1f}",
            "tick_compute_us_p99": f"{np.percentile(ticks, 99):.1f}",
            "tick_compute_us_max": f"{np.max(ticks):.1f}",
            "last_output_error_norm": f"{self.last_error_norm:.6g}",
            "accepted": str(self.accepted),
            "rejected_total": str(sum(self.rejected.values())),
            **{f"rejected.{k}": str(v) for k, v in sorted(self.rejected.items())},
            **{f"rejected_on.{k}": str(v) for k, v in sorted(self.rejected_on.items())},
            **{f"event.{k}": str(v) for k, v in sorted(self.events.items())},
            "seconds_since_measurement": "never" if age is None else f"{age:.3f}",
            "predicting": "true" if self._predicting and not self._prediction_stopped else "false",
            "predicted_ticks": str(self.predicted_ticks),
            "gap_predicted_steps": str(self.gap_predicted_steps),
            "missed_samples": str(self.missed_samples),
            "saturated_estimates": str(self.saturated_estimates),
            "input_wait_expired": str(self.queue.input_wait_expired),
            "inputs_late": str(self.queue.inputs_late),
            "stamps_held": str(len(self.queue.gate.pending)),
            "qos_incompatible_total": str(sum(self.qos_incompatible.values())),
            **{f"qos_incompatible.{k}": str(v) for k, v in sorted(self.qos_incompatible.items())},
            # Matched endpoints as this node sees them: a replay or a test can wait until
            # the observer itself has matched its readers and its sensor.
            **{f"subscribers.{pub.topic_name.lstrip('/')}": str(pub.get_subscription_count())
               for pub in (self.pub_x, self.pub_y, self.pub_s)},
            **{f"publishers.{sub.topic_name.lstrip('/')}":
               str(self.count_publishers(sub.topic_name)) for sub in self.subscriptions_in},
            "ready": "true",  # subscribed, model loaded and checked, publishers advertised
            "model": self.model_id,
            **({"model_file": self._model_state} if self.model_path is not None else {}),
            "plant": f"{self.plant.name} (y = {', '.join(self.plant.output_names)})",
            "mode": self.observer.settings.mode,
            "step_backend": self.online.backend,
        }
        status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self.pub_diag.publish(array)


def main(args: Optional[List[str]] = None) -> int:
    """Console-script entry point: ``observer_node [--ros-args ...]``."""
    return run_node(ObserverNode, "observer", args)


if __name__ == "__main__":
    sys.exit(main())
