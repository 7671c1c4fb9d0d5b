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
from dataclasses import dataclass
from typing import Dict, List, NamedTuple, Optional, Sequence, Tuple

import numpy as np
import torch

from .integrators import get_integrator
from .systems import Plant


def output_prediction_errors(plant: Plant, u: torch.Tensor, y: torch.Tensor,
                             xhat: torch.Tensor, steps: int, dt: float,
                             integrator: str = "euler", every: int = 1) -> torch.Tensor:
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
    every : int
        Predict from every ``every``-th sample only (``j = 0, every, ...``): long horizons
        over large batches cost ``every`` times less.

    Returns
    -------
    ``e[:, i] = y[:, j + k] - h(Φ_k(x̂_j))`` with ``Φ_k`` the model's flow over ``k`` samples
    under the recorded inputs, for ``j = i · every`` in ``0 .. N - k - 1``
    (``(B, ceil((N - k) / every), m)``).

    """
    if steps < 0:
        raise ValueError(f"prediction steps must be >= 0, got {steps}")
    b, n_samples, n = xhat.shape
    if n_samples <= steps:
        raise ValueError(f"{n_samples} samples cannot give a {steps}-step prediction")
    if every < 1:
        raise ValueError(f"predictions from every {every}-th sample: expected every >= 1")
    origins = torch.arange(0, n_samples - steps, every, device=xhat.device)
    count = len(origins)
    u_b = u.to(xhat)
    u_b = u_b.unsqueeze(0).expand(b, -1, -1) if u_b.dim() == 2 else u_b
    step = get_integrator(integrator)
    x = xhat[:, origins].reshape(b * count, n)
    with torch.no_grad():
        for i in range(steps):
            u_i = u_b[:, origins + i].reshape(b * count, -1) if plant.p else None
            x = plant.constrain(step(lambda z: plant.vector_field(z, u_i), x, dt))
        predicted = plant.output(x).reshape(b, count, -1)
    return y[:, origins + steps].to(xhat) - predicted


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


def nis(innovations: torch.Tensor, innovation_cov: torch.Tensor, start: int = 0
        ) -> Dict[str, float]:
    """
    Return the normalised innovation squared of a Kalman filter, from index ``start`` on.

    ``NIS_k = e_kᵀ S_k⁻¹ e_k`` with the innovations ``e`` (B, N, m) and the covariances
    ``S`` (B, N-1, m, m) the filter predicted for them. A filter whose ``Q`` and ``R`` fit
    the data has ``NIS_k ~ χ²(m)``: its time average lies within ``m ± 1.96 sqrt(2m / K)``
    over ``K`` samples (``band``) about 95 % of the time; above it the filter trusts its
    model too much, below it too little. Returns ``mean``, ``band_low``, ``band_high``.
    """
    count = innovation_cov.shape[1]
    e = innovations[:, start:count].to(torch.float64)
    cov = innovation_cov[:, start:count].to(torch.float64)
    if e.shape[1] == 0:
        raise ValueError(f"no innovation with a covariance from index {start} on ({count})")
    values = (e[..., None, :] @ torch.linalg.solve(cov, e[..., None]))[..., 0, 0]
    m, samples = e.shape[-1], e.shape[1]
    half = 1.96 * math.sqrt(2.0 * m / samples)
    return {"mean": float(values.mean()), "band_low": m - half, "band_high": m + half}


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


#: The state-free Kalman filters' grid, a decade apart: process-noise intensities,
#: measurement-noise variances and initial covariances (13 x 10 x 3 = 390 candidates).
STATE_FREE_Q = tuple(10.0 ** k for k in range(-10, 3))
STATE_FREE_R = tuple(10.0 ** k for k in range(-8, 2))
STATE_FREE_P0 = (0.1, 1.0, 10.0)


@dataclass
class Card:
    """
    The state-free scores of one estimator on one recording.

    ``innovation_mean`` (m,) and ``innovation_rms`` (output units) of ``y_k - h(x̂_k)``;
    ``whiteness`` (:func:`whiteness`); ``prediction_rmse``: the ``prediction_steps``-ahead
    output prediction RMSE; ``true_rmse``: the state RMSE where the recording has the true
    state (a check of the scorecard, never an input of it); ``nis``: a Kalman filter's
    :func:`nis`, or the learned Riccati gain's (None for a gain network, which has no
    covariance). All from sample ``start`` on.
    """

    name: str
    params: Dict[str, float]
    innovation_mean: List[float]
    innovation_rms: float
    whiteness: Dict[str, float]
    prediction_steps: int
    prediction_rmse: float
    true_rmse: Optional[float] = None
    nis: Optional[Dict[str, float]] = None


def card(name: str, params: Dict[str, float], plant: Plant, u: torch.Tensor, y: torch.Tensor,
         xhat: torch.Tensor, steps: int, dt: float, integrator: str, start: int,
         x_true: Optional[torch.Tensor] = None, innovation_cov: Optional[torch.Tensor] = None
         ) -> Tuple[Card, torch.Tensor, torch.Tensor]:
    """
    Score one estimate ``xhat`` (1, N, n) of a recording ``u``, ``y`` (1, N, m).

    A Kalman filter's ``innovation_cov`` (1, N-1, m, m) adds its :func:`nis`.

    Returns the :class:`Card` and the errors it was computed from, for figures: the
    innovations (1, N, m) and the ``steps``-ahead prediction errors (1, N - steps, m).
    """
    all_innovations = output_prediction_errors(plant, u, y, xhat, 0, dt, integrator)
    predictions = output_prediction_errors(plant, u, y, xhat, steps, dt, integrator)
    innovations = all_innovations[:, start:]
    finite = bool(torch.isfinite(innovations).all())
    true_rmse = None
    if x_true is not None:
        known = torch.isfinite(x_true[0, start:]).all(-1)
        diff = (xhat[0, start:] - x_true[0, start:])[known]
        true_rmse = float(diff.pow(2).sum(-1).mean().sqrt()) if diff.numel() else None
    return Card(
        name, params,
        innovation_mean=innovations.mean(dim=(0, 1)).tolist() if finite else [math.inf],
        innovation_rms=float(innovations.pow(2).mean().sqrt()) if finite else math.inf,
        whiteness=whiteness(innovations) if finite else {"max_abs_rho": math.inf},
        prediction_steps=steps,
        prediction_rmse=float(prediction_rmse(predictions, start)[0]),
        true_rmse=true_rmse,
        nis=nis(all_innovations, innovation_cov, start)
        if innovation_cov is not None and finite else None), all_innovations, predictions


def tune_kalman_state_free(plant: Plant, filter_class, u: torch.Tensor, y: torch.Tensor,
                           xhat0: torch.Tensor, dt: float, integrator: str, steps: int,
                           start: int, q_values: Sequence[float] = STATE_FREE_Q,
                           r_values: Sequence[float] = STATE_FREE_R,
                           p0_values: Sequence[float] = STATE_FREE_P0,
                           every: int = 1) -> "StateFreeTuning":
    """
    Tune a Kalman filter on recordings from the measurements alone.

    Every (q, r, p0) of the grid filters each of the ``R`` recordings ``y`` (R, N, m), from
    ``xhat0`` (R, n), with the inputs ``u`` ((N, p) shared or (R, N, p)), all in one batched
    rollout; the one with the lowest mean ``steps``-ahead output prediction RMSE from
    ``start`` over the recordings is kept (predicted from every ``every``-th sample), a
    diverged recording counting as infinite. Returns a :class:`StateFreeTuning`.
    """
    from .baselines import FilterSettings
    grid = [(q, r, p0) for q in q_values for r in r_values for p0 in p0_values]
    runs, count = y.shape[0], len(grid)
    # Rows are candidate-major: candidate k filters recording j in row k * runs + j.
    q, r, p0 = (torch.tensor(values, dtype=torch.float64).repeat_interleave(runs)
                for values in zip(*grid))
    settings = FilterSettings(dt=dt, q=q, r=r, p0=p0, integrator=integrator)
    u_all = u if u.dim() == 2 else u.repeat(count, 1, 1)
    y_all = y.repeat(count, 1, 1)
    with torch.no_grad():
        rollout = filter_class(plant, settings).rollout(
            torch.arange(y.shape[1], dtype=torch.float64) * dt, u_all, y_all,
            xhat0.repeat(count, 1))
    xhat = rollout.xhat
    per_run = prediction_rmse(output_prediction_errors(plant, u_all, y_all, xhat, steps, dt,
                                                       integrator, every), start)
    per_run = np.where(np.isfinite(per_run), per_run, np.inf).reshape(count, runs)
    scores = per_run.mean(axis=1)
    best = int(np.argmin(scores))
    rows = slice(best * runs, (best + 1) * runs)
    params = dict(zip(("q", "r", "p0"), grid[best]))
    return StateFreeTuning(params, xhat[rows], scores, rollout.innovation_cov[rows])


class StateFreeTuning(NamedTuple):
    """
    What :func:`tune_kalman_state_free` found.

    ``params`` (q, r, p0) of the kept candidate, its estimates ``xhat`` (R, N, n) of the R
    recordings, every candidate's objective ``scores`` (candidates,), and the kept
    filter's innovation covariances ``innovation_cov`` (R, N-1, m, m).
    """

    params: Dict[str, float]
    xhat: torch.Tensor
    scores: np.ndarray
    innovation_cov: torch.Tensor
