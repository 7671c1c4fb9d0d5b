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
The comparison report: every method tuned and scored on the same test sets (issue 5).

The protocol (test sets, tuning, score) is :mod:`nn_smo_ros.evaluation`'s; this module runs
it for one system and writes the report, its JSON and its figures.
"""
from __future__ import annotations

import json
import platform
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence

import numpy as np
import torch

from nn_smo_ros.config import Config
from nn_smo_ros.core.metrics import Headline
from nn_smo_ros.evaluation import (BUDGET, METHODS, TestSet, candidates, make_estimator,
                                   make_test_sets, run_method, score)


@dataclass
class MethodResult:
    """One method: its tuned parameters and its metrics per test set."""

    method: str
    params: Dict[str, Any]
    validation_score: float
    candidates_tried: int
    tuning_time_s: float
    metrics: Dict[str, Dict[str, Any]] = field(default_factory=dict)
    errors: Dict[str, np.ndarray] = field(default_factory=dict)  # set -> (B, N) error norms
    named_estimate: Optional[np.ndarray] = None  # (N, n) on the named condition, for figures


def compare(cfg: Config, gain_network: Optional[torch.nn.Module], sets: Dict[str, TestSet],
            methods: Sequence[str] = METHODS, budget: int = BUDGET,
            progress: Optional[Callable[[str], None]] = None) -> Dict[str, MethodResult]:
    """Tune each method on ``sets['validation']``, then score it on every other set."""
    results: Dict[str, MethodResult] = {}
    for method in methods:
        if method in ("nn_smc", "nn") and gain_network is None:
            continue
        start = time.perf_counter()
        best, best_score, tried = None, float("inf"), 0
        for params in candidates(cfg, method, budget):
            tried += 1
            try:
                _, m = run_method(cfg, make_estimator(cfg, method, params, gain_network),
                                  sets["validation"])
                value = score(m)
            except (RuntimeError, ValueError):  # e.g. a singular innovation covariance
                value = float("inf")
            if best is None or value < best_score:
                best, best_score = params, value
        result = MethodResult(method, best, best_score, tried, time.perf_counter() - start)
        estimator = make_estimator(cfg, method, best, gain_network)
        for name, test_set in sets.items():
            if name == "validation":
                continue
            xhat, metrics = run_method(cfg, estimator, test_set)
            result.metrics[name] = metrics
            result.errors[name] = np.linalg.norm(test_set.trajectories.x.numpy() - xhat, axis=-1)
            if name == "named":
                result.named_estimate = xhat[0]
        results[method] = result
        if progress:
            progress(f"{method}: tuned over {tried} candidate(s) in {result.tuning_time_s:.1f} s, "
                     f"validation RMSE after transient {best_score:.3e}")
    return results


# ---- reporting ------------------------------------------------------------------------
def _pm(mean: float, std: float) -> str:
    if not np.isfinite(mean):
        return "—"
    return f"{mean:.3e} ± {std:.1e}"


def results_table(results: Dict[str, MethodResult], set_name: str) -> str:
    """Markdown table, method × metric, for one test set."""
    lines = ["| method | RMSE whole | RMSE after transient | MSE after transient | "
             "convergence (median) | settled | diverged |", "|---|---|---|---|---|---|---|"]
    for method, r in results.items():
        m = r.metrics.get(set_name)
        if m is None:
            continue
        h = Headline.of(m)
        median = h.convergence_time_s
        lines.append(
            f"| {method} | {_pm(h.rmse_whole, h.rmse_whole_std)} | "
            f"{_pm(h.rmse_after_transient, h.rmse_after_transient_std)} | "
            f"{_pm(h.mse_after_transient, h.mse_after_transient_std)} | "
            f"{'never' if not np.isfinite(median) else f'{median:.2f} s'} | "
            f"{h.settled_fraction * 100:.0f} % | {h.diverged} / {h.trajectories} |")
    return "\n".join(lines)


def describe_params(params: Dict[str, Any]) -> str:
    """Tuned parameters in one short line."""
    def fmt(v):
        if isinstance(v, list):
            return "[" + ", ".join(f"{x:.3g}" for x in v) + "]"
        return f"{v:.3g}" if isinstance(v, float) else str(v)
    return ", ".join(f"{k} = {fmt(v)}" for k, v in params.items()) or "(trained; no tuning)"


@dataclass
class ComparisonReport:
    """What :func:`write_comparison` produced."""

    results: Dict[str, MethodResult]
    report: Path
    data: Path
    figures: List[Path]
    wall_time_s: float


def write_comparison(cfg: Config, gain_network: Optional[torch.nn.Module], model_name: str,
                     output: Path, stem: str, trajectories: int = 50, validation: int = 20,
                     budget: int = BUDGET, horizon: Optional[float] = None,
                     methods: Sequence[str] = METHODS, quick: bool = False,
                     progress: Optional[Callable[[str], None]] = None) -> ComparisonReport:
    """
    Run the whole protocol on one system and write ``<stem>.md``, ``<stem>.json`` and the figures.

    The figures: error norm over time per set; true vs estimated on the named condition.
    """
    from nn_smo_ros.plotting import plot_estimates, plot_method_errors
    horizon = horizon or cfg.evaluation.horizon
    start = time.perf_counter()
    sets = make_test_sets(cfg, trajectories, cfg.evaluation.seed, horizon,
                          validation_count=validation)
    results = compare(cfg, gain_network, sets, methods, budget, progress=progress)
    wall = time.perf_counter() - start
    plant = cfg.plant
    output.mkdir(parents=True, exist_ok=True)
    t = sets["in_domain"].trajectories.t.numpy()
    figures = {}
    for set_name in ("in_domain", "out_of_domain", "named"):
        figures[set_name] = plot_method_errors(
            t, {m: r.errors[set_name] for m, r in results.items()},
            output / f"{stem}_errors_{set_name}.png",
            title=f"{plant.name} (y = {', '.join(plant.output_names)}): "
                  f"{set_name.replace('_', ' ')}")
    named = sets["named"]
    figures["trajectory"] = plot_estimates(
        t, named.trajectories.x[0].numpy(),
        {m: r.named_estimate for m, r in results.items() if r.named_estimate is not None},
        plant.state_names, output / f"{stem}_trajectory_named.png",
        title=f"{plant.name}: named condition x0 = {named.x0[0].numpy().round(3).tolist()}, "
              f"xhat0 = {named.xhat0[0].numpy().round(3).tolist()}",
        measured=plant.measured_states)
    lines = [f"# {plant.name}, y = {', '.join(plant.output_names)} ({cfg.source})", "",
             f"{trajectories} conditions per test set, {horizon:g} s each at dt = "
             f"{cfg.dt:g} s ({cfg.observer.integrator}); measurement noise std "
             f"{cfg.simulation.measurement_noise_std:g}, process noise "
             f"{cfg.simulation.process_noise_std:g}; the plant (the truth) integrated with "
             f"{cfg.simulation.integrator} in {cfg.simulation.substeps} step(s) per "
             f"sample. Baselines tuned on {validation} validation conditions, {budget} "
             f"candidates each. After-transient window: t >= {cfg.evaluation.transient:g} s; "
             f"convergence: error norm below {cfg.evaluation.threshold:g} from then on. "
             f"Model: {model_name or 'none'}."
             + (" **Quick mode: tiny sets, not results.**" if quick else ""), ""]
    for set_name in ("in_domain", "out_of_domain", "named"):
        lines += [f"## {set_name.replace('_', ' ')}", "", results_table(results, set_name), "",
                  f"![errors]({figures[set_name].name})", ""]
    lines += ["## Named condition: true vs estimated", "",
              f"![trajectories]({figures['trajectory'].name})", ""]
    lines += ["## Tuned parameters", "",
              "| method | parameters | validation RMSE after transient |", "|---|---|---|"]
    lines += [f"| {m} | {describe_params(r.params)} | {r.validation_score:.3e} |"
              for m, r in results.items()]
    lines += ["", f"Machine: {platform.platform()}, torch {torch.__version__}; wall time "
              f"{wall:.0f} s."]
    report = output / f"{stem}.md"
    report.write_text("\n".join(lines) + "\n")
    data = {m: {"params": r.params, "validation_score": r.validation_score,
                "metrics": r.metrics} for m, r in results.items()}
    data_path = output / f"{stem}.json"
    data_path.write_text(json.dumps({"config": cfg.source, "model": model_name, "quick": quick,
                                     "trajectories": trajectories, "horizon_s": horizon,
                                     "budget": budget, "wall_time_s": wall, "methods": data},
                                    separators=(",", ":"), default=float))  # compact: 1/3
    return ComparisonReport(results, report, data_path, list(figures.values()), wall)
