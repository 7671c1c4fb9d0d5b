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

"""``qos.*``: The nodes' DDS quality of service."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Tuple

from ..schema import ParamSpec
from ..schema import parameter as _p

PARAMETERS: Tuple[ParamSpec, ...] = (
    _p("qos.reliability", "str", "best_effort",
       "Reliability of the measurement topics (sensor-data style by default)",
       choices=("best_effort", "reliable")),
    _p("qos.depth", "int", 10, "History depth of the measurement topics", low=1, high=10000),
)


@dataclass(frozen=True)
class QosParameters:
    """The ``qos.*`` values, validated and typed (``Config.qos``)."""

    reliability: str
    depth: int
