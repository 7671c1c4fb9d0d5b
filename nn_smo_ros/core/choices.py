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

"""
The names a configuration chooses among: observer modes, integrators, network options.

They live apart from the modules that implement them, and import no torch, so that
validating a parameter file (a launch file's YAML, ``bag_recorder``'s start-up) does not
load torch.
"""

#: Observer variants (for the paper's method and its ablations):
#: name -> (uses the gain network, uses a constant gain, uses the SMC term).
MODES = {
    "nn_smc": (True, False, True),         # the paper: learned gain + adaptive SMC
    "nn": (True, False, False),            # learned gain only
    "constant_smc": (False, True, True),   # constant gain + adaptive SMC
    "constant": (False, True, False),      # constant-gain (Luenberger-type) observer
    "smc": (False, False, True),           # sliding-mode term only
}

#: The filter modes: their model file holds a learned Riccati gain
#: (:class:`nn_smo_ros.core.riccati.RiccatiGain`, issue 17), not a gain network.
RICCATI_MODE = "riccati"
FILTER_MODES = (RICCATI_MODE,)

#: What the learned Riccati gain's calibration fits: 'auto' (the innovations' likelihood
#: where the measurements are noisy, else the output predicted ahead), or either forced.
CALIBRATION_OBJECTIVES = ("auto", "ahead", "likelihood")

#: How the learned Riccati gain carries its covariance: the model's Jacobian (the EKF's
#: recursion) or sigma points through the model itself (the UKF's).
RECURSIONS = ("jacobian", "unscented")

#: Which recursion the learned Riccati gain's calibration goes through: 'auto' (the
#: Jacobian's and the gain's own, the one kept whose design predicts the validation
#: measurements better), or either forced.
CALIBRATION_RECURSIONS = ("auto",) + RECURSIONS

#: Fixed-step integrators (:data:`nn_smo_ros.core.integrators.INTEGRATORS` implements them).
INTEGRATOR_NAMES = ("euler", "rk4")

#: Gain-network inputs, output activations, output-layer initialisations and structures
#: (:class:`nn_smo_ros.core.gain_network.GainNetwork`).
FEATURES = ("t", "u", "y", "yhat", "s", "xhat")
OUTPUT_ACTIVATIONS = ("linear", "tanh")
OUTPUT_INITS = ("xavier", "zero")
STRUCTURES = ("free", "high_gain")
