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
The honest bar (issue 16): the classical observers tuned as an expert would, and the verdict.

Every baseline runs the RK4 model of the configured (nominal) plant, one step per sample,
with the observer's saturation box, and is tuned twice on the v2 conditions
(:mod:`experiments.conditions_v2`), again for every variant:

* **oracle**: the candidate with the lowest mean true-state RMSE after the transient on
  the ``tuning`` set (none of its runs diverged): the best the method can do;
* **state-free**: the candidate with the lowest mean :data:`AHEAD`-ahead output prediction
  RMSE after the transient on the ``training`` set's measurements (the learned
  observer's own training conditions), with no true state: what a user can do.

Candidates (all of one method in one batched rollout): EKF and UKF over the log grid
:data:`KALMAN_Q` × :data:`KALMAN_R` × :data:`KALMAN_P0`; the high-gain observer over
:data:`HIGH_GAIN_THETAS`; the constant-gain (Luenberger-type) observer over
:data:`CONSTANT_GAIN_CANDIDATES` seeded random gains. The learned observer is the shipped
model, run as its configuration runs it.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np
import torch

from nn_smo_ros.config import Config
from nn_smo_ros.core.baselines import (ExtendedKalmanFilter, FilterSettings,
                                       UnscentedKalmanFilter, high_gain_settings)
from nn_smo_ros.core.choices import FILTER_MODES
from nn_smo_ros.core.metrics import Headline
from nn_smo_ros.core.observer import Observer
from nn_smo_ros.core.riccati import RiccatiObservers
from nn_smo_ros.core.riccati_training import ahead_steps
from nn_smo_ros.core.scorecard import output_prediction_errors
from nn_smo_ros.evaluation import TestSet, diverged_runs, make_estimator, score_estimate

from experiments.conditions_v2 import TEST_SETS, Conditions

BASELINES = ("ekf", "ukf", "high_gain", "constant_gain")
TUNINGS = ("oracle", "state_free")
#: The Kalman filters' grid: process-noise intensity (Q = q dt I), measurement-noise
#: variance (R = r I), initial covariance (P0 = p0 I); 10 x 9 x 2 = 180 candidates.
KALMAN_Q = tuple(10.0 ** k for k in range(-9, 1))
KALMAN_R = tuple(10.0 ** k for k in range(-8, 1))
KALMAN_P0 = (0.1, 3.0)
#: The high-gain observer's θ, 1/s: 40 values, log-spaced.
HIGH_GAIN_THETAS = tuple(float(v) for v in np.logspace(-1.0, 2.0, 40))
CONSTANT_GAIN_CANDIDATES = 60
#: The state-free objective's prediction horizon is the core's
#: (:func:`nn_smo_ros.core.riccati_training.ahead_steps`): a tenth of the transient
#: window, at least ten samples, long enough for the unmeasured states to reach the output.
#: Predictions from every so many samples (the objective's cost, not its meaning).
AHEAD_EVERY = 10


def candidates(cfg: Config, method: str) -> List[Dict[str, Any]]:
    """Return every candidate tried for ``method``, in order."""
    if method in ("ekf", "ukf"):
        return [{"q": q, "r": r, "p0": p0} for q in KALMAN_Q for r in KALMAN_R
                for p0 in KALMAN_P0]
    if method == "high_gain":
        return [{"theta": th} for th in HIGH_GAIN_THETAS]
    if method == "constant_gain":
        gen = np.random.default_rng(0)
        size = cfg.plant.n * cfg.plant.m
        return [{"gain": [float(gen.choice([-1.0, 1.0]) * 10 ** gen.uniform(-1.0, 1.5))
                          for _ in range(size)]} for _ in range(CONSTANT_GAIN_CANDIDATES)]
    raise ValueError(f"unknown baseline '{method}'; expected one of {list(BASELINES)}")


def baseline_config(cfg: Config) -> Config:
    """Return the configuration the baselines run: the observer's, with the RK4 model."""
    return cfg.with_overrides({"observer.integrator": "rk4"})


