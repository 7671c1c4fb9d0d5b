"""``observer_node``: the learned sliding-mode observer, one step per measurement.

Subscribes to ``measured_output`` and ``input`` (sensor_msgs/JointState, named as in the
plant definition). For each accepted measurement it publishes, stamped with the
measurement's stamp:

* ``estimated_state``: ``xhat`` at that time
* ``estimated_output``: ``yhat = h(xhat)``
* ``output_error``: ``s = y - yhat``

and then steps the observer (network gain + adaptive SMC, :mod:`nn_smo_ros.core.observer`).
Inputs are held from their last message. Bad messages are counted, logged (throttled)
and skipped; they never touch the estimate. ``~/reset`` (std_srvs/Trigger) re-initialises
the estimate; ``/diagnostics`` reports rates, per-tick compute time, rejections and the model.
"""
from __future__ import annotations

import sys
import time
from collections import Counter, deque
from pathlib import Path
from typing import List, Optional

import numpy as np
import torch
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rclpy.parameter import Parameter
from rcl_interfaces.msg import SetParametersResult
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from ..config import Config, ConfigError, resolve_share_file
from ..core.model_file import ModelFileError, check_model, load_model, sha256_of
from ..core.observer import MODES, Observer
from ..core.online import REJECT_REASONS, OnlineObserver, Rejected
from .messages import (ESTIMATED_OUTPUT, ESTIMATED_STATE, INPUT, MEASURED_OUTPUT, OUTPUT_ERROR,
                       estimate_qos, from_joint_state, measurement_qos, to_joint_state)
from .parameters import declare_config
from .runner import run_node

#: Parameters that may change while the node runs; the rest need a restart.
RUNTIME_PARAMETERS = ("observer.k0", "observer.alpha", "observer.boundary_layer")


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
                                     cfg["observer.gap_policy"], cfg["observer.backward_reset"])
        self.online.warm_up()
        qos = measurement_qos(cfg["qos.reliability"], cfg["qos.depth"])
        self.create_subscription(JointState, MEASURED_OUTPUT, self._on_measurement, qos)
        if self.plant.p:
            self.create_subscription(JointState, INPUT, self._on_input, qos)
        out_qos = estimate_qos(cfg["qos.depth"])
        self.pub_x = self.create_publisher(JointState, ESTIMATED_STATE, out_qos)
        self.pub_y = self.create_publisher(JointState, ESTIMATED_OUTPUT, out_qos)
        self.pub_s = self.create_publisher(JointState, OUTPUT_ERROR, out_qos)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        # Statistics for /diagnostics.
        self.rejected = Counter({r: 0 for r in REJECT_REASONS})
        self.events = Counter()
        self.accepted = 0
        self._accepted_at_last_report = 0
        self._last_report = time.monotonic()
        self._last_measurement_wall: Optional[float] = None
        self.tick_us = deque(maxlen=2000)
        self.last_error_norm = float("nan")
        self.create_timer(cfg["observer.diagnostics_period"], self._publish_diagnostics)
        self.get_logger().info(
            f"observing {self.plant!r} in mode '{settings.mode}' (K0 = {settings.k0}, "
            f"alpha = {settings.alpha}, dt = {settings.dt} s, {settings.integrator}), "
            f"model {self.model_path or 'none'}")

    # ---- start-up -------------------------------------------------------------------
    def _load_model(self, cfg: Config, settings) -> torch.nn.Module:
        name = cfg["observer.model"]
        if not name:
            raise ModelFileError(f"observer mode '{settings.mode}' needs observer.model "
                                 "(a model file path or a name under share/nn_smo_ros/models)")
        try:
            path = resolve_share_file(name, "models")
        except ConfigError as err:
            raise ModelFileError(f"model file not found: {err}") from None
        module, metadata = load_model(path, cfg["observer.model_sha256"])
        check_model(metadata, self.plant, settings.dt, settings.integrator,
                    source=f"model file '{path}'")
        self.model_path = path
        self.model_id = f"{path.name} sha256:{sha256_of(path)[:12]}"
        return module

    # ---- callbacks ------------------------------------------------------------------
    def _reject(self, reason: str, detail: str, topic: str) -> None:
        self.rejected[reason] += 1
        self.get_logger().warn(f"skipped a message on {topic} ({reason}): {detail}",
                               throttle_duration_sec=1.0)

    def _on_input(self, msg: JointState) -> None:
        try:
            _, u = from_joint_state(msg, self.plant.input_names)
            self.online.set_input(u)
        except Rejected as r:
            self._reject(r.reason, r.detail, INPUT)

    def _on_measurement(self, msg: JointState) -> None:
        start = time.perf_counter()
        try:
            t, y = from_joint_state(msg, self.plant.output_names)
            update = self.online.update(t, y)
        except Rejected as r:
            self._reject(r.reason, r.detail, MEASURED_OUTPUT)
            return
        stamp = msg.header.stamp
        for pub, names, values in ((self.pub_x, self.plant.state_names, update.xhat),
                                   (self.pub_y, self.plant.output_names, update.yhat),
                                   (self.pub_s, self.plant.output_names, update.s)):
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
                + (f" ({update.predicted_steps} predicted steps)" if update.predicted_steps else ""),
                throttle_duration_sec=1.0)
        self.tick_us.append((time.perf_counter() - start) * 1e6)

    def _on_reset(self, request, response):
        self.online.reset()
        self.events["service_reset"] += 1
        response.success = True
        response.message = f"estimate re-initialised to xhat0 = {self.cfg.xhat0}"
        self.get_logger().info(response.message)
        return response

    def _on_set_parameters(self, params: List[Parameter]) -> SetParametersResult:
        changes = {}
        for p in params:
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
        stale = (self._last_measurement_wall is None
                 or now - self._last_measurement_wall > self.cfg["observer.stale_after"])
        status = DiagnosticStatus(name=f"{self.get_name()}: state observer",
                                  hardware_id=self.model_id)
        status.level = DiagnosticStatus.WARN if stale else DiagnosticStatus.OK
        status.message = "stale: no measurements" if stale else "estimating"
        values = {
            "update_rate_hz": f"{rate:.2f}",
            "tick_compute_us_median": f"{np.median(ticks):.1f}",
            "tick_compute_us_p99": f"{np.percentile(ticks, 99):.1f}",
            "tick_compute_us_max": f"{np.max(ticks):.1f}",
            "last_output_error_norm": f"{self.last_error_norm:.6g}",
            "accepted": str(self.accepted),
            "rejected_total": str(sum(self.rejected.values())),
            **{f"rejected.{k}": str(v) for k, v in sorted(self.rejected.items())},
            **{f"event.{k}": str(v) for k, v in sorted(self.events.items())},
            "model": self.model_id,
            "plant": f"{self.plant.name} (y = {', '.join(self.plant.output_names)})",
            "mode": self.observer.settings.mode,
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
