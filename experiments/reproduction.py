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
Reproduction of the paper's seven examples against the classical observers (issue 5).

One list, :data:`VARIANTS`, names every benchmark system and variant of the paper with
its configuration file and the figures the paper reports for it. :func:`run_variant`
trains the variant's gain network when asked (or when it is not shipped), runs the
comparison protocol of :mod:`nn_smo_ros.evaluation` and returns its headline row;
:func:`paper_readings` measures the paper's method under the readings of its protocol
that the paper leaves open (metric window, noise level, how the truth is discretised);
:func:`write_summary` writes ``<output>/results.md`` (the documented one:
``docs/results.md``, with ``--output docs``). ``python -m experiments.reproduce`` drives it.

A *preset* is a set of parameter overrides applied to every variant's configuration;
``paper`` (no overrides: the configuration files are the paper's set-up) is the faithful
reproduction.
"""
from __future__ import annotations

import os
import platform
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence

import numpy as np
import torch

from nn_smo_ros.config import Config, load_config, resolve_share_file
from nn_smo_ros.core.metrics import Headline, estimation_metrics
from nn_smo_ros.core.model_file import check_model, load_model
from nn_smo_ros.core.observer import Observer
from nn_smo_ros.evaluation import BUDGET, METHODS
from nn_smo_ros.experiment import (document_evaluation, evaluate, initial_conditions,
                                   save_trained, simulate_measurements, train)
from nn_smo_ros.results_file import dump_json, load_json, saved_json

from experiments.comparison import MethodResult, redraw_figures, write_comparison


@dataclass(frozen=True)
class Variant:
    """
    One benchmark system/variant: its report name, configuration and the paper's figures.

    ``paper`` keys: 'mse', 'rmse', 'mae' (after the transient, as its reverse-Duffing
    table), 'settling_time_s', 'training_loss'.
    """

    key: str
    config: str
    title: str
    paper: Mapping[str, float] = field(default_factory=dict)


VARIANTS = (
    Variant("rossler", "rossler.yaml", "1: Rössler attractor, y = x2, noise 0.01",
            {"training_loss": 5.8e-3}),
    Variant("rossler_paper_dt", "rossler_paper_dt.yaml",
            "1: Rössler attractor at the paper's dt = 0.001", {"training_loss": 5.8e-3}),
    Variant("harmonic_oscillator", "harmonic_oscillator.yaml",
            "2: harmonic oscillator, unknown frequency, y = x1", {"training_loss": 8.64e-3}),
    Variant("sin_cos_oscillator", "sin_cos_oscillator.yaml", "3: y = x1",
            {"settling_time_s": 2.98}),
    Variant("sin_cos_oscillator_sum", "sin_cos_oscillator_sum.yaml", "3: y = x1 + x2"),
    Variant("sanfelice", "sanfelice.yaml", "4: Sanfelice-Praly, y = x1 + x2"),
    Variant("sanfelice_modified", "sanfelice_modified.yaml", "5: modified system 4, y = x1"),
    Variant("three_tank_exp1", "three_tank_exp1.yaml", "6: three tanks, experiment 1 (u = 0)"),
    Variant("three_tank_exp2", "three_tank_exp2.yaml",
            "6: three tanks, experiment 2 (square-wave pumps)"),
    Variant("reverse_duffing", "reverse_duffing.yaml", "7: reverse Duffing, no noise",
            {"mse": 2.226e-6, "rmse": 1.492e-3, "mae": 8.884e-4}),
    Variant("reverse_duffing_noisy", "reverse_duffing_noisy.yaml",
            "7: reverse Duffing, noisy output",
            {"mse": 3.521e-6, "rmse": 1.875e-3, "mae": 1.025e-3}),
)

#: The paper's set-up, restored by every preset whatever the configuration files say (they
#: carry the configurations beyond the paper: issue 6's best gain networks,
#: ``models/gain_network/*.pt``, and issue 17's learned Riccati gains, ``models/*.pt``):
#: features ``[t, u, y]`` (``u`` dropped for autonomous plants), the adaptive SMC term,
#: λ = 1e−3, a free gain with a linear output, Xavier initialisation, no prediction,
#: decades or late loss, training initial conditions in the plants' own boxes, no
#: saturation of the estimate, the observers' model and the truth both integrated with the
#: same Euler step.
PAPER_SETUP: Dict[str, Any] = {
    "gain_network.features": ["t", "u", "y"], "observer.mode": "nn_smc",
    "training.design": "gain_network",
    "observer.integrator": "euler",
    "training.weight_penalty": 1e-3, "training.x0_low": [], "training.x0_high": [],
    "training.xhat0_low": [], "training.xhat0_high": [], "training.ahead_horizon": 0.0,
    "gain_network.output_init": "xavier", "gain_network.structure": "free",
    "gain_network.output_activation": "linear", "gain_network.output_scale": 1.0,
    "training.log_output_weight": 0.0, "training.late_output_weight": 0.0,
    "observer.estimate_lower": [], "observer.estimate_upper": [],
    "observer.estimate_saturation": False,
    "simulation.integrator": "euler", "simulation.substeps": 1,
}

#: Parameter overrides per preset, applied to every variant. ``paper``: the paper's set-up
#: (the truth simulated with the observers' own Euler step). ``fine_truth``: the same, but
#: the truth integrated with RK4 in 10 sub-steps per sample, so that no observer is
#: rewarded for sharing the simulator's discretisation (an "inverse crime": model-based
#: observers then reach 1e-17).
PRESETS: Dict[str, Dict[str, Any]] = {
    "paper": dict(PAPER_SETUP),
    "fine_truth": {**PAPER_SETUP, "simulation.integrator": "rk4", "simulation.substeps": 10},
}

#: Where the presets' models (the paper's method, trained with :data:`PAPER_SETUP`) are
#: shipped, relative to the repository root; ``--retrain --models models/paper`` writes
#: them there (without ``--models``, into ``<output>/models``).
PAPER_MODELS = Path("models") / "paper"

#: Tiny budgets of ``--quick``: the whole pipeline runs, the numbers mean nothing.
QUICK = {"training.adam_steps": 2, "training.lbfgs_steps": 0, "training.trajectories": 2,
         "training.validation_trajectories": 0}


def variant_by_key(key: str) -> Variant:
    """Look a variant up by its key; the error lists the keys."""
    for v in VARIANTS:
        if v.key == key:
            return v
    raise ValueError(f"unknown variant '{key}'; choose from {[v.key for v in VARIANTS]}")


def variant_config(variant: Variant, preset: str = "paper", quick: bool = False) -> Config:
    """
    Return the variant's configuration (found like ``--config``) with the preset's overrides.

    With ``quick``, quick mode's overrides as well.
    """
    if preset not in PRESETS:
        raise ValueError(f"unknown preset '{preset}'; choose from {sorted(PRESETS)}")
    path = resolve_share_file(variant.config, "config")
    overrides = dict(PRESETS[preset])
    if quick:
        base = load_config(path, overrides=overrides)
        dt = base.dt
        overrides.update(QUICK)
        # A few dozen steps whatever the system's time scale.
        overrides["training.horizon"] = 20 * dt
        overrides["evaluation.horizon"] = 40 * dt
        overrides["evaluation.transient"] = 20 * dt
    return load_config(path, overrides=overrides)


@dataclass
class VariantResult:
    """Headline of one variant: its comparison and where the files are."""

    variant: Variant
    model: str
    model_trained_s: Optional[float]
    results: Dict[str, MethodResult]
    report: Path
    wall_time_s: float
    readings: List[Dict[str, Any]] = field(default_factory=list)
    training_loss: Optional[float] = None


def obtain_model(cfg: Config, models_dir: Path, retrain: bool,
                 progress: Callable[[str], None], document: bool = False,
                 train_dir: Optional[Path] = None) -> tuple:
    """
    Return the variant's gain network, loaded from ``models_dir`` or trained.

    It is trained when ``retrain`` is set or the file is missing, and saved into
    ``train_dir`` (default ``models_dir``: a folder of shipped models is written only when
    the caller names it so). A model trained here is also evaluated, with ``document``,
    into ``<model>_eval.json`` beside it (the documented accuracy that
    ``test/test_shipped_models.py`` holds it to).

    Trained when ``retrain`` is set or the file is missing, and saved into ``train_dir``
    (default ``models_dir``: a folder of shipped models is written only when the caller
    names it so). A model trained here is also evaluated into
    ``evaluation_dir/<model>_eval.json`` (the documented accuracy that
    ``test/test_shipped_models.py`` holds it to), when that folder is given.

    Returns (module, file name, training seconds or None when loaded, metadata).
    """
    name = Path(cfg.observer.model).name
    path = models_dir / name
    trained_s = None
    if retrain or not path.is_file():
        path = (train_dir or models_dir) / name
        progress(f"training {name} ({cfg.training.adam_steps} Adam + "
                 f"{cfg.training.lbfgs_steps} L-BFGS steps)")
        model = train(cfg, progress=False)
        save_trained(model, path)
        trained_s = model.result.wall_time_s
    module, metadata = load_model(path)
    check_model(metadata, cfg.plant, cfg.dt, cfg.observer.integrator,
                source=f"model file '{path}'")
    if trained_s is not None and document:
        document_evaluation(evaluate(cfg, module, metadata), path)
    return module, name, trained_s, metadata


def run_variant(variant: Variant, models_dir: Path, output: Path,
                preset: str = "paper", quick: bool = False, retrain: bool = False,
                document: bool = False,
                trajectories: int = 50, validation: int = 20, budget: int = BUDGET,
                methods: Sequence[str] = METHODS,
                progress: Callable[[str], None] = lambda line: None,
                train_dir: Optional[Path] = None) -> VariantResult:
    """
    Train, compare and report one variant (see the module docstring).

    Training only if needed, into ``train_dir`` (default ``models_dir``).
    """
    start = time.perf_counter()
    cfg = variant_config(variant, preset, quick)
    module, name, trained_s, metadata = obtain_model(cfg, models_dir, retrain or quick, progress,
                                                     document and not quick,
                                                     train_dir)
    if quick:
        trajectories, validation, budget = 3, 2, 2
    done = write_comparison(cfg, module, name, output, variant.key, trajectories, validation,
                            budget, None, methods, quick, progress=progress)
    readings = paper_readings(cfg, module, 4 if quick else trajectories) if variant.paper else []
    result = VariantResult(variant, name, trained_s, done.results, done.report,
                           time.perf_counter() - start, readings,
                           metadata.get("training", {}).get("best_loss"))
    save_run_record(result)
    return result


def redraw_variant(variant: Variant, models_dir: Path, results_dir: Path,
                   preset: str = "paper") -> List[Path]:
    """
    Redraw a variant's figures from its comparison saved under ``results_dir``; return them.

    Nothing is trained or tuned again (:func:`experiments.comparison.redraw_figures`): the
    model is the saved comparison's, read from ``models_dir``. Refused (ValueError) where
    the comparison or its model is missing, or a method no longer gives its saved metrics.
    """
    data_path = saved_json(results_dir, variant.key)
    if not data_path.is_file():
        raise ValueError(f"{variant.key}: no saved comparison at {data_path} to redraw; run "
                         "the variant first")
    saved = load_json(data_path)
    cfg = variant_config(variant, preset, saved.get("quick", False))
    path = models_dir / saved["model"]
    if not path.is_file():
        raise ValueError(f"{variant.key}: the comparison at {data_path} ran the model "
                         f"{saved['model']}, and {path} does not exist; name its folder")
    module, metadata = load_model(path)
    check_model(metadata, cfg.plant, cfg.dt, cfg.observer.integrator,
                source=f"model file '{path}'")
    return list(redraw_figures(cfg, module, data_path, results_dir, variant.key).values())


def _run_record_path(report: Path, key: str) -> Path:
    return report.parent / f"{key}_run.json"


def save_run_record(result: VariantResult) -> Path:
    """
    Write ``<key>_run.json`` beside the variant's report.

    It holds what the summary needs beyond the comparison's own ``<key>.json.gz`` (so a later
    summary can include this variant without running it again).
    """
    return dump_json({"model": result.model, "model_trained_s": result.model_trained_s,
                      "wall_time_s": result.wall_time_s, "readings": result.readings,
                      "training_loss": result.training_loss},
                     _run_record_path(result.report, result.variant.key))


def load_variant_result(variant: Variant, results_dir: Path, preset: str = "paper",
                        models_dir: Optional[Path] = None,
                        trajectories: int = 50) -> Optional[VariantResult]:
    """
    Return a variant's saved result from ``results_dir`` (None if it was never run there).

    Saved comparisons from before run records existed get their paper readings
    measured now (seconds: the paper's method only), when ``models_dir`` is given.
    """
    report, data_path = results_dir / f"{variant.key}.md", saved_json(results_dir, variant.key)
    if not data_path.is_file():
        return None
    data = load_json(data_path)
    results = {m: MethodResult(m, r["params"], r["validation_score"], 0, 0.0, r["metrics"])
               for m, r in data["methods"].items()}
    record_path = _run_record_path(report, variant.key)
    if record_path.is_file():
        rec = load_json(record_path)
    else:
        rec = {"model": data["model"], "model_trained_s": None,
               "wall_time_s": data["wall_time_s"], "readings": [], "training_loss": None}
        if models_dir is not None:
            cfg = variant_config(variant, preset, data.get("quick", False))
            module, metadata = load_model(models_dir / data["model"])
            rec["training_loss"] = metadata.get("training", {}).get("best_loss")
            if variant.paper:
                rec["readings"] = paper_readings(cfg, module, trajectories)
    result = VariantResult(variant, rec["model"], rec["model_trained_s"], results, report,
                           rec["wall_time_s"], rec["readings"], rec["training_loss"])
    if models_dir is not None and not record_path.is_file():
        save_run_record(result)
    return result


def paper_readings(cfg: Config, gain_network: torch.nn.Module, count: int) -> List[Dict[str, Any]]:
    """
    Measure the paper's method under the readings its text leaves open.

    For the truth integrated as the observer's own model (Euler at dt: what a paper's
    simulation of both usually does) and finely (RK4 in 10 sub-steps), and for the
    configured noise level, a tenth of it and none: the mean MSE / RMSE / MAE over the
    in-domain conditions (the named condition first) on windows from t = 0 and from
    2, 5, 10 and 15 s, and the median settling time.
    """
    noise = cfg.simulation.measurement_noise_std
    noise_levels = sorted({noise, noise / 10, 0.0}, reverse=True) if noise else [0.0]
    horizon = cfg.evaluation.horizon
    windows = [w for w in (0.0, 2.0, 5.0, 10.0, 15.0) if w < horizon]
    rows = []
    x0, xhat0 = initial_conditions(cfg, count, cfg.evaluation.seed, include_default=True)
    named_x0, named_xhat0 = (torch.tensor([v], dtype=x0.dtype) for v in cfg.named_condition())
    x0, xhat0 = torch.cat([named_x0, x0[1:]]), torch.cat([named_xhat0, xhat0[1:]])
    for truth, integ, substeps in (("euler, same dt", "euler", 1), ("rk4 x10", "rk4", 10)):
        for level in noise_levels:
            c = cfg.with_overrides({"simulation.integrator": integ,
                                    "simulation.substeps": substeps,
                                    "simulation.measurement_noise_std": level})
            traj = simulate_measurements(c, x0, horizon, c.evaluation.seed)
            observer = Observer(c.plant, c.observer_settings(), gain_network)
            with torch.no_grad():
                xhat = observer.rollout(traj.t, traj.u, traj.y, xhat0).xhat.numpy()
            for w in windows:
                m = estimation_metrics(traj.t.numpy(), traj.x.numpy(), xhat, c.plant.state_names,
                                       w, c.evaluation.threshold)
                h = Headline.of(m)
                rows.append({"truth": truth, "noise_std": level, "window_from_s": w,
                             "mse": h.mse_after_transient, "rmse": h.rmse_after_transient,
                             "mae": h.mae_after_transient,
                             "named_mse": float(np.mean((traj.x.numpy()[0] - xhat[0])[
                                 traj.t.numpy() >= w] ** 2)),
                             "settling_time_s": h.convergence_time_s})
    return rows


# ---- the summary document ------------------------------------------------------------
def _fmt(v: Optional[float], unit: str = "") -> str:
    if v is None or not np.isfinite(v):
        return "—"
    return f"{v:.2f}{unit}" if unit else f"{v:.2e}"


def _after(result: MethodResult, set_name: str, metric: str = "rmse") -> float:
    return getattr(Headline.of(result.metrics[set_name]), f"{metric}_after_transient")


def _best_baseline(results: Dict[str, MethodResult], set_name: str) -> Optional[str]:
    classical = [k for k in results if k not in ("nn_smc", "nn", "smc")]
    scored = [(k, _after(results[k], set_name)) for k in classical
              if np.isfinite(_after(results[k], set_name))]
    return min(scored, key=lambda kv: kv[1])[0] if scored else None


def headline_rows(done: Sequence[VariantResult]) -> List[str]:
    """Markdown rows: per variant, the paper's method against the best tuned baseline."""
    lines = ["| system | set | nn_smc RMSE after transient | best baseline | its RMSE after "
             "transient | nn_smc settling | baseline settling | diverged (nn_smc / worst other) |",
             "|---|---|---|---|---|---|---|---|"]
    for d in done:
        for set_name in ("in_domain", "out_of_domain"):
            r = d.results
            best = _best_baseline(r, set_name)
            nn = r.get("nn_smc")
            worst = max((res.metrics[set_name]["diverged"], k) for k, res in r.items()
                        if k != "nn_smc") if len(r) > 1 else (0, "")
            nn_settling = (_fmt(nn.metrics[set_name]["convergence_time"]["median"], " s")
                           if nn else "—")
            best_settling = (_fmt(r[best].metrics[set_name]["convergence_time"]["median"], " s")
                             if best else "—")
            lines.append(
                f"| {d.variant.title} | {set_name.replace('_', ' ')} | "
                f"{_fmt(_after(nn, set_name)) if nn else '—'} | {best or '—'} | "
                f"{_fmt(_after(r[best], set_name)) if best else '—'} | "
                f"{nn_settling} | {best_settling} | "
                f"{nn.metrics[set_name]['diverged'] if nn else '—'} / {worst[0]}"
                f"{f' ({worst[1]})' if worst[0] else ''} |")
    return lines


