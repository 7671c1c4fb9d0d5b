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

"""``gain_network.*``: The gain network's architecture (training)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Tuple

from ...core.choices import FEATURES, OUTPUT_ACTIVATIONS, OUTPUT_INITS, STRUCTURES
from ..schema import ParamSpec
from ..schema import parameter as _p

PARAMETERS: Tuple[ParamSpec, ...] = (
    _p("gain_network.features", "str[]", ["u", "y", "s", "xhat"],
       "Network inputs (the paper: [t, u, y]; u is dropped for autonomous plants)",
       choices=FEATURES),
    _p("gain_network.hidden_width", "int", 64, "Neurons per hidden layer", low=1),
    _p("gain_network.hidden_layers", "int", 2, "Hidden layers (tanh)", low=1),
    _p("gain_network.output_activation", "str", "linear", "Output layer activation",
       choices=OUTPUT_ACTIVATIONS),
    _p("gain_network.output_scale", "float", 1.0, "Scale of the network output", low=0.0),
    _p("gain_network.output_init", "str", "xavier",
       "Output layer's initial weights: xavier (the paper) or zero (training starts from "
       "the open-loop observer)", choices=OUTPUT_INITS),
    _p("gain_network.structure", "str", "free",
       "free: the network outputs every gain entry; high_gain (one output): it outputs "
       "log(theta / theta_init) of a high-gain gain [c1 theta, ..., cn theta^n] along the "
       "plant's derivative chain (output_activation tanh with output_scale a bounds it to "
       "theta_init * exp(+-a))", choices=STRUCTURES),
    _p("gain_network.theta_init", "float", 1.0,
       "High-gain theta (1/s) where the network outputs 0 (structure high_gain only)",
       low=1e-6),
)


@dataclass(frozen=True)
class GainNetworkParameters:
    """The ``gain_network.*`` values, validated and typed (``Config.gain_network``)."""

    features: Tuple[str, ...]
    hidden_width: int
    hidden_layers: int
    output_activation: str
    output_scale: float
    output_init: str
    structure: str
    theta_init: float