def _batched_estimator(cfg: Config, method: str, params: Sequence[Dict[str, Any]],
                       repeat: int):
    """One estimator running every candidate of ``params`` on ``repeat`` conditions each."""
    plant, dt = cfg.plant, cfg.dt
    lower, upper = cfg.estimate_box()
    if method in ("ekf", "ukf"):
        q, r, p0 = (torch.tensor([c[k] for c in params], dtype=torch.float64)
                    .repeat_interleave(repeat) for k in ("q", "r", "p0"))
        cls = ExtendedKalmanFilter if method == "ekf" else UnscentedKalmanFilter
        return cls(plant, FilterSettings(dt=dt, q=q, r=r, p0=p0, integrator="rk4",
                                         estimate_lower=lower, estimate_upper=upper))
    if method == "high_gain":
        gains = [high_gain_settings(plant, c["theta"], dt, "rk4").constant_gain for c in params]
    else:
        gains = [c["gain"] for c in params]
    settings = cfg.observer_settings(mode="constant")
    settings.integrator, settings.constant_gain = "rk4", gains[0]
    observer = Observer(plant, settings)
    observer.constant_gain = torch.tensor(gains, dtype=torch.float64).reshape(
        len(gains), plant.n, plant.m).repeat_interleave(repeat, dim=0)
    return observer


def tuning_objectives(cfg: Config, method: str, params: Sequence[Dict[str, Any]],
                      conditions: Conditions, tuning: str, device: str = "cpu") -> np.ndarray:
    """
    Return each candidate's objective, ``(len(params),)``: inf where any run diverged.

    ``oracle``: mean true-state RMSE after the transient on the ``tuning`` set;
    ``state_free``: mean :func:`ahead_steps`-ahead output prediction RMSE after the
    transient on the ``training`` set. The rollout runs on ``device``.
    """
    test_set = conditions.sets["tuning" if tuning == "oracle" else "training"]
    traj, count = test_set.trajectories, len(test_set.x0)
    estimator = _batched_estimator(cfg, method, params, count)
    t, u = traj.t.to(device), traj.u.to(device)
    y = traj.y.to(device).repeat(len(params), 1, 1)
    with torch.no_grad():
        try:
            xhat = estimator.rollout(t, u, y, test_set.xhat0.to(device).repeat(len(params), 1)
                                     ).xhat
        except (RuntimeError, ValueError):  # a numerical failure: every candidate lost
            return np.full(len(params), math.inf)
    x = traj.x.to(device).repeat(len(params), 1, 1)
    bad = diverged_runs(x, xhat)
    dt = cfg.dt
    start = min(int(math.ceil(conditions.transient / dt - 1e-9)), traj.t.shape[0] - 1)
    if tuning == "oracle":
        per_run = (x[:, start:] - xhat[:, start:]).pow(2).mean(dim=(1, 2)).sqrt()
    else:
        steps = ahead_steps(dt, conditions.transient)
        if traj.t.shape[0] - start <= steps:
            start = 0  # a short (quick) run: the whole record
        errors = output_prediction_errors(cfg.plant, u[start:], y[:, start:],
                                          xhat[:, start:].nan_to_num(), steps, dt, "rk4",
                                          every=AHEAD_EVERY)
        per_run = errors.pow(2).mean(dim=(1, 2)).sqrt()
    per_run = torch.where(bad | ~torch.isfinite(per_run), torch.full_like(per_run, math.inf),
                          per_run)
    return per_run.reshape(len(params), count).mean(dim=1).cpu().numpy()


@dataclass
class Tuned:
    """One baseline tuned one way: the kept candidate and how it was found."""

    method: str
    tuning: str
    params: Dict[str, Any]
    objective: float
    candidates: int
    seconds: float


def tune(cfg: Config, method: str, conditions: Conditions, tuning: str,
         device: str = "cpu") -> Tuned:
    """Tune ``method`` on the v2 conditions, ``oracle`` or ``state_free``, on ``device``."""
    start = time.perf_counter()
    params = candidates(cfg, method)[::conditions.sizes.candidate_stride]
    objectives = tuning_objectives(cfg, method, params, conditions, tuning, device)
    best = int(np.argmin(objectives))  # the first of equal ones: the grid's order
    return Tuned(method, tuning, params[best], float(objectives[best]), len(params),
                 time.perf_counter() - start)


