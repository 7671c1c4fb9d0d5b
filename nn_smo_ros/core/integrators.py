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
Fixed-step integrators (one batched step), chosen by name.

The paper integrates both the plant and the observer with explicit Euler; RK4 is offered
for accuracy checks. A vector field is a callable ``rhs(x) -> dx/dt`` of shape
``(batch, n) -> (batch, n)``; inputs and measurements are held over the step (zero-order
hold), as they are between samples on a real system.
"""
from __future__ import annotations

from typing import Callable, Dict

import torch

VectorField = Callable[[torch.Tensor], torch.Tensor]


def euler_step(rhs: VectorField, x: torch.Tensor, dt: float) -> torch.Tensor:
    """``x + dt rhs(x)``."""
    return x + dt * rhs(x)


def rk4_step(rhs: VectorField, x: torch.Tensor, dt: float) -> torch.Tensor:
    """Classical fourth-order Runge-Kutta step."""
    k1 = rhs(x)
    k2 = rhs(x + 0.5 * dt * k1)
    k3 = rhs(x + 0.5 * dt * k2)
    k4 = rhs(x + dt * k3)
    return x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


INTEGRATORS: Dict[str, Callable[[VectorField, torch.Tensor, float], torch.Tensor]] = {
    "euler": euler_step,
    "rk4": rk4_step,
}


def get_integrator(name: str) -> Callable[[VectorField, torch.Tensor, float], torch.Tensor]:
    """Look up an integrator by name ('euler' or 'rk4')."""
    try:
        return INTEGRATORS[name]
    except KeyError:
        raise ValueError(f"unknown integrator '{name}'; "
                         f"choose one of {sorted(INTEGRATORS)}") from None