def paper_rows(done: Sequence[VariantResult]) -> List[str]:
    """Markdown rows: the paper's reported figures beside ours, under each reading."""
    lines = []
    for d in done:
        if not d.readings:
            continue
        p = d.variant.paper
        lines += [f"### {d.variant.title}", "",
                  "Paper: " + ", ".join(f"{k.replace('_', ' ')} {v:g}" for k, v in p.items())
                  + (f". Ours: training loss {d.training_loss:.3g} (best, of the shipped model)"
                     if "training_loss" in p and d.training_loss is not None else "") + ".", "",
                  "| truth | noise std | window | MSE | RMSE | MAE | MSE, named condition "
                  "| settling (median) |",
                  "|---|---|---|---|---|---|---|---|"]
        for row in d.readings:
            lines.append(f"| {row['truth']} | {row['noise_std']:g} "
                         f"| t ≥ {row['window_from_s']:g} s | "
                         f"{_fmt(row['mse'])} | {_fmt(row['rmse'])} | {_fmt(row['mae'])} | "
                         f"{_fmt(row['named_mse'])} | {_fmt(row['settling_time_s'], ' s')} |")
        if "mse" in p:
            for key, what in (("mse", "the mean over the conditions"),
                              ("named_mse", "the paper's named condition alone")):
                best = min(d.readings, key=lambda r: abs(np.log(max(r[key], 1e-300) / p["mse"])))
                lines += ["", f"Closest reading to the paper's MSE {p['mse']:g}, as {what}: truth "
                              f"{best['truth']}, noise std {best['noise_std']:g}, window t ≥ "
                              f"{best['window_from_s']:g} s (MSE {best[key]:.3e}, "
                              f"{best[key] / p['mse']:.2g}× the paper's)."]
        if "settling_time_s" in p:
            rows = [r for r in d.readings if r["window_from_s"] == 0.0]
            lines += ["", "Settling (median over conditions): " + "; ".join(
                f"{r['truth']}, noise {r['noise_std']:g}: {_fmt(r['settling_time_s'], ' s')}"
                for r in rows) + f" (paper: {p['settling_time_s']:g} s)."]
        lines.append("")
    return lines


