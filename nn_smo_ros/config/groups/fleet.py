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

"""``fleet.*``: fleet_observer_node: the plants it observes and its tick."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Tuple

from ..schema import ParamSpec
from ..schema import parameter as _p

PARAMETERS: Tuple[ParamSpec, ...] = (
    _p("fleet.namespaces", "str[]", [],
       "Namespaces of the observed plants (each publishes <ns>/measured_output and "
       "<ns>/input; estimates go to <ns>/estimated_state ...); [] = fleet.count plants "
       "named /<fleet.prefix><i>"),
    _p("fleet.count", "int", 0, "Number of plants when fleet.namespaces is empty", low=0,
       high=100000),
    _p("fleet.prefix", "str", "plant", "Namespace prefix of the plants when counted"),
    _p("fleet.shard", "str", "",
       "This process's share of the plants, 'I/N': every N-th plant of the list from the "
       "I-th on (round robin, the same in every shard); '' = all of them"),
    _p("fleet.tick_period", "float", 0.0,
       "Period (s) of the batched step over every plant with a new measurement; 0 = the "
       "model's dt (adds up to one period of latency)", low=0.0),
)


@dataclass(frozen=True)
class FleetParameters:
    """The ``fleet.*`` values, validated and typed (``Config.fleet``)."""

    namespaces: Tuple[str, ...]
    count: int
    prefix: str
    shard: str
    tick_period: float
