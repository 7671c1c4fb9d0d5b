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
Plant simulation: fixed-step integration with seeded process and measurement noise.

Noise model (the paper adds ``N(0, 1) * d`` "to the system" without saying where; both
readings are supported):

* process noise of intensity ``sigma_w`` enters as Euler-Maruyama,
  ``x_{k+1} = step(x_k) + sigma_w sqrt(dt) w_k``, so its effect does not depend on ``dt``;
* measurement noise ``y_k = h(x_k) + sigma_v v_k``.

``w_k, v_k ~ N(0, I)`` come from a ``torch.Generator`` seeded by the caller, so the same
seed gives the same realisation for every observer compared on it.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np
import torch

from .integrators import get_integrator
from .signals import InputSignal
from .systems import Plant


@dataclass
class Trajectories:
    """
    A batch of simulated trajectories on a common time grid.

    Attributes
    ----------
    t : (N,) tensor, s
    u : (N, p) tensor, inputs applied over ``[t_k, t_k+1)``
    x : (batch, N, n) tensor, true states
    y : (batch, N, m) tensor, measured (noisy) outputs

    """

    t: torch.Tensor
    u: torch.Tensor
    x: torch.Tensor
    y: torch.Tensor


class PlantSimulator:
    """
    Integrates a batch of plants one step at a time (the simulator node and :func:`simulate`).

    Parameters
    ----------
    plant : Plant
    x0 : (batch, n) tensor
    dt : float, s
    integrator : 'euler' or 'rk4'
    process_noise_std, measurement_noise_std : float
    seed : int
    substeps : int
        Integration steps per sample (``dt / substeps`` each). More than one makes the
        truth finer than an observer's one-step model, so that a noise-free comparison
        does not reward an observer merely for sharing the simulator's discretisation.

    """

    def __init__(self, plant: Plant, x0: torch.Tensor, dt: float, integrator: str = "euler",
                 process_noise_std: float = 0.0, measurement_noise_std: float = 0.0,
                 seed: int = 0, substeps: int = 1) -> None:
        if x0.ndim != 2 or x0.shape[1] != plant.n:
            raise ValueError(f"x0 must have shape (batch, {plant.n}), got {tuple(x0.shape)}")
        if dt <= 0:
            raise ValueError(f"dt must be > 0 s, got {dt}")
        if substeps < 1:
            raise ValueError(f"substeps must be >= 1, got {substeps}")
        self.plant = plant
        self.substeps = int(substeps)
        self.dt = float(dt)
        self.step_fn = get_integrator(integrator)
        self.sigma_w = float(process_noise_std)
        self.sigma_v = float(measurement_noise_std)
        self.generator = torch.Generator().manual_seed(int(seed))
        self.x = plant.constrain(x0.clone())

    def measure(self) -> torch.Tensor:
        """Measured output of the current state, shape ``(batch, m)``."""
        y = self.plant.output(self.x)
        if self.sigma_v > 0:
            y = y + self.sigma_v * torch.randn(y.shape, generator=self.generator, dtype=y.dtype)
        return y

    def step(self, u: Optional[torch.Tensor]) -> torch.Tensor:
        """Advance by ``dt`` under ``u`` (``(p,)``, held over the step); returns the new state."""
        x, h = self.x, self.dt / self.substeps
        for _ in range(self.substeps):
            x = self.step_fn(lambda z: self.plant.vector_field(z, u), x, h)
        if self.sigma_w > 0:
            x = x + self.sigma_w * np.sqrt(self.dt) * torch.randn(
                x.shape, generator=self.generator, dtype=x.dtype)
        self.x = self.plant.constrain(x)
        return self.x


def simulate(plant: Plant, x0: torch.Tensor, signal: InputSignal, dt: float, steps: int,
             integrator: str = "euler", process_noise_std: float = 0.0,
             measurement_noise_std: float = 0.0, seed: int = 0, substeps: int = 1) -> Trajectories:
    """Simulate ``steps`` steps from each row of ``x0`` ``(batch, n)``: ``steps + 1`` samples."""
    sim = PlantSimulator(plant, x0, dt, integrator, process_noise_std, measurement_noise_std, seed,
                         substeps)
    t = torch.arange(steps + 1, dtype=x0.dtype) * dt
    u = torch.as_tensor(signal.sample(t.numpy()), dtype=x0.dtype)
    xs, ys = [sim.x], [sim.measure()]
    for k in range(steps):
        xs.append(sim.step(u[k] if plant.p else None))
        ys.append(sim.measure())
    return Trajectories(t=t, u=u, x=torch.stack(xs, dim=1), y=torch.stack(ys, dim=1))


def sample_box(low, high, count: int, method: str = "uniform", seed: int = 0,
               dtype: torch.dtype = torch.float64) -> torch.Tensor:
    """
    ``count`` points in the box ``[low, high]`` (length-n each), shape ``(count, n)``.

    ``method``: 'uniform' (i.i.d.) or 'lhs' (Latin hypercube: one point per stratum
    of each coordinate, which covers the box evenly with few points).
    """
    lo = np.asarray(low, dtype=np.float64)
    hi = np.asarray(high, dtype=np.float64)
    if lo.shape != hi.shape or np.any(lo > hi):
        raise ValueError(f"sampling box needs low <= high of equal length, got {low} and {high}")
    rng = np.random.default_rng(seed)
    n = lo.shape[0]
    if method == "uniform":
        unit = rng.random((count, n))
    elif method == "lhs":
        unit = (np.stack([rng.permutation(count) for _ in range(n)], axis=1)
                + rng.random((count, n))) / count
    else:
        raise ValueError(f"unknown sampling method '{method}'; choose 'uniform' or 'lhs'")
    return torch.as_tensor(lo + unit * (hi - lo), dtype=dtype)