PROTOCOL = """\
## Protocol

For every variant (configuration under `config/`, the paper's set-up: features `[t, y]`
(`[t, u, y]` with inputs), 2 × 64 tanh, K0 = 5, α = 0.01, λ = 1e−3, Adam then L-BFGS,
training on simulated measurements only, never on true states):

- **Test sets**, simulated once and shared by every method (same dt, integrator, noise
  realisation and initial errors): *in domain*, {trajectories} initial conditions drawn by
  Latin hypercube inside the training boxes (evaluation seed); *out of domain*,
  {trajectories} drawn from the boxes doubled about their centres, outside the training
  boxes; *named*, the paper's test condition. Observer initial states are drawn from the
  observer box, independently of the plant's, as in the paper. A condition from which the
  plant itself escapes (not finite, or beyond `observer.divergence_bound`: the Rössler
  system from some states with x3 < 0) tests no observer and is drawn again from the same
  region.
- **Baselines**: EKF and UKF (our tested implementations, `nn_smo_ros.core.baselines`),
  a high-gain observer, a constant-gain Luenberger-type observer, the sliding-mode term
  alone (`smc`) and the gain network without SMC (`nn`). Each tunable method is tuned on
  {validation} separate validation conditions with a budget of {budget} candidates; the
  test sets are never used for tuning.
- **Metrics** (`nn_smo_ros.core.metrics`): mean ± std over the conditions of a set, over the
  whole horizon and after the transient (`evaluation.transient` of each configuration,
  stated in each report); convergence time is the median time after which the error norm
  stays below `evaluation.threshold`. Diverged runs (non-finite, or beyond 100 × max(1, |x|))
  are counted and left out of the means. **Headline numbers: RMSE over all states after the
  transient.**
- The truth is integrated with the configured integrator and sub-steps (`simulation.*`);
  the observers integrate their model with Euler at dt, as the paper.
"""


