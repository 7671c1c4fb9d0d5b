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
it for one system and writes the report, its JSON and its figures, and redraws the figures
of a saved comparison without tuning anything again (:func:`redraw_figures`).
"""
from __future__ import annotations

import json
import math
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
from nn_smo_ros.results_file import dump_json, load_json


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
        results[method] = scored(cfg, gain_network, sets, MethodResult(
            method, best, best_score, tried, time.perf_counter() - start))
        result = results[method]
        if progress:
            progress(f"{method}: tuned over {tried} candidate(s) in {result.tuning_time_s:.1f} s, "
                     f"validation RMSE after transient {best_score:.3e}")
    return results


def scored(cfg: Config, gain_network: Optional[torch.nn.Module], sets: Dict[str, TestSet],
           result: MethodResult) -> MethodResult:
    """
    Return ``result`` scored with its parameters on every set of ``sets`` but ``validation``.

    Fills its metrics per set, its error norms ``(B, N)`` per set (the figures' curves) and
    its estimate ``(N, n)`` on the named condition.
    """
    estimator = make_estimator(cfg, result.method, result.params, gain_network)
    for name, test_set in sets.items():
        if name == "validation":
            continue
        xhat, metrics = run_method(cfg, estimator, test_set)
        result.metrics[name] = metrics
        result.errors[name] = np.linalg.norm(test_set.trajectories.x.numpy() - xhat, axis=-1)
        if name == "named":
            result.named_estimate = xhat[0]
    return result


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
    Run the whole protocol on one system; write ``<stem>.md``, ``<stem>.json.gz``, the figures.

    The figures: error norm over time per set; true vs estimated on the named condition.
    """
    horizon = horizon or cfg.evaluation.horizon
    start = time.perf_counter()
    sets = make_test_sets(cfg, trajectories, cfg.evaluation.seed, horizon,
                          validation_count=validation)
    results = compare(cfg, gain_network, sets, methods, budget, progress=progress)
    wall = time.perf_counter() - start
    plant = cfg.plant
    figures = draw_figures(cfg, sets, results, output, stem)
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
    # Compact and compressed: every run's metrics, about a tenth of indented JSON.
    data_path = dump_json({"config": cfg.source, "model": model_name, "quick": quick,
                           "trajectories": trajectories, "horizon_s": horizon, "budget": budget,
                           "wall_time_s": wall, "methods": data}, output / f"{stem}.json.gz")
    return ComparisonReport(results, report, data_path, list(figures.values()), wall)


def draw_figures(cfg: Config, sets: Dict[str, TestSet], results: Dict[str, MethodResult],
                 output: Path, stem: str) -> Dict[str, Path]:
    """
    Draw a comparison's figures into ``output``; return them by name.

    The error norm over time of every method per test set (``<stem>_errors_<set>.png``),
    and true against estimated states on the named condition
    (``<stem>_trajectory_named.png``).
    """
    from nn_smo_ros.plotting import plot_estimates, plot_method_errors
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
    return figures


#: How far a redrawn method's metrics may lie from the saved ones, relative and absolute
#: (state units): the report prints four significant digits, and a change of the code at
#: round-off moves a metric on the model's floor by less (system 5's high-gain MAE of
#: 2.1e−11 by 3e−17; after the UKF's update was rewritten, system 2's UKF MAE of 4.5e−7 out
#: of the box by 1e−5 of itself); more means the figure would not show the run the report
#: tabulates.
REDRAW_RTOL, REDRAW_ATOL = 1e-4, 1e-12


def _differences(saved: Any, now: Any, path: str = "") -> List[str]:
    """Return where two metric trees differ beyond :data:`REDRAW_RTOL` (NaN equals NaN)."""
    if isinstance(saved, dict) and isinstance(now, dict):
        return [d for k in sorted(set(saved) | set(now))
                for d in (_differences(saved[k], now[k], f"{path}.{k}")
                          if k in saved and k in now else [f"{path}.{k} (missing)"])]
    if isinstance(saved, list) and isinstance(now, list) and len(saved) == len(now):
        return [d for k, (a, b) in enumerate(zip(saved, now))
                for d in _differences(a, b, f"{path}[{k}]")]
    if isinstance(saved, (int, float)) and isinstance(now, (int, float)):
        a, b = float(saved), float(now)
        same = (math.isnan(a) and math.isnan(b)) or a == b or (  # inf equals only itself
            math.isfinite(a) and math.isfinite(b)
            and abs(a - b) <= REDRAW_RTOL * max(abs(a), abs(b)) + REDRAW_ATOL)
        return [] if same else [f"{path}: saved {a:.9g}, now {b:.9g}"]
    return [] if saved == now else [f"{path}: saved {saved!r}, now {now!r}"]


def redraw_figures(cfg: Config, gain_network: Optional[torch.nn.Module], data_path: Path,
                   output: Path, stem: str) -> Dict[str, Path]:
    """
    Redraw the figures of the comparison saved at ``data_path`` (its ``<stem>.json.gz``).

    Nothing is tuned again: the test sets are drawn again from their seeds and each saved
    method is run with its saved parameters. Refused (ValueError, naming the numbers) where
    a method's metrics differ from the saved ones beyond :data:`REDRAW_RTOL`, before any
    figure is written: the figures must show the run the report tabulates.
    """
    saved = load_json(data_path)
    sets = make_test_sets(cfg, int(saved["trajectories"]), cfg.evaluation.seed,
                          float(saved["horizon_s"]))
    results = {}
    for method, record in saved["methods"].items():
        if method in ("nn_smc", "nn") and gain_network is None:
            raise ValueError(f"{data_path}: method '{method}' needs the gain network "
                             f"'{saved['model']}', and none was given")
        results[method] = scored(cfg, gain_network, sets, MethodResult(
            method, record["params"], record["validation_score"], 0, 0.0))
        wrong = _differences(record["metrics"], _plain(results[method].metrics))
        if wrong:
            raise ValueError(f"{data_path}: method '{method}' run again with its saved "
                             f"parameters does not give its saved metrics ({len(wrong)} "
                             f"differ, first {wrong[:3]}); expected agreement to "
                             f"{REDRAW_RTOL:g} relative + {REDRAW_ATOL:g}: the code or "
                             "the model changed since, so run the comparison again instead")
    return draw_figures(cfg, sets, results, output, stem)


def _plain(value: Any) -> Any:
    """Return ``value`` as its JSON form (what the saved metrics were written as)."""
    return json.loads(json.dumps(value, default=float))
