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
The test sets and the method registry every estimator is scored with (issue 5).

The research bench (``experiments/``: the comparison, the reproduction, the ablation ladder) and
the tests score estimators with these, so that every method meets exactly the same data.

Protocol, for one configured system:

* **Test sets**, simulated once and shared by every method (same dt, integrator, noise
  realisation and initial errors): ``in_domain``, initial conditions drawn (Latin
  hypercube) inside the training boxes with the evaluation seed; ``out_of_domain``, drawn
  from the boxes doubled about their centres but outside the training boxes; ``named``,
  the paper's test condition (``evaluation.named_x0`` / ``named_xhat0``, by default the
  configured ``simulation.x0`` / ``observer.xhat0``). A condition from which the *plant
  itself* escapes (its simulated state not finite, or beyond ``observer.divergence_bound``,
  as the Rössler system does from some initial states with ``x3 < 0``) is not a test of
  an observer: it is drawn again from the same region (:func:`plant_bounded_set`).
* **Tuning**: every method with free parameters is tuned on a separate ``validation``
  set (in domain, another seed) by searching a stated candidate list (:data:`BUDGET`
  candidates per method, seeded), keeping the candidate with the lowest mean RMSE after
  the transient and no divergence. Test sets are never used for tuning.
* **Score**: the core's metrics, mean ± std over the conditions of a set, over the whole
  horizon and after ``evaluation.transient``; convergence time is the median time after
  which the error norm stays below ``evaluation.threshold``. A trajectory is *diverged*
  when its estimate is not finite or leaves ``100 × max(1, max |x|)``; diverged runs are
  counted and left out of the error means.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Dict, List, Optional, Tuple

import numpy as np
import torch

from .config import Config
from .core.baselines import (ExtendedKalmanFilter, FilterSettings, UnscentedKalmanFilter,
                             high_gain_settings)
from .core.choices import RICCATI_MODE
from .core.metrics import Headline, estimation_metrics
from .core.observer import Observer
from .core.riccati import RiccatiGain
from .core.simulation import Trajectories, sample_box
from .experiment import DTYPE, initial_conditions, observer_for, simulate_measurements

#: Methods compared: the paper's observer, its two ablations and the classical baselines.
METHODS = ("nn_smc", "nn", "smc", "luenberger", "high_gain", "ekf", "ukf")
#: Candidates tried per tunable method (the tuning budget).
BUDGET = 24


@dataclass
class TestSet:
    """Initial conditions and the simulated run every method is scored on."""

    name: str
    x0: torch.Tensor
    xhat0: torch.Tensor
    trajectories: Trajectories


def outside_box_sample(low, high, count: int, seed: int) -> torch.Tensor:
    """``count`` points of the box doubled about its centre, outside the original box."""
    lo, hi = torch.tensor(low, dtype=DTYPE), torch.tensor(high, dtype=DTYPE)
    centre, half = (lo + hi) / 2, (hi - lo) / 2
    gen = torch.Generator().manual_seed(seed)
    out: List[torch.Tensor] = []
    while sum(len(o) for o in out) < count:
        pts = centre + 2 * half * (
            2 * torch.rand(4 * count, len(low), generator=gen, dtype=DTYPE) - 1)
        inside = ((pts >= lo) & (pts <= hi)).all(-1)
        out.append(pts[~inside])
    return torch.cat(out)[:count]


def plant_escaped(cfg: Config, traj: Trajectories) -> torch.Tensor:
    """
    Return per run ``(B,)`` whether the simulated plant escapes.

    It escapes when its state is not finite or leaves ``observer.divergence_bound``
    somewhere on the horizon.
    """
    x = traj.x
    return ~torch.isfinite(x).all(-1).all(-1) | \
        (x.abs().nan_to_num(nan=math.inf) > cfg.observer.divergence_bound).any(-1).any(-1)


#: Redraws tried per set before :func:`plant_bounded_set` gives up.
MAX_REDRAWS = 20


def _constrained(cfg: Config, x0: torch.Tensor, xhat0: torch.Tensor):
    """Apply the plant's hard constraints to initial conditions (tank levels >= 0)."""
    if cfg.plant.state_lower is not None:
        x0, xhat0 = cfg.plant.constrain(x0), cfg.plant.constrain(xhat0)
    return x0, xhat0


