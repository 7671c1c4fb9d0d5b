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
Messages <-> arrays, and QoS profiles.

Every vector (measured output, input, true state, estimates) travels as a
``sensor_msgs/msg/JointState``: a stamped, named vector that stock tools (rqt_plot,
PlotJuggler, Foxglove, ros2 bag) plot and record. ``header.stamp`` is the sample time,
``name`` the component names of the plant definition, ``position`` the values;
``velocity`` and ``effort`` stay empty.
"""
from __future__ import annotations

import copy
from typing import Sequence, Tuple

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.qos import (HistoryPolicy, QoSProfile, ReliabilityPolicy, DurabilityPolicy,
                       qos_profile_services_default)
from sensor_msgs.msg import JointState

from ..core.diagnostics import StatusReport
from ..core.errors import Rejected

# Relative topic names (so that __ns:= and remapping work).
MEASURED_OUTPUT = "measured_output"
INPUT = "input"
TRUE_STATE = "true_state"
ESTIMATED_STATE = "estimated_state"
ESTIMATED_OUTPUT = "estimated_output"
OUTPUT_ERROR = "output_error"


def measurement_qos(reliability: str = "best_effort", depth: int = 10) -> QoSProfile:
    """Sensor-data-style QoS (best effort, volatile, keep last) unless 'reliable' is asked for."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth, durability=DurabilityPolicy.VOLATILE,
        reliability=(ReliabilityPolicy.RELIABLE if reliability == "reliable"
                     else ReliabilityPolicy.BEST_EFFORT))


def estimate_qos(depth: int = 10) -> QoSProfile:
    """Estimates: reliable, so recorders and controllers get every one."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      durability=DurabilityPolicy.VOLATILE, reliability=ReliabilityPolicy.RELIABLE)


def service_qos(depth: int = 1000) -> QoSProfile:
    """
    Return the services' default QoS with a deep request queue.

    The default depth (10) dropped 79-90 of 100 back-to-back ``~/reset`` calls.
    """
    qos = copy.copy(qos_profile_services_default)
    qos.depth = depth
    return qos


def seconds_to_stamp(t: float) -> Time:
    """Seconds -> builtin_interfaces/Time (nanosecond resolution)."""
    ns = int(round(t * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def stamp_after(stamp: Time, steps: int, dt: float) -> Time:
    """
    ``stamp`` plus ``steps`` whole model steps of ``dt`` (s), in integer nanoseconds.

    A float of epoch seconds resolves only about 0.2 µs, so the sum is kept in ns.
    """
    ns = stamp.sec * 1_000_000_000 + stamp.nanosec + steps * int(round(dt * 1e9))
    sec, nanosec = divmod(ns, 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def stamp_to_seconds(stamp: Time) -> float:
    """builtin_interfaces/Time -> seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


def to_joint_state(t: float, names: Sequence[str], values: np.ndarray,
                   frame_id: str = "") -> JointState:
    """Build a JointState: a named vector stamped at ``t`` (s)."""
    msg = JointState()
    ns = int(round(t * 1e9))
    stamp = msg.header.stamp  # filled in place: a new Time costs as much as the rest
    stamp.sec, stamp.nanosec = ns // 1_000_000_000, ns % 1_000_000_000
    if frame_id:
        msg.header.frame_id = frame_id
    msg.name = list(names)
    msg.position = np.asarray(values, dtype=np.float64).reshape(-1).tolist()
    return msg


def from_joint_state(msg: JointState, names: Sequence[str]) -> Tuple[float, np.ndarray]:
    """
    ``(t, values)`` of a named vector; :class:`Rejected` if it is not the expected one.

    ``names`` are the expected component names; a message with no names is accepted when
    its length is right (some drivers leave ``name`` empty). A stamp that is zero (ROS's
    "not set"), negative or not normalised is refused as ``stamp_invalid``. Whether the
    values are finite is the core's check (:class:`~nn_smo_ros.core.online.OnlineObserver`).
    """
    stamp = msg.header.stamp
    if stamp.sec < 0 or stamp.nanosec >= 1_000_000_000 or (stamp.sec == 0 and stamp.nanosec == 0):
        what = ("zero: not set" if stamp.sec == 0 and stamp.nanosec == 0 else
                "negative" if stamp.sec < 0 else "not normalised (nanosec >= 1e9)")
        raise Rejected("stamp_invalid", f"header.stamp sec = {stamp.sec}, nanosec = "
                                        f"{stamp.nanosec} is {what}; expected the sample time")
    values = np.asarray(msg.position, dtype=np.float64)
    if values.shape[0] != len(names):
        raise Rejected("wrong_length", f"{values.shape[0]} values, expected {len(names)} "
                                       f"({list(names)})")
    if msg.name and list(msg.name) != list(names):
        raise Rejected("wrong_names", f"names {list(msg.name)}, expected {list(names)}")
    return stamp_to_seconds(msg.header.stamp), values


def diagnostic_array(report: StatusReport, name: str, hardware_id: str,
                     stamp: Time) -> DiagnosticArray:
    """
    Return a status report as ``/diagnostics`` carries it.

    The report is a :class:`~nn_smo_ros.core.diagnostics.StatusReport`.
    """
    status = DiagnosticStatus(name=name, hardware_id=hardware_id, level=bytes([report.level]),
                              message=report.message)
    status.values = [KeyValue(key=k, value=v) for k, v in report.values.items()]
    array = DiagnosticArray(status=[status])
    array.header.stamp = stamp
    return array
