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

"""``observer.*``: The observer: mode, SMC gains, model file, and its on-line policies."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Tuple

from ...core.choices import FILTER_MODES, INTEGRATOR_NAMES, MODES
from ..schema import ParamSpec
from ..schema import parameter as _p

PARAMETERS: Tuple[ParamSpec, ...] = (
    _p("observer.mode", "str", "riccati",
       "riccati (the default: the learned Riccati gain of issue 17, a filter with the "
       "adaptive SMC term and the model calibrated from logs, all from its model file, which "
       "nn_smo_train with training.design riccati writes; it publishes the filtered estimate "
       "x̂(k|k)); nn (a gain network only: models/gain_network), nn_smc (the paper: gain "
       "network + adaptive SMC), constant_smc, constant, smc",
       choices=tuple(MODES) + FILTER_MODES),
    # Upper bounds: a K0 or alpha beyond 1e4 is a typo, never a tuning (K0 dt > 2 is
    # already unstable at dt = 0.01; 1e300 diverged 271 times in 4 s on the tanks).
    _p("observer.k0", "float", 5.0, "SMC gain K0 in K = K0 + alpha ||s||^2 (1/s)", low=0.0,
       high=1e4),
    _p("observer.alpha", "float", 0.01, "SMC adaptation alpha in K = K0 + alpha ||s||^2",
       low=0.0, high=1e4),
    _p("observer.boundary_layer", "float", 1.0, "phi in tanh(s / phi); 1 = the paper", low=1e-9,
       high=1e6),
    _p("observer.integrator", "str", "rk4",
       "Integrator of the observer's model over a step (the correction is injected once per "
       "sample either way); 'euler' is the paper's", choices=INTEGRATOR_NAMES),
    _p("observer.constant_gain", "float[]", [],
       "n*m gain entries (row-major) for the constant* modes"),
    _p("observer.xhat0", "float[]", [], "Initial estimate (n values); [] = the plant's default"),
    _p("observer.divergence_bound", "float", 1e6,
       "An estimate beyond this magnitude (or non-finite) is reset and reported", low=1e-6,
       high=1e12),
    _p("observer.estimate_saturation", "bool", True,
       "Hold the estimate in a box after every step: observer.estimate_lower/upper, or, "
       "where those are [], the plant's declared state range (none for a plant that "
       "declares none); false = no box"),
    _p("observer.estimate_lower", "float[]", [],
       "Saturation of the estimate: after every step each x̂_i is held at or above this (n "
       "values; the remedy for high-gain peaking). The box should hold every state the "
       "plant can reach; [] = the plant's declared state range (observer.estimate_saturation)"),
    _p("observer.estimate_upper", "float[]", [],
       "Saturation of the estimate: upper bounds (n values), as observer.estimate_lower; "
       "[] = the plant's declared state range"),
    _p("observer.model", "str", "sin_cos_oscillator_x1.pt",
       "Model file: a path, or a name under share/nn_smo_ros/models (the default: the "
       "default plant's shipped learned Riccati gain; the gain networks are "
       "gain_network/<name>, the paper's set-up paper/<name>)"),
    _p("observer.model_sha256", "str", "", "If set, the model file's SHA-256 must match"),
    _p("observer.accept_model_params", "bool", False,
       "Accept a model trained for other plant coefficients (plant.params.*) than the "
       "configured ones, warning which differ (a gain tried on a plant it was not trained "
       "for); its plant, output, dt and integrator must still match"),
    _p("observer.fast_path", "bool", True,
       "Step on the NumPy fast path (weights read from the model file; used only if it "
       "agrees with the TorchScript module to 1e-6), else through torch"),
    _p("observer.max_gap", "float", 5.0,
       "A measurement gap up to this (s) is bridged by open-loop prediction", low=0.0),
    _p("observer.gap_policy", "str", "predict",
       "Beyond observer.max_gap: keep predicting ('predict') or re-initialise ('reset')",
       choices=("predict", "reset")),
    _p("observer.backward_reset", "float", 1.0,
       "A stamp this far (s) behind the last one re-initialises (bag loop, restarted plant); "
       "a smaller step back is refused", low=0.0),
    _p("observer.diagnostics_period", "float", 1.0, "Period of /diagnostics (s)", low=0.01),
    _p("observer.stale_after", "float", 0.5,
       "Diagnostics report 'stale' when no measurement arrived for this long (s)", low=0.0),
    _p("observer.predict_after", "float", 0.05,
       "With no measurement for this long (s), publish open-loop predicted estimates at the "
       "model rate until one arrives (at most observer.max_gap; one received but not yet "
       "delivered, or waiting for its input, is no gap); 0 = never", low=0.0),
    _p("observer.future_tolerance", "float", 10.0,
       "A measurement stamped more than this (s) ahead of the node's clock (use_sim_time: "
       "/clock) is refused (stamp_far_future); 0 = no check", low=0.0),
    _p("observer.input_wait", "float", 0.01,
       "A measurement waits this long (s), and one poll more, for the input stamped at or "
       "after it (taking the inputs received but not yet delivered before giving up), "
       "then is used with the input held at its stamp (counted: "
       "input_wait_expired); 0 = use the "
       "input held at its stamp at once (for inputs slower than the sensor, or sent on change)",
       low=0.0, high=10.0),
    _p("observer.time_jump", "float", 0.25,
       "A stamp this far (s, at least 5 dt) or more ahead of the last one, or "
       "observer.backward_reset behind it, is held until observer.time_jump_confirm "
       "measurements confirm it (a dropout's end or a new time base); otherwise it is "
       "refused as stamp_outlier", low=0.0),
    _p("observer.time_jump_confirm", "int", 5,
       "Consecutive measurements that confirm a time jump; 1 = act on the first", low=1,
       high=1000),
    _p("observer.publisher_policy", "str", "warn",
       "More than one publisher on measured_output or input: 'warn' (use every message, "
       "WARN in /diagnostics and the log, naming them) or 'exclusive' (refuse that topic's "
       "messages as multiple_publishers, ERROR, until one is left)",
       choices=("warn", "exclusive")),
)


@dataclass(frozen=True)
class ObserverParameters:
    """The ``observer.*`` values, validated and typed (``Config.observer``)."""

    mode: str
    k0: float
    alpha: float
    boundary_layer: float
    integrator: str
    constant_gain: Tuple[float, ...]
    xhat0: Tuple[float, ...]
    divergence_bound: float
    estimate_saturation: bool
    estimate_lower: Tuple[float, ...]
    estimate_upper: Tuple[float, ...]
    model: str
    model_sha256: str
    accept_model_params: bool
    fast_path: bool
    max_gap: float
    gap_policy: str
    backward_reset: float
    diagnostics_period: float
    stale_after: float
    predict_after: float
    future_tolerance: float
    input_wait: float
    time_jump: float
    time_jump_confirm: int
    publisher_policy: str