def plant_bounded_set(cfg: Config, name: str,
                      draw: Callable[[int, int], Tuple[torch.Tensor, torch.Tensor]],
                      count: int, seed: int, horizon: float, noise_seed: int) -> TestSet:
    """
    Build a test set of ``count`` conditions on which the plant stays bounded over ``horizon``.

    The conditions are drawn by ``draw(count, seed) -> (x0, xhat0)``.

    Conditions from which the plant escapes are replaced by new draws from the same
    region (seeds ``seed + 1000 j``) and the set is simulated again; a set whose first draw
    has none is exactly that draw. Raises ValueError naming the set when ``MAX_REDRAWS``
    redraws cannot fill it.
    """
    x0, xhat0 = _constrained(cfg, *draw(count, seed))
    traj = simulate_measurements(cfg, x0, horizon, noise_seed)
    escaped = plant_escaped(cfg, traj)
    for j in range(1, MAX_REDRAWS + 1):
        if not escaped.any():
            return TestSet(name, x0, xhat0, traj)
        bad = int(escaped.sum())
        nx0, nxhat0 = _constrained(cfg, *draw(bad, seed + 1000 * j))
        x0, xhat0 = x0.clone(), xhat0.clone()
        x0[escaped], xhat0[escaped] = nx0, nxhat0
        traj = simulate_measurements(cfg, x0, horizon, noise_seed)
        escaped = plant_escaped(cfg, traj)
    raise ValueError(f"test set '{name}': the plant '{cfg.plant.name}' escapes from "
                     f"{int(escaped.sum())} of {count} initial conditions even after "
                     f"{MAX_REDRAWS} redraws; narrow the boxes (training.x0_low/high)")


def draw_plans(cfg: Config, count: int, seed: int, validation_count: int = 0
               ) -> Dict[str, Tuple[Callable, int, int]]:
    """
    Return per set ``(draw, count, seed)``, with ``draw(count, seed) -> (x0, xhat0)``.

    The sets ``in_domain`` and ``out_of_domain`` (``count`` each), ``named`` (the paper's
    one condition) and, if ``validation_count``, ``validation``: the draws every
    comparison and the v2 conditions share.
    """
    method = cfg.training.sampling
    box_x, box_xhat = cfg.ic_box("x0"), cfg.ic_box("xhat0")
    named = tuple(torch.tensor([v], dtype=DTYPE) for v in cfg.named_condition())
    plans: Dict[str, Tuple[Callable, int, int]] = {
        "in_domain": (lambda c, sd: initial_conditions(cfg, c, sd, include_default=False),
                      count, seed),
        "out_of_domain": (lambda c, sd: (outside_box_sample(*box_x, c, sd + 1),
                                         outside_box_sample(*box_xhat, c, sd + 2)), count, seed),
        "named": (lambda c, sd: named, 1, seed),
    }
    if validation_count:
        plans["validation"] = (lambda c, sd: (sample_box(*box_x, c, method, sd + 500, DTYPE),
                                              sample_box(*box_xhat, c, method, sd + 501, DTYPE)),
                               validation_count, seed)
    return plans


def make_test_sets(cfg: Config, count: int, seed: int, horizon: float,
                   validation_count: int = 0) -> Dict[str, TestSet]:
    """Make the shared sets (see the module docstring); ``validation`` too if asked for."""
    plans = draw_plans(cfg, count, seed, validation_count)
    sets = {}
    for k, (name, (draw, n, sd)) in enumerate(plans.items()):
        if name == "named":  # the paper's one condition, as it is
            x0, xhat0 = _constrained(cfg, *draw(1, sd))
            sets[name] = TestSet(name, x0, xhat0, simulate_measurements(cfg, x0, horizon,
                                                                        seed + 100 * k))
            continue
        sets[name] = plant_bounded_set(cfg, name, draw, n, sd, horizon, seed + 100 * k)
    return sets


# ---- the methods ---------------------------------------------------------------------
def _log_uniform(gen: np.random.Generator, low: float, high: float) -> float:
    return float(10 ** gen.uniform(math.log10(low), math.log10(high)))


def candidates(cfg: Config, method: str, budget: int = BUDGET, seed: int = 0) -> List[Dict]:
    """Return the parameter candidates tried when tuning ``method`` (empty: nothing to tune)."""
    gen = np.random.default_rng(seed)
    n = cfg.plant.n
    if method in ("nn_smc", "nn"):
        return [{}]  # the trained network, with the configured K0, alpha
    if method == "smc":
        grid = [{"k0": k0, "boundary_layer": phi, "alpha": cfg.observer.alpha}
                for k0 in (0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0)
                for phi in (0.01, 0.1, 1.0)]
        return grid[:budget]
    if method == "high_gain":
        return [{"theta": float(th)} for th in np.logspace(-1, 1.5, budget)]
    if method == "luenberger":
        out = []
        for _ in range(budget):
            out.append({"gain": [float(gen.choice([-1.0, 1.0]) * _log_uniform(gen, 0.1, 30.0))
                                 for _ in range(n * cfg.plant.m)]})
        return out
    if method in ("ekf", "ukf"):
        out = [{"q": 1e-3, "r": 1e-2, "p0": 1.0}]
        while len(out) < budget:
            out.append({"q": _log_uniform(gen, 1e-8, 1.0), "r": _log_uniform(gen, 1e-8, 1e-1),
                        "p0": _log_uniform(gen, 1e-2, 1e1)})
        return out
    raise ValueError(f"unknown method '{method}'; expected one of {list(METHODS)}")


