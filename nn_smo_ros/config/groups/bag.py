"""``bag.*``: Which topics a bag holds, and their names (training from bags)."""
from __future__ import annotations

from typing import Tuple

from ..schema import ParamSpec
from ..schema import parameter as _p

PARAMETERS: Tuple[ParamSpec, ...] = (
    _p("bag.output_topic", "str", "/measured_output",
       "Topic of the measured output in a bag (sensor_msgs/JointState)"),
    _p("bag.input_topic", "str", "/input", "Topic of the plant input in a bag (JointState)"),
    _p("bag.state_topic", "str", "/true_state",
       "Topic of the true state, if recorded (used for the evaluation report only)"),
    _p("bag.validation_fraction", "float", 0.2,
       "Share of a recording's training segments kept for validation", low=0.0, high=0.9),
    _p("bag.max_gap_steps", "float", 5.0,
       "A sensor silence longer than this many dt cuts a recording into separate pieces",
       low=1.0),
)
