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

"""``evaluation.*``: Offline evaluation (nn_smo_train, nn_smo_evaluate, the research bench)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Tuple

from ..schema import ParamSpec
from ..schema import parameter as _p

PARAMETERS: Tuple[ParamSpec, ...] = (
    _p("evaluation.trajectories", "int", 50, "Held-out initial conditions", low=1),
    _p("evaluation.horizon", "float", 20.0, "Evaluation horizon (s)", low=0.0),
    _p("evaluation.seed", "int", 1000, "Seed of held-out ICs and noise (differs from training)",
       low=0),
    _p("evaluation.transient", "float", 5.0, "Start of the after-transient window (s)", low=0.0),
    _p("evaluation.threshold", "float", 0.05, "Error-norm bound for the convergence time",
       low=0.0),
    _p("evaluation.named_x0", "float[]", [],
       "Plant state of the named test condition (the paper's); [] = simulation.x0"),
    _p("evaluation.named_xhat0", "float[]", [],
       "Observer state of the named test condition; [] = observer.xhat0"),
)


@dataclass(frozen=True)
class EvaluationParameters:
    """The ``evaluation.*`` values, validated and typed (``Config.evaluation``)."""

    trajectories: int
    horizon: float
    seed: int
    transient: float
    threshold: float
    named_x0: Tuple[float, ...]
    named_xhat0: Tuple[float, ...]
