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

"""``bag.*``: Which topics a bag holds, and their names (training from bags)."""
from __future__ import annotations

from dataclasses import dataclass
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


@dataclass(frozen=True)
class BagParameters:
    """The ``bag.*`` values, validated and typed (``Config.bag``)."""

    output_topic: str
    input_topic: str
    state_topic: str
    validation_fraction: float
    max_gap_steps: float