def score_sets(cfg: Config, estimator, sets: Dict[str, TestSet], copies: int = 1
               ) -> List[Dict[str, Dict[str, Any]]]:
    """
    Score ``estimator`` on every test set in one batched rollout.

    The estimator runs ``copies`` candidates (batch rows ``k · R .. (k+1) · R - 1`` for
    candidate ``k``, ``R`` the test sets' rows together). Returns per candidate the
    :class:`Headline` of every test set, as dicts.
    """
    parts = [sets[name] for name in TEST_SETS]
    traj = parts[0].trajectories
    x = torch.cat([p.trajectories.x for p in parts])
    y = torch.cat([p.trajectories.y for p in parts])
    xhat0 = torch.cat([p.xhat0 for p in parts])
    rows = len(x)
    try:
        with torch.no_grad():
            xhat = estimator.rollout(traj.t, traj.u, y.repeat(copies, 1, 1),
                                     xhat0.repeat(copies, 1)).xhat.numpy().copy()
    except (RuntimeError, ValueError):  # a numerical failure of the method: every run diverged
        xhat = np.full((copies * rows,) + tuple(x.shape[1:]), np.nan)
    t, x = traj.t.numpy(), x.numpy()
    scores = []
    for k in range(copies):
        start, mine = 0, {}
        for name, part in zip(TEST_SETS, parts):
            stop = start + len(part.x0)
            block = xhat[k * rows + start:k * rows + stop]
            mine[name] = Headline.of(score_estimate(cfg, t, x[start:stop], block)[1]).as_dict()
            start = stop
        scores.append(mine)
    return scores


def scoring_config(cfg: Config, conditions: Conditions) -> Config:
    """Return the configuration the metrics read: with the conditions' transient window."""
    return cfg.with_overrides({"evaluation.transient": conditions.transient})


class FilteredEstimate:
    """A Riccati observer reporting ``x̂(k|k)`` at index ``k`` (the last as predicted)."""

    def __init__(self, observer: RiccatiObservers) -> None:
        self.observer = observer

    def rollout(self, t, u, y, xhat0):
        out = self.observer.rollout(t, u, y, xhat0)
        out.xhat = torch.cat([out.filtered, out.xhat[:, -1:]], dim=1)
        return out


def score_ours(cfg: Config, conditions: Conditions, gain_network: torch.nn.Module,
               model_sha256: Optional[str] = None) -> Dict[str, Any]:
    """
    Score the shipped model on every test set, run as its configuration runs it.

    ``sets`` is the estimate at each stamp before that measurement, ``x̂(k|k−1)`` (every
    baseline's information set). A filter mode (``riccati``) also gets ``sets_filtered``,
    its published ``x̂(k|k)``. ``model_sha256`` marks which model file was scored.
    """
    ours_cfg = scoring_config(cfg, conditions)
    estimator = make_estimator(ours_cfg, cfg.observer.mode, {}, gain_network)
    ours = {"mode": cfg.observer.mode, "model": cfg.observer.model,
            "model_sha256": model_sha256, "integrator": cfg.observer.integrator,
            "sets": score_sets(ours_cfg, estimator, conditions.sets)[0]}
    if cfg.observer.mode in FILTER_MODES:
        ours["sets_filtered"] = score_sets(ours_cfg, FilteredEstimate(estimator),
                                           conditions.sets)[0]
    return ours


def run_variant(cfg: Config, conditions: Conditions, gain_network: Optional[torch.nn.Module],
                baselines: Sequence[str] = BASELINES, device: str = "cpu",
                progress: Optional[Callable[[str], None]] = None,
                model_sha256: Optional[str] = None) -> Dict[str, Any]:
    """
    Tune every baseline both ways on one configuration and variant, and score everything.

    The tuning's batched rollouts run on ``device``; the scoring runs on the CPU. Ours is
    :func:`score_ours` (``model_sha256``: the model file's).

    Returns a JSON-able record: the conditions (noise σ, perturbed coefficients, hashes),
    per method and tuning the kept parameters and the scores per test set, and ours.
    """
    start = time.perf_counter()
    base_cfg = scoring_config(baseline_config(cfg), conditions)
    record: Dict[str, Any] = {
        "config": conditions.config, "variant": conditions.variant.name,
        "noise_std": conditions.noise_std, "perturbed": conditions.perturbed,
        "hashes": conditions.hashes(), "horizon_s": conditions.horizon,
        "transient_s": conditions.transient, "methods": {}}
    for method in baselines:
        tuned = [tune(base_cfg, method, conditions, tuning, device) for tuning in TUNINGS]
        rows = sum(len(conditions.sets[name].x0) for name in TEST_SETS)
        scores = score_sets(base_cfg, _batched_estimator(base_cfg, method,
                                                         [t.params for t in tuned], rows),
                            conditions.sets, copies=len(tuned))
        record["methods"][method] = {
            t.tuning: {"params": t.params, "objective": t.objective,
                       "candidates": t.candidates, "tuning_s": t.seconds, "sets": sc}
            for t, sc in zip(tuned, scores)}
        if progress:
            progress("  " + "; ".join(f"{method} {t.tuning}: {t.candidates} candidates in "
                                      f"{t.seconds:.1f} s, objective {t.objective:.3e}"
                                      for t in tuned))
    if gain_network is not None:
        record["ours"] = score_ours(cfg, conditions, gain_network, model_sha256)
    record["seconds"] = time.perf_counter() - start
    return record


