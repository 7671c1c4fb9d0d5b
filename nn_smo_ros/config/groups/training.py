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

"""``training.*``: Offline training of the gain network (nn_smo_train)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Tuple

from ...core.choices import CALIBRATION_OBJECTIVES, CALIBRATION_RECURSIONS, RECURSIONS
from ..schema import ParamSpec
from ..schema import parameter as _p

PARAMETERS: Tuple[ParamSpec, ...] = (
    _p("training.design", "str", "riccati",
       "What nn_smo_train trains: riccati (the default: the learned Riccati gain with the "
       "adaptive SMC term, for observer.mode riccati: calibrate the model's coefficients, "
       "tune Q, R, P0 and the SMC term on it, and keep the calibration only where the "
       "validation measurements resolve it; its own fixed budget, not training.adam_steps), "
       "or gain_network (the paper's gain network, for observer.mode nn or nn_smc)",
       choices=("gain_network", "riccati")),
    _p("training.calibrate", "bool", True,
       "riccati design: calibrate the plant's coefficients (all but its constants of nature) "
       "from the measurements; false = the configured coefficients"),
    _p("training.riccati_seeds", "int", 2,
       "riccati design: starts per stage, the best on the validation measurements kept",
       low=1, high=100),
    _p("training.calibration_objective", "str", "auto",
       "riccati design with training.calibrate: what the calibration fits: auto = the "
       "innovations' likelihood where "
       "the measurements are noisy (output noise above 0.1 % of its spread) and the output "
       "predicted ahead where not; or ahead, or likelihood (degenerate without noise)",
       choices=CALIBRATION_OBJECTIVES),
    _p("training.riccati_recursion", "str", "jacobian",
       "riccati design: how the covariance is carried: jacobian (the EKF's recursion, "
       "through the model's Jacobian) or unscented (the UKF's, sigma points through the "
       "model itself: second order in the model's nonlinearity, about 2n+1 model steps a "
       "tick); each stage starts from that filter tuned on the measurements",
       choices=RECURSIONS),
    _p("training.calibration_recursion", "str", "auto",
       "riccati design with training.calibrate: the recursion the calibration (and the "
       "likelihood's guard) goes through: auto = the Jacobian's and, for the unscented "
       "gain with noisy measurements, sigma points too, each calibration tuned and guarded "
       "and the one kept whose design predicts the validation measurements better (each "
       "won some noisy mismatch cells; without noise the objective misranked them); or "
       "jacobian, or unscented",
       choices=CALIBRATION_RECURSIONS),
    _p("training.trajectories", "int", 32, "Training initial conditions (x0, xhat0 pairs)", low=1),
    _p("training.validation_trajectories", "int", 8, "Validation initial conditions", low=0),
    _p("training.horizon", "float", 10.0, "Training horizon (s)", low=0.0),
    _p("training.sampling", "str", "lhs", "How initial conditions are drawn",
       choices=("lhs", "uniform")),
    _p("training.include_default_ic", "bool", True,
       "Also train on the plant's default (paper) initial conditions"),
    _p("training.x0_low", "float[]", [], "Lower corner of the plant IC box; [] = plant default"),
    _p("training.x0_high", "float[]", [], "Upper corner of the plant IC box; [] = plant default"),
    _p("training.xhat0_low", "float[]", [], "Lower corner of the observer IC box"),
    _p("training.xhat0_high", "float[]", [], "Upper corner of the observer IC box"),
    _p("training.seed", "int", 0, "Seed of IC sampling, network init and noise", low=0),
    _p("training.adam_steps", "int", 300, "Adam iterations", low=0),
    _p("training.adam_lr", "float", 3e-3, "Adam learning rate", low=0.0),
    _p("training.lbfgs_steps", "int", 20, "L-BFGS iterations after Adam", low=0),
    _p("training.weight_penalty", "float", 1e-3, "lambda of the weight penalty", low=0.0),
    _p("training.penalty_layers", "str", "all", "Layers whose weights are penalised",
       choices=("all", "hidden", "output")),
    _p("training.mse_d_weight", "float", 1.0, "Weight of MSE_d (correction size)", low=0.0),
    _p("training.mse_y_weight", "float", 1.0, "Weight of MSE_y (output error)", low=0.0),
    _p("training.correction_scale", "str", "step", "MSE_d on the per-step correction or its rate",
       choices=("step", "rate")),
    _p("training.ahead_horizon", "float", 0.5,
       "Add the output error of open-loop predictions this far ahead (s) of each estimate "
       "to the loss (MSE_a: it sees the unmeasured states; about a tenth of the plant's "
       "transient; at most the training horizon); 0 = off (the paper)", low=0.0),
    _p("training.ahead_weight", "float", 1.0, "Weight of MSE_a", low=0.0),
    _p("training.log_output_weight", "float", 0.0,
       "Weight of MSE_log, the output error in decades above log_output_floor (rewards a "
       "fast decay after the transient); 0 = off (the paper)", low=0.0),
    _p("training.log_output_floor", "float", 1e-8,
       "Output error (output units) below which MSE_log stops counting decades", low=1e-300),
    _p("training.late_output_weight", "float", 0.0,
       "Weight of MSE_late, the mean squared innovation y_k - yhat_k from late_start on "
       "(what a Kalman gain minimises at steady state, with noisy outputs); 0 = off (the paper)",
       low=0.0),
    _p("training.late_start", "float", 0.0,
       "Time (s) from the start of each training trajectory at which MSE_late starts",
       low=0.0),
    _p("training.truncate_every", "int", 0, "Truncated BPTT window (steps); 0 = full horizon",
       low=0),
    _p("training.grad_clip", "float", 0.0, "Gradient-norm clip; 0 = none", low=0.0),
    _p("training.output", "str", "",
       "Where nn_smo_train writes the model (overwriting a file there); '' = "
       "./<observer.model file name> in the working directory, never over an existing "
       "file (nn_smo_train --force to allow it)"),
)


@dataclass(frozen=True)
class TrainingParameters:
    """The ``training.*`` values, validated and typed (``Config.training``)."""

    design: str
    calibrate: bool
    riccati_seeds: int
    calibration_objective: str
    riccati_recursion: str
    calibration_recursion: str
    trajectories: int
    validation_trajectories: int
    horizon: float
    sampling: str
    include_default_ic: bool
    x0_low: Tuple[float, ...]
    x0_high: Tuple[float, ...]
    xhat0_low: Tuple[float, ...]
    xhat0_high: Tuple[float, ...]
    seed: int
    adam_steps: int
    adam_lr: float
    lbfgs_steps: int
    weight_penalty: float
    penalty_layers: str
    mse_d_weight: float
    mse_y_weight: float
    correction_scale: str
    ahead_horizon: float
    ahead_weight: float
    log_output_weight: float
    log_output_floor: float
    late_output_weight: float
    late_start: float
    truncate_every: int
    grad_clip: float
    output: str
