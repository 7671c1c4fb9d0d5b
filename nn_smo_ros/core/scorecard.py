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
Scores of an observer from measurements alone: what a user without true states can compute.

On a real robot nothing gives the true state. What the measurements do give, for any
observer that reports ``x̂(k | k-1)`` (every estimator of this package does):

* the **innovations** ``e_k = y_k - h(x̂_k)``: the one-step output prediction errors, which
  a good observer leaves as small as the sensor noise and white (:func:`whiteness`);
* the **k-step-ahead output prediction error**: from each ``x̂_j``, the model run open loop
  for ``k`` samples with the recorded inputs, against ``y_{j+k}``
  (:func:`output_prediction_errors`). An estimate that matches the output while the
  unmeasured states are wrong matches it for one step, not for ``k``.

These are the objectives of the state-free tuning of the baselines, and the scorecard of
``nn_smo_evaluate --bag``.
"""
from __future__ import annotations

import math
from typing import Dict, Optional

import numpy as np
import torch

from .integrators import get_integrator
from .systems import Plant


def output_prediction_errors(plant: Plant, u: torch.Tensor, y: torch.Tensor,
                             xhat: torch.Tensor, steps: int, dt: float,
                             integrator: str = "euler") -> torch.Tensor:
    """
    Return the ``steps``-ahead output prediction errors of an estimate, ``(B, N - steps, m)``.

    Parameters
    ----------
    plant : Plant
        The observer's model.
    u : (N, p) or (B, N, p)
        Inputs, held over each sample (``p`` may be 0).
    y : (B, N, m)
        Measurements.
    xhat : (B, N, n)
        Estimates ``x̂(j | j-1)``, as the estimators' rollouts report them.
    steps : int
        ``k`` >= 0; 0 gives the innovations ``y_j - h(x̂_j)``.
    dt : float, s
        Sampling period.
    integrator : str
        The model's integrator ('euler' or 'rk4'), as the observer's.

    Returns
    -------
    ``e[:, j] = y[:, j + k] - h(Φ_k(x̂_j))`` with ``Φ_k`` the model's flow over ``k`` samples
    under the recorded inputs, for ``j = 0 .. N - k - 1``.

    """
    if steps < 0:
        raise ValueError(f"prediction steps must be >= 0, got {steps}")
    b, n_samples, n = xhat.shape
    if n_samples <= steps:
        raise ValueError(f"{n_samples} samples cannot give a {steps}-step prediction")
    count = n_samples - steps
    u_b = u.to(xhat)
    u_b = u_b.unsqueeze(0).expand(b, -1, -1) if u_b.dim() == 2 else u_b
    step = get_integrator(integrator)
    x = xhat[:, :count].reshape(b * count, n)
    with torch.no_grad():
        for i in range(steps):
            u_i = u_b[:, i:i + count].reshape(b * count, -1) if plant.p else None
            x = plant.constrain(step(lambda z: plant.vector_field(z, u_i), x, dt))
        predicted = plant.output(x).reshape(b, count, -1)
    return y[:, steps:].to(xhat) - predicted


def prediction_rmse(errors: torch.Tensor, start: int = 0) -> np.ndarray:
    """
    Return each run's RMSE of prediction errors ``(B, M, m)`` from index ``start``, ``(B,)``.

    A run whose errors are not all finite (a diverged estimate) gets inf.
    """
    window = errors[:, start:]
    if window.shape[1] == 0:
        raise ValueError(f"no prediction error from index {start} on ({errors.shape[1]} in all)")
    value = window.pow(2).mean(dim=(1, 2)).sqrt()
    return torch.where(torch.isfinite(window).all(-1).all(-1), value,
                       torch.full_like(value, math.inf)).numpy()


def whiteness(innovations: torch.Tensor, max_lag: int = 20, start: int = 0) -> Dict[str, float]:
    """
    Return how white the innovations ``(B, N, m)`` are, from index ``start`` on.

    Per run and output, the normalised autocorrelation ``ρ(ℓ) = Σ e_j e_{j+ℓ} / Σ e_j²`` of
    the mean-removed innovations at lags ``1 .. max_lag``. White innovations have
    ``|ρ(ℓ)| < 1.96 / sqrt(N)`` at about 95 % of the lags (the classic whiteness test);
    an observer that leaves model error in them (too slow, or mistuned) has them
    correlated. Returns ``max_abs_rho`` (over runs, outputs and lags), ``mean_abs_rho``,
    ``outside_fraction`` (the share of lags beyond the 95 % band) and ``band``.
    """
    e = innovations[:, start:].to(torch.float64)
    e = e - e.mean(dim=1, keepdim=True)
    n_samples = e.shape[1]
    lags = min(max_lag, n_samples - 1)
    if lags < 1:
        raise ValueError(f"{n_samples} innovations give no lag to test")
    energy = e.pow(2).sum(dim=1)  # (B, m)
    rho = torch.stack([(e[:, lag:] * e[:, :-lag]).sum(dim=1) / energy
                       for lag in range(1, lags + 1)], dim=-1)  # (B, m, lags)
    rho = torch.where(torch.isfinite(rho), rho, torch.ones_like(rho))
    band = 1.96 / math.sqrt(n_samples)
    return {"max_abs_rho": float(rho.abs().max()), "mean_abs_rho": float(rho.abs().mean()),
            "outside_fraction": float((rho.abs() > band).double().mean()), "band": band}


def state_free_score(plant: Plant, u: torch.Tensor, y: torch.Tensor, xhat: torch.Tensor,
                     steps: int, dt: float, integrator: str = "euler",
                     start: int = 0, bad: Optional[np.ndarray] = None) -> float:
    """
    Return the state-free tuning objective: the mean ``steps``-ahead prediction RMSE.

    Over the runs, from index ``start``; inf if any run diverged (``bad``, (B,) bool, or
    non-finite errors). The measurements' noise sets its floor, whatever the observer.
    """
    if bad is not None and bool(np.asarray(bad).any()):
        return math.inf
    per_run = prediction_rmse(output_prediction_errors(plant, u, y, xhat, steps, dt,
                                                       integrator), start)
    return float(per_run.mean()) if np.isfinite(per_run).all() else math.inf