# ---- the verdict ----------------------------------------------------------------------
#: Two RMSEs within this ratio, or both below :data:`RMSE_FLOOR`, are a tie.
RMSE_TIE = 1.05
#: The RMSE below which an estimate sits on the RK4 model's own discretisation floor.
RMSE_FLOOR = 1e-8


def _compare(ours: float, bar: float, tie_ratio: float, floor: float) -> int:
    """Return 1 (ours better), 0 (a tie) or -1 (worse) for lower-is-better figures."""
    if not math.isfinite(ours) and not math.isfinite(bar):
        return 0
    if ours <= floor and bar <= floor:
        return 0
    if math.isfinite(ours) and math.isfinite(bar) and max(ours, bar) <= tie_ratio * min(ours, bar):
        return 0
    return 1 if ours < bar else -1


@dataclass
class Bar:
    """The best baseline of one tuning on one set: its RMSE and settling, and whose."""

    rmse: float
    rmse_method: str
    settling: float
    settling_method: str
    diverged: int


def best_baseline(record: Dict[str, Any], tuning: str, set_name: str) -> Bar:
    """
    Return the bar of one tuning on one set: each metric's best baseline, on the test set.

    Chosen after the fact, on the test set itself: the hardest bar there is. A baseline
    with diverged runs is a candidate only where every baseline has some.
    """
    entries = [(m, Headline(**t[tuning]["sets"][set_name]))
               for m, t in record["methods"].items()]
    sound = [e for e in entries if e[1].diverged == 0] or entries
    rmse_m, rmse_h = min(sound, key=lambda e: e[1].rmse_after_transient)
    settle_m, settle_h = min(sound, key=lambda e: e[1].convergence_time_s)
    return Bar(rmse_h.rmse_after_transient, rmse_m, settle_h.convergence_time_s, settle_m,
               min(e[1].diverged for e in entries))


def verdict(record: Dict[str, Any], tuning: str, dt: float) -> Tuple[str, Dict[str, Any]]:
    """
    Return ``won``, ``tied`` or ``lost`` for ours against one bar, and the per-set detail.

    Won: lower RMSE after the transient and faster median settling than the bar (each
    metric's best baseline) both in and out of the training box, with no diverged run.
    Tied: no metric worse, at least one a tie (:data:`RMSE_TIE`, :data:`RMSE_FLOOR`;
    settling times within one sample). Lost otherwise.
    """
    detail, outcomes = {}, []
    for set_name in ("in_domain", "out_of_domain"):
        ours = Headline(**record["ours"]["sets"][set_name])
        bar = best_baseline(record, tuning, set_name)
        rmse = _compare(ours.rmse_after_transient, bar.rmse, RMSE_TIE, RMSE_FLOOR)
        settle = _compare(ours.convergence_time_s, bar.settling, 1.0, 0.0)
        if math.isfinite(ours.convergence_time_s) and math.isfinite(bar.settling) and \
                abs(ours.convergence_time_s - bar.settling) <= dt * (1 + 1e-9):
            settle = 0
        if ours.diverged > bar.diverged:
            rmse = -1
        outcomes += [rmse, settle]
        detail[set_name] = {"ours": ours, "bar": bar, "rmse": rmse, "settling": settle}
    if min(outcomes) < 0:
        return "lost", detail
    return ("won" if min(outcomes) > 0 else "tied"), detail