def make_estimator(cfg: Config, method: str, params: Dict[str, Any],
                   gain_network: Optional[torch.nn.Module] = None):
    """
    Make an object with ``rollout(t, u, y, xhat0)`` for ``method`` with ``params``.

    ``riccati`` (observer.mode riccati) runs a learned Riccati gain, ``gain_network`` a
    :class:`.core.riccati.RiccatiGain`, with its own constants (``params`` unused).
    """
    plant, dt, integrator = cfg.plant, cfg.dt, cfg.observer.integrator
    if method == RICCATI_MODE:
        if not isinstance(gain_network, RiccatiGain):
            raise ValueError(f"method '{method}' needs a learned Riccati gain (a model file "
                             f"nn_smo_train with training.design riccati wrote), got "
                             f"{type(gain_network).__name__}")
        return observer_for(cfg, gain_network)
    if method in ("nn_smc", "nn"):
        if gain_network is None:
            raise ValueError(f"method '{method}' needs a trained gain network")
        return Observer(plant, cfg.observer_settings(mode=method), gain_network)
    if method == "smc":
        settings = cfg.observer_settings(mode="smc")
        settings.k0, settings.boundary_layer = params["k0"], params["boundary_layer"]
        settings.alpha = params["alpha"]
        return Observer(plant, settings)
    if method == "luenberger":
        settings = cfg.observer_settings(mode="constant")
        settings.constant_gain = list(params["gain"])
        return Observer(plant, settings)
    # Every method gets the observer's saturation of the estimate (Config.estimate_box).
    lower, upper = cfg.estimate_box()
    bounds = {"estimate_lower": lower, "estimate_upper": upper}
    if method == "high_gain":
        return Observer(plant, high_gain_settings(plant, params["theta"], dt, integrator,
                                                  **bounds))
    if method in ("ekf", "ukf"):
        cls = ExtendedKalmanFilter if method == "ekf" else UnscentedKalmanFilter
        return cls(plant, FilterSettings(dt=dt, q=params["q"], r=params["r"], p0=params["p0"],
                                         integrator=integrator, **bounds))
    raise ValueError(f"unknown method '{method}'; expected one of {list(METHODS)}")


def run_method(cfg: Config, estimator, test_set: TestSet) -> Tuple[np.ndarray, Dict[str, Any]]:
    """Estimates ``(B, N, n)`` (diverged runs as NaN) and the metrics on one set."""
    traj = test_set.trajectories
    x = traj.x.numpy()
    try:
        with torch.no_grad():
            xhat = estimator.rollout(traj.t, traj.u, traj.y, test_set.xhat0).xhat.numpy().copy()
    except (RuntimeError, ValueError):  # a numerical failure of the method: every run diverged
        xhat = np.full_like(x, np.nan)
    return score_estimate(cfg, traj.t.numpy(), x, xhat)


def diverged_runs(x: torch.Tensor, xhat: torch.Tensor) -> torch.Tensor:
    """
    Return per run ``(B,)`` whether the estimate is diverged.

    ``x``, ``xhat`` ``(B, N, n)``: diverged when the estimate is not finite or leaves
    ``100 × max(1, max |x|)`` (the run's own scale), the rule of every score and tuning.
    """
    scale = 100.0 * torch.clamp(x.abs().amax(dim=(1, 2)), min=1.0)
    return ~torch.isfinite(xhat).all(-1).all(-1) | (
        xhat.abs().nan_to_num(nan=math.inf).amax(dim=(1, 2)) > scale)


def score_estimate(cfg: Config, t: np.ndarray, x: np.ndarray, xhat: np.ndarray
                   ) -> Tuple[np.ndarray, Dict[str, Any]]:
    """
    Score estimates ``xhat`` ``(B, N, n)`` of true states ``x`` at times ``t`` ``(N,)``.

    A run whose estimate is not finite or leaves ``100 × max(1, max |x|)`` is diverged: it
    is set to NaN (changed in place) and left out of the error means. Returns ``xhat`` and
    the core's metrics with the configured transient and threshold.
    """
    bad = diverged_runs(torch.from_numpy(x), torch.from_numpy(xhat)).numpy()
    xhat[bad] = np.nan
    metrics = estimation_metrics(t, x, xhat, cfg.plant.state_names,
                                 cfg.evaluation.transient, cfg.evaluation.threshold)
    return xhat, metrics


def score(metrics: Dict[str, Any]) -> float:
    """Tuning objective: mean RMSE after the transient, inf if any run diverged."""
    return Headline.of(metrics).score()