def ablation_headline(report: str) -> List[str]:
    """
    Return the ablation report's opening and goal check, and a link to the rest.

    ``report`` is ``ablation/ablation.md`` (:func:`experiments.ablation.section`): the
    summary shows its heading, protocol and goal check, and links the per-system ladders
    rather than repeating them (about 60 KB).
    """
    lines = report.rstrip().splitlines()
    ends = [k for k, line in enumerate(lines)
            if line.startswith("### ") and line != "### Goal check"]
    if not ends:
        return lines
    return [*lines[:ends[0]], "Every rung per system, with its settings and scores: "
            "[ablation/ablation.md](ablation/ablation.md).", ""]


def write_summary(done: Sequence[VariantResult], path: Path, preset: str, quick: bool,
                  trajectories: int, validation: int, budget: int, wall_time_s: float,
                  command: str, extra: str = "") -> Path:
    """Write ``results.md``: protocol, the headline table, the paper's figures beside ours."""
    findings = Path(os.path.relpath(Path("docs") / "findings.md", path.parent)).as_posix()
    lines = ["# Results: the paper's seven examples against the classical observers", "",
             (f"Built by `{command}` from the variants' runs saved under `results/`; one "
              f"command regenerates them all: `python -m experiments.reproduce "
              f"--preset {preset} --output {path.parent.as_posix()}`"
              + (" (`--retrain --models models/paper` to train the models again)."
                 if preset == "paper" else ".")
              if "--summary-only" in command else
              f"Regenerated by `{command}` (preset `{preset}`).")
             + (" **Quick mode: tiny budgets, the numbers mean nothing.**" if quick else ""), "",
             PROTOCOL.format(trajectories=trajectories, validation=validation, budget=budget), "",
             "## Headline", "", *headline_rows(done), "",
             "What these numbers mean and why the paper's method loses: "
             f"[findings.md]({findings}) (written from the committed run).", "",
             "Per system, every method × metric and the figures (error over time per set, true "
             "vs estimated on the named condition):", ""]
    lines += [f"- [{d.variant.title}](results/{d.report.name}), model `{d.model}`"
              + (f" (trained in this run, {d.model_trained_s:.1f} s)"
                 if d.model_trained_s is not None else " (shipped)")
              for d in done]
    lines += ["", "## The paper's figures beside ours", "",
              "The paper's method (the shipped model) under the readings its text leaves open: "
              "how the truth is discretised, the noise level, and the metric's window.", "",
              *paper_rows(done),
              *([*ablation_headline(extra), ""] if extra else []),
              "## Machine", "",
              f"{platform.platform()}, {platform.processor() or platform.machine()}, Python "
              f"{sys.version.split()[0]}, torch {torch.__version__}, numpy {np.__version__}; "
              f"one torch thread; wall time {wall_time_s:.0f} s in all, summed over the "
              "variants' runs "
              f"({', '.join(f'{d.variant.key} {d.wall_time_s:.0f} s' for d in done)})."]
    from experiments.results_v2 import existing_headline, splice_headline
    block = existing_headline(path)  # the v2 headline opens the file and stays (issue 16)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
    if block:
        splice_headline(path, block)
    return path
