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

"""``simulation.*``: The simulated plant: sample time, integrator, initial state, noise."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Tuple

from ...core.choices import INTEGRATOR_NAMES
from ..schema import ParamSpec
from ..schema import parameter as _p

PARAMETERS: Tuple[ParamSpec, ...] = (
    _p("simulation.dt", "float", 0.01, "Sampling and integration step (s)", low=1e-6),
    _p("simulation.integrator", "str", "euler", "Plant integrator", choices=INTEGRATOR_NAMES),
    _p("simulation.substeps", "int", 1,
       "Plant integration steps per sample; > 1 makes the truth finer than the observer's "
       "one-step model (no 'inverse crime' in noise-free comparisons)", low=1, high=1000),
    # Only plant_simulator_node reads it (the tools use training.horizon and
    # evaluation.horizon): a simulator started by hand runs until it is stopped.
    _p("simulation.horizon", "float", 0.0,
       "plant_simulator_node stops and exits after this much simulated time (s); 0 = runs "
       "until stopped (SIGINT/SIGTERM)", low=0.0),
    _p("simulation.process_noise_std", "float", 0.0,
       "Process-noise intensity sigma_w: x += sigma_w sqrt(dt) N(0, I) each step", low=0.0),
    _p("simulation.measurement_noise_std", "float", 0.0,
       "Measurement-noise std sigma_v: y = h(x) + sigma_v N(0, I)", low=0.0),
    _p("simulation.seed", "int", 0, "Seed of the noise realisation", low=0),
    _p("simulation.x0", "float[]", [], "Initial plant state (n values); [] = the plant's default"),
)


@dataclass(frozen=True)
class SimulationParameters:
    """The ``simulation.*`` values, validated and typed (``Config.simulation``)."""

    dt: float
    integrator: str
    substeps: int
    horizon: float
    process_noise_std: float
    measurement_noise_std: float
    seed: int
    x0: Tuple[float, ...]
