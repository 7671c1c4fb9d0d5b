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

"""``input.*``: The plant's input signal u(t)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Tuple

from ...core.signals import InputSignal
from ..schema import ParamSpec
from ..schema import parameter as _p

PARAMETERS: Tuple[ParamSpec, ...] = (
    _p("input.kind", "str", "zero", "Input signal u(t)", choices=InputSignal.KINDS),
    _p("input.value", "float[]", [0.0], "Constant input (1 value broadcast, or p values)"),
    _p("input.u_max", "float[]", [1.0], "Square wave: u where sin(5 pi f t) > 0"),
    _p("input.u_min", "float[]", [0.0], "Square wave: u elsewhere"),
    _p("input.frequency", "float", 1.0, "Square wave f / sine frequency (Hz)", low=0.0),
    _p("input.amplitude", "float[]", [1.0], "Sine amplitude"),
    _p("input.offset", "float[]", [0.0], "Sine offset"),
)


@dataclass(frozen=True)
class InputParameters:
    """The ``input.*`` values, validated and typed (``Config.input``)."""

    kind: str
    value: Tuple[float, ...]
    u_max: Tuple[float, ...]
    u_min: Tuple[float, ...]
    frequency: float
    amplitude: Tuple[float, ...]
    offset: Tuple[float, ...]
