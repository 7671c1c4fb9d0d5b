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

"""``simulator.*``: plant_simulator_node's pacing and start-up."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Tuple

from ..schema import ParamSpec
from ..schema import parameter as _p

PARAMETERS: Tuple[ParamSpec, ...] = (
    _p("simulator.rate_factor", "float", 1.0,
       "Simulated seconds per wall-clock second (1 = real time)", low=1e-3, high=1e4),
    _p("simulator.publish_clock", "bool", False,
       "Publish /clock with the simulated time (for use_sim_time consumers)"),
    _p("simulator.wait_for_subscribers", "int", 0,
       "Start only once this many subscribers listen to measured_output", low=0),
    _p("simulator.wait_timeout", "float", 10.0,
       "Give up waiting for subscribers after this long (s) and start anyway", low=0.0),
    _p("simulator.drain_timeout", "float", 5.0,
       "At the horizon, wait up to this long (s) per topic for every reliable subscriber to "
       "acknowledge the last samples before exiting (a process that exits drops what it "
       "has not delivered); 0 = exit at once", low=0.0),
)


@dataclass(frozen=True)
class SimulatorParameters:
    """The ``simulator.*`` values, validated and typed (``Config.simulator``)."""

    rate_factor: float
    publish_clock: bool
    wait_for_subscribers: int
    wait_timeout: float
    drain_timeout: float
