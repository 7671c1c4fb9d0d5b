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
Beyond the paper (issue 6): a ladder of changes to the learned observer, each measured.

Every rung of :data:`LADDER` adds one change to the rung below it (so each row of the
ablation table is one change's effect) and trains a gain network with it, still from
simulated measurements only, never true states. Each rung is scored on the comparison's
shared test sets (:func:`nn_smo_ros.evaluation.make_test_sets`: the same initial
conditions, noise realisations and truth as the tuned baselines) and on two validation
sets, one inside and one outside the training box. The rung kept for a system is the one
with the lowest validation score (:func:`selection_score`), never chosen on the test sets.

The comparison against the baselines reads their tuned results from the reproduction's
per-system JSON (``python -m experiments.reproduce --preset fine_truth``), which was run on
the same sets; for a rung whose observer model is integrated otherwise (``rk4_model``...),
every baseline is tuned again with that model (:func:`tune_model_baselines`) and the bar is
the best of all. ``python -m experiments.ablate`` drives it; results are resumable, one JSON
per system and rung.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence

import numpy as np

from nn_smo_ros.config import Config, ConfigError, load_config, resolve_share_file
from nn_smo_ros.core.metrics import Headline
from nn_smo_ros.core.model_file import copy_model, load_model, trained_settings
from nn_smo_ros.evaluation import (TestSet, make_estimator, make_test_sets, outside_box_sample,
                                   plant_bounded_set, run_method)
from nn_smo_ros.experiment import document_evaluation, evaluate, save_trained, train
from nn_smo_ros.results_file import dump_json, load_json, saved_json

from experiments.comparison import compare
from experiments.reproduction import PAPER_SETUP, Variant, variant_config

#: The classical observers a user would pick instead (the goal's "best tuned baseline").
BASELINES = ("luenberger", "high_gain", "ekf", "ukf", "smc")
#: Issue 6's targets beyond the comparison: variant -> (headline key, bound, what it is).
TARGETS = {"reverse_duffing": ("mse_after_transient", 2.226e-6, "MSE after the transient "
                               "below the paper's 2.226e−6"),
           "sin_cos_oscillator": ("convergence_time_s", 1.5, "settled in under 1.5 s")}
#: With noise, the error after the transient must be within this factor of the best baseline's.
NOISE_FACTOR = 1.5


@dataclass(frozen=True)
class Rung:
    """One change to the learned observer, on top of rung ``parent``."""

    key: str
    parent: Optional[str]
    change: str
    overrides: Mapping[str, Any] = field(default_factory=dict)


#: MSE_late weighted 10 over the second half of each training trajectory (two rungs add it).
_LATE_LOSS = {"training.late_output_weight": 10.0, "training.late_of_horizon": 0.5}

#: The ladder, from the paper's set-up up; each rung adds its change to its parent's
#: (``no_time`` and ``state_features`` are siblings on ``paper``; ``zero_init``,
#: ``wide_ics``, ``low_penalty`` and ``rk4_model`` on ``ahead``; ``rk4_ahead_x10``,
#: ``rk4_ahead_long`` and ``rk4_decades`` on ``rk4_low_penalty``; ``rk4_high_gain``
#: on ``rk4_model``, ``rk4_high_gain_slow`` and ``rk4_high_gain_wide`` on it, ``rk4_late`` on
#: ``rk4_model`` (``rk4_late_x10`` on it, ``rk4_late_x100`` on that) and ``rk4_high_gain_late`` on
#: ``rk4_high_gain_slow``). ``features`` lists ``u`` for every plant; it is dropped
#: for autonomous ones.
LADDER = (
    Rung("paper", None, "the paper's set-up (the shipped paper model, not retrained)"),
    Rung("no_time", "paper", "gain features [u, y]: the paper's without the time t, which "
         "leaves its training range after the training horizon",
         {"gain_network.features": ["u", "y"]}),
    Rung("state_features", "paper", "gain features [u, y, s, x̂] instead of [t, u, y]: "
         "the gain depends on where the estimate is, not on the clock",
         {"gain_network.features": ["u", "y", "s", "xhat"]}),
    Rung("no_smc", "state_features", "no SMC term (observer mode nn)", {"observer.mode": "nn"}),
    Rung("ahead", "no_smc", "loss on the output error of open-loop predictions up to a tenth "
         "of the transient window ahead (MSE_a, weight 1)", {"training.ahead_of_transient": 0.1}),
    Rung("zero_init", "ahead", "output layer initialised at zero: training starts from the "
         "open-loop observer, whose rollout stays finite where a random initial gain makes it "
         "diverge (then no step of training can be taken)", {"gain_network.output_init": "zero"}),
    Rung("wide_ics", "ahead", "training initial conditions over the whole test range "
         "(the boxes doubled about their centres)", {"training.wide_boxes": True}),
    Rung("low_penalty", "ahead", "weight penalty λ = 1e−6 instead of 1e−3",
         {"training.weight_penalty": 1e-6}),
    Rung("rk4_model", "ahead", "the observer's model integrated with RK4 instead of Euler "
         "(the correction still injected once per sample): the Euler model's one-step error "
         "is a floor that every Euler-model observer shares under the fine truth; the "
         "baselines are tuned again with the same model", {"observer.integrator": "rk4"}),
    Rung("rk4_zero_init", "zero_init", "the RK4 model (as rk4_model) on zero_init, for the "
         "plants where ahead cannot train from a random initial gain",
         {"observer.integrator": "rk4"}),
    Rung("rk4_low_penalty", "rk4_model", "weight penalty λ = 1e−6 instead of 1e−3: at 1e−3 "
         "the penalty is about half of the trained loss (system 3: 0.037 of 0.072), more than "
         "MSE_y and MSE_a together, which holds the gain back", {"training.weight_penalty": 1e-6}),
    Rung("rk4_ahead_x10", "rk4_low_penalty", "MSE_a weighted 10 instead of 1: the learned "
         "gains of rk4_low_penalty leave a slow error pole (median −1.5/s on system 3, where the "
         "tuned high-gain observer has a double pole at −7/s), and MSE_a is the term that sees "
         "the unmeasured state", {"training.ahead_weight": 10.0}),
    Rung("rk4_ahead_long", "rk4_low_penalty", "MSE_a over 0.4 of the transient window "
         "instead of 0.1 (system 3: 2 s): an error left in the unmeasured state along a slow "
         "pole shows in predictions that far ahead", {"training.ahead_of_transient": 0.4}),
    Rung("rk4_gain_scale", "rk4_ahead_x10", "the gain network's output scaled by 10 and "
         "started at zero: Adam moves each weight by about its learning rate per step, so "
         "150–300 steps cannot reach the gains of the tuned high-gain observer "
         "(system 3: [14, 49], where rk4_ahead_x10 learns about [13, 13])",
         {"gain_network.output_scale": 10.0, "gain_network.output_init": "zero"}),
    Rung("rk4_decades", "rk4_low_penalty", "plus MSE_log (weight 1e−3, floor 1e−10): the "
         "output error counted in decades, so that training keeps rewarding a faster decay "
         "after the transient, where the error after the transient is decided and MSE_y no "
         "longer sees it",
         {"training.log_output_weight": 1e-3, "training.log_output_floor": 1e-10}),
    Rung("rk4_high_gain", "rk4_model", "the gain in the high-gain structure, the network "
         "scheduling its θ (θ = 5 exp(2 tanh N(z)), so 0.7–37/s, started at 5/s): every "
         "free gain learned so far left the unmeasured state's pole slow (system 3: l1 ≈ l2, "
         "a pole near −1.3/s), where the structure puts all of them at −θ",
         {"gain_network.structure": "high_gain", "gain_network.theta_init": 5.0,
          "gain_network.output_init": "zero", "gain_network.output_activation": "tanh",
          "gain_network.output_scale": 2.0}),
    Rung("rk4_high_gain_slow", "rk4_high_gain", "θ started at 1/s instead of 5 (so 0.14–7.4/s): "
         "with output noise a high gain passes the noise into the estimate, and the tuned "
         "high-gain observers of the noisy plants have θ = 0.6–1.6/s",
         {"gain_network.theta_init": 1.0}),
    Rung("rk4_high_gain_wide", "rk4_high_gain", "θ scheduled over 0.25–100/s instead of "
         "0.7–37/s (output scale 3): a chain of integrators with the high-gain structure is "
         "deadbeat at θ = 1/dt, and the Kalman filters settle within 0.05–0.3 s",
         {"gain_network.output_scale": 3.0}),
    Rung("rk4_late", "rk4_model", "plus MSE_late (weight 10) over the second half of each "
         "training trajectory: the mean squared innovation, which a Kalman gain minimises at "
         "steady state; over the whole horizon the transient outweighs it, and with output "
         "noise the gains trained so far pass the noise on (reverse Duffing, σ = 0.1: the "
         "learned high-gain θ climbs to 5.5/s where the tuned one is 1.6/s)",
         _LATE_LOSS),
    Rung("rk4_high_gain_late", "rk4_high_gain_slow", "plus MSE_late as rk4_late", _LATE_LOSS),
    Rung("rk4_late_x10", "rk4_late", "MSE_late weighted 100 instead of 10",
         {"training.late_output_weight": 100.0}),
    Rung("rk4_late_x100", "rk4_late_x10", "MSE_late weighted 1000",
         {"training.late_output_weight": 1000.0}),
)


def rung_by_key(key: str) -> Rung:
    """Look a rung up; the error lists the rungs."""
    for r in LADDER:
        if r.key == key:
            return r
    raise ValueError(f"unknown rung '{key}'; choose from {[r.key for r in LADDER]}")


def rung_overrides(key: str) -> Dict[str, Any]:
    """Return the rung's overrides with every parent's below them."""
    rung = rung_by_key(key)
    below = rung_overrides(rung.parent) if rung.parent else {}
    return {**below, **rung.overrides}


def _doubled(box) -> List[List[float]]:
    lo, hi = np.asarray(box[0], float), np.asarray(box[1], float)
    centre, half = (lo + hi) / 2, (hi - lo) / 2
    return [(centre - 2 * half).tolist(), (centre + 2 * half).tolist()]


def rung_settings(base: Config, key: str) -> Dict[str, Any]:
    """
    Return the parameter values a rung sets on a system's (test) configuration.

    Three entries are not parameters: ``training.wide_boxes`` widens the training boxes to
    the out-of-domain test range of :func:`nn_smo_ros.evaluation.make_test_sets`,
    ``training.ahead_of_transient`` sets ``training.ahead_horizon`` to that fraction of
    the system's ``evaluation.transient`` (its time scale), and
    ``training.late_of_horizon`` sets ``training.late_start`` to that fraction of its
    ``training.horizon``.
    """
    overrides = dict(rung_overrides(key))
    late = overrides.pop("training.late_of_horizon", 0.0)
    if late:
        overrides["training.late_start"] = late * base.training.horizon
    fraction = overrides.pop("training.ahead_of_transient", 0.0)
    if fraction:
        overrides["training.ahead_horizon"] = fraction * base.evaluation.transient
    if overrides.pop("training.wide_boxes", False):
        for which in ("x0", "xhat0"):
            lo, hi = _doubled(base.ic_box(which))
            if base.plant.state_lower is not None:  # e.g. tank levels cannot go below 0
                lo = [max(a, b) for a, b in zip(lo, base.plant.state_lower)]
            overrides[f"training.{which}_low"], overrides[f"training.{which}_high"] = lo, hi
    return overrides


def rung_config(base: Config, key: str) -> Config:
    """Return the training/observer configuration of a rung on a system's (test) configuration."""
    return base.with_overrides(rung_settings(base, key))


def ablation_sets(base: Config, trajectories: int, validation: int) -> Dict[str, TestSet]:
    """
    Return the comparison's test sets plus two validation sets.

    ``validation`` in the box and ``validation_out`` outside it (another seed), all simulated
    with the base configuration.
    """
    seed = base.evaluation.seed
    sets = make_test_sets(base, trajectories, seed, base.evaluation.horizon,
                          validation_count=validation)
    sets["validation_out"] = plant_bounded_set(
        base, "validation_out",
        lambda c, sd: (outside_box_sample(*base.ic_box("x0"), c, sd + 700),
                       outside_box_sample(*base.ic_box("xhat0"), c, sd + 701)),
        validation, seed, base.evaluation.horizon, seed + 750)
    return sets


def headline_of(metrics: Dict[str, Any]) -> Dict[str, float]:
    """
    Return the headline figures of one set's metrics.

    RMSE/MSE after the transient (mean over the non-diverged runs), median settling,
    settled fraction and diverged count.
    """
    return Headline.of(metrics).as_dict(
        "rmse_after_transient", "rmse_after_transient_std", "mse_after_transient",
        "convergence_time_s", "settled_fraction", "diverged", "trajectories")


def selection_score(sets: Mapping[str, Mapping[str, float]]) -> float:
    """
    Return the validation score of a rung.

    The mean of the in-box and out-of-box validation RMSE after the transient; infinite if
    any validation run diverged.
    """
    val = [sets[k] for k in ("validation", "validation_out")]
    if any(v["diverged"] for v in val):
        return math.inf
    values = [v["rmse_after_transient"] for v in val]
    return float(np.mean(values)) if all(np.isfinite(values)) else math.inf


def run_rung(variant: Variant, key: str, sets: Dict[str, TestSet], base: Config,
             models_root: Path, paper_models: Path, output: Path,
             progress: Callable[[str], None] = lambda line: None,
             rescore: bool = False) -> Dict[str, Any]:
    """
    Train (unless ``paper``) and score one rung; writes ``output/<variant>/<rung>.json.gz``.

    A saved record with the rung's present settings is returned as it is; with
    ``rescore`` its saved model is scored again on ``sets`` (changed test sets) without
    training, keeping the record's training figures.
    """
    path = saved_json(output / variant.key, key)
    cfg = rung_config(base, key)
    name = Path(base.observer.model).name
    trained_s, best_loss = None, None
    if path.is_file():
        record = load_json(path)
        if _is_current(record):
            if not (rescore and Path(record["model"]).is_file()):
                return record
            progress(f"{variant.key}/{key}: scoring the saved model again ({record['model']})")
            return _score_rung(variant, key, sets, base, cfg, Path(record["model"]),
                               record["trained_s"], record["best_loss"], output, progress)
        progress(f"{variant.key}/{key}: scored with other settings; running it again")
    if key == "paper":
        module, metadata = load_model(paper_models / name)
        best_loss = metadata.get("training", {}).get("best_loss")
        model_path = paper_models / name
    else:
        progress(f"{variant.key}/{key}: training ({cfg.training.adam_steps} Adam + "
                 f"{cfg.training.lbfgs_steps} L-BFGS steps)")
        model = train(cfg, progress=False)
        model_path = save_trained(model, models_root / key / name)
        module, metadata = load_model(model_path)
        trained_s, best_loss = model.result.wall_time_s, model.result.best_loss
    return _score_rung(variant, key, sets, base, cfg, model_path, trained_s, best_loss, output,
                       progress, module)


def _score_rung(variant: Variant, key: str, sets: Dict[str, TestSet], base: Config, cfg: Config,
                model_path: Path, trained_s: Optional[float], best_loss: Optional[float],
                output: Path, progress: Callable[[str], None], module=None) -> Dict[str, Any]:
    """Score a rung's model on every set and save its record (see :func:`run_rung`)."""
    if module is None:
        module, _ = load_model(model_path)
    if cfg.observer.integrator != "euler":
        tune_model_baselines(variant, base, sets, cfg.observer.integrator, output, progress)
    estimator = make_estimator(cfg, cfg.observer.mode, {}, module)
    scored = {name_: headline_of(run_method(cfg, estimator, s)[1]) for name_, s in sets.items()}
    record = {"variant": variant.key, "rung": key, "overrides": rung_overrides(key),
              "mode": cfg.observer.mode, "integrator": cfg.observer.integrator,
              "model": str(model_path),
              "trained_s": trained_s, "best_loss": best_loss,
              "validation_score": selection_score(scored), "sets": scored}
    dump_json(record, output / variant.key / f"{key}.json.gz")
    progress(f"{variant.key}/{key}: validation score {record['validation_score']:.3e}, "
             f"in-domain RMSE after transient {scored['in_domain']['rmse_after_transient']:.3e}")
    return record


def _is_current(record: Dict[str, Any]) -> bool:
    """Whether a saved record was scored with its rung's present settings (as JSON)."""
    return record["overrides"] == json.loads(json.dumps(rung_overrides(record["rung"])))


def load_records(output: Path, variant: Variant) -> List[Dict[str, Any]]:
    """
    Return the variant's scored rungs under ``output``, in ladder order.

    A record scored with other settings than its rung's current ones is left out.
    """
    records = []
    for rung in LADDER:
        path = saved_json(output / variant.key, rung.key)
        if path.is_file():
            record = load_json(path)
            if _is_current(record):
                records.append(record)
    return records


def baseline_results(comparison_json: Path) -> Dict[str, Dict[str, Dict[str, float]]]:
    """Baselines' headline per set from a reproduction's per-system JSON."""
    data = load_json(comparison_json)
    return {m: _headlines(r["metrics"]) for m, r in data["methods"].items() if m in BASELINES}


def _headlines(metrics_per_set: Mapping[str, Dict[str, Any]]) -> Dict[str, Dict[str, float]]:
    return {s: headline_of(metrics) for s, metrics in metrics_per_set.items()}


def model_baselines_path(output: Path, variant: Variant, integrator: str) -> Path:
    """Where the baselines tuned with the observer model ``integrator`` are saved."""
    return saved_json(output / variant.key, f"baselines_{integrator}")


def tune_model_baselines(variant: Variant, base: Config, sets: Dict[str, TestSet],
                         integrator: str, output: Path,
                         progress: Callable[[str], None] = lambda line: None,
                         again: bool = False) -> Path:
    """
    Tune every baseline with the observer's model integrated by ``integrator``.

    As :func:`experiments.comparison.compare` does for the reproduction: the same candidates
    and validation set. Save their headlines; kept if already saved.

    A rung that changes the observer's model must face baselines that get the same model,
    or its win would only be the better integrator's. ``again`` tunes them anew (changed
    test sets).
    """
    path = model_baselines_path(output, variant, integrator)
    if path.is_file() and not again:
        return path
    progress(f"{variant.key}: tuning the baselines with the {integrator} model")
    cfg = base.with_overrides({"observer.integrator": integrator})
    results = compare(cfg, None, sets, methods=BASELINES, progress=progress)
    record = {"variant": variant.key, "integrator": integrator,
              "params": {m: r.params for m, r in results.items()},
              "tuning_s": {m: r.tuning_time_s for m, r in results.items()},
              "methods": {m: _headlines(r.metrics) for m, r in results.items()}}
    return dump_json(record, output / variant.key / f"baselines_{integrator}.json.gz")


def model_integrators(records: Sequence[Dict[str, Any]]) -> List[str]:
    """
    Return the observer-model integrators other than Euler that scored rungs use.

    Records older than the field are Euler. Each integrator needs baselines tuned with it.
    """
    return sorted({r.get("integrator", "euler") for r in records} - {"euler"})


def all_baselines(comparison_json: Path, output: Path, variant: Variant,
                  records: Sequence[Dict[str, Any]]) -> Dict[str, Dict[str, Dict[str, float]]]:
    """
    Return the reproduction's baselines (Euler model) plus those of the other observer models.

    For every other observer model a scored rung uses, the baselines tuned with that model
    (named ``<method>, <integrator> model``). Raises ConfigError when those have not been
    tuned.
    """
    result = baseline_results(comparison_json)
    for integrator in model_integrators(records):
        path = model_baselines_path(output, variant, integrator)
        if not path.is_file():
            raise ConfigError(f"{variant.key}: a rung uses the {integrator} model, but no "
                              f"baselines were tuned with it ({path}); run that rung again")
        for m, sets in load_json(path)["methods"].items():
            result[f"{m}, {integrator} model"] = sets
    return result


def _validation_key(record: Dict[str, Any]) -> tuple:
    """
    Return the sort key of a record on validation.

    Fewest diverged validation runs first, then the lowest mean validation RMSE after the
    transient (over the runs that did not diverge).
    """
    val = [record["sets"][k] for k in ("validation", "validation_out")]
    rmse = [v["rmse_after_transient"] for v in val]
    return (sum(v["diverged"] for v in val),
            float(np.mean(rmse)) if all(np.isfinite(rmse)) else math.inf)


def chosen_rung(records: Sequence[Dict[str, Any]]) -> Dict[str, Any]:
    """
    Return the rung with the lowest validation score.

    Where every rung diverged on some validation run, the one with the fewest such runs
    (then the lowest RMSE); the first on ties.
    """
    return min(records, key=_validation_key)


def verdict(ours: Dict[str, Dict[str, float]], baselines: Dict[str, Dict[str, Dict[str, float]]],
            set_name: str) -> Dict[str, Any]:
    """
    Judge ours against the best baseline on one set.

    The best baseline is the one with the fewest diverged runs, then the lowest RMSE after
    the transient (over its runs that did not diverge), as the kept rung is chosen; a
    baseline that diverged where another did not is not the best, however low its error on
    the runs it survived.
    """
    finite = {m: b[set_name] for m, b in baselines.items()
              if set_name in b and np.isfinite(b[set_name]["rmse_after_transient"])}
    best = min(finite, key=lambda m: (finite[m]["diverged"], finite[m]["rmse_after_transient"])) \
        if finite else None
    o = ours[set_name]
    if best is None:
        return {"best": None, "wins": bool(o["diverged"] == 0), "ratio": math.nan}
    b = finite[best]
    return {"best": best,
            "ratio": (o["rmse_after_transient"] / b["rmse_after_transient"]
                      if b["rmse_after_transient"] else math.inf),
            "wins": bool(o["diverged"] == 0
                         and o["rmse_after_transient"] < b["rmse_after_transient"]
                         and o["convergence_time_s"] < b["convergence_time_s"])}


def ship(variant: Variant, record: Dict[str, Any], models_dir: Path) -> Path:
    """
    Ship a kept rung.

    Copy its model to ``models_dir`` and write its documented accuracy under the shipped
    configuration beside it (``models_dir/<model>_eval.json``).

    The variant's configuration file must already carry the rung's settings (features,
    training boxes...; not the mode, SMC gains and integrator, which the model file
    carries and the documented evaluation runs it with): a mismatch is refused, naming the
    parameter, before anything is written.
    """
    path = resolve_share_file(variant.config, "config")
    module, metadata = load_model(Path(record["model"]))
    # The configurations run the learned Riccati gain; a gain network is run as it was
    # trained (its mode, SMC gains, integrator: the model file's), the rest as configured.
    ran = trained_settings(metadata)
    cfg = load_config(path, overrides=ran)
    # The paper's set-up where the rung keeps it; not its truth (the shipped configurations
    # keep the cheap Euler simulator: see docs/results.md), nor its lack of saturation (a
    # deployment setting of the estimate, measured by benchmarks/peaking.py).
    want = {**{k: v for k, v in PAPER_SETUP.items()
               if not k.startswith(("simulation.", "observer.estimate_"))},
            **rung_settings(variant_config(variant, "fine_truth"), record["rung"])}
    want = {k: v for k, v in want.items() if k not in ran}
    for key, value in want.items():
        got = cfg[key]
        same = (np.allclose(got, value) if isinstance(value, list) and value
                and not isinstance(value[0], str) else got == value)
        if not same:
            raise ConfigError(f"{path}: {key} is {got!r}, but the kept rung "
                              f"'{record['rung']}' was trained with {value!r}")
    target = copy_model(record["model"], models_dir / Path(cfg.observer.model).name)
    document_evaluation(evaluate(cfg, module, metadata), target)
    return target


# ---- the results section ---------------------------------------------------------------
def _f(v: Optional[float], unit: str = "") -> str:
    if v is None or not np.isfinite(v):
        return "never" if unit == " s" and v is not None else "—"
    return f"{v:.2f}{unit}" if unit else f"{v:.2e}"


def _cell(h: Dict[str, float]) -> str:
    return (f"{_f(h['rmse_after_transient'])} / {_f(h['convergence_time_s'], ' s')} / "
            f"{h['diverged']}")


def ablation_table(records: Sequence[Dict[str, Any]], chosen: str) -> List[str]:
    """Markdown rows: one per rung, its change and its effect on every set."""
    lines = ["| rung | change | validation score | in domain: RMSE after / settling / "
             "diverged | out of domain | named: RMSE after | training |",
             "|---|---|---|---|---|---|---|"]
    scored = {r["rung"]: r for r in records}
    for rung in LADDER:
        if rung.key not in scored:
            lines.append(f"| `{rung.key}` | {rung.change} (on `{rung.parent}`) "
                         "| not run | | | | |")
            continue
        r = scored[rung.key]
        s = r["sets"]
        mark = " **(kept)**" if r["rung"] == chosen else ""
        trained = "shipped" if r["trained_s"] is None else f"{r['trained_s']:.0f} s"
        parent = f" (on `{rung.parent}`)" if rung.parent else ""
        lines.append(f"| `{r['rung']}`{mark} | {rung.change}{parent} | "
                     f"{_f(r['validation_score'])} | {_cell(s['in_domain'])} | "
                     f"{_cell(s['out_of_domain'])} | {_f(s['named']['rmse_after_transient'])} | "
                     f"{trained} |")
    return lines


def comparison_table(ours: Dict[str, Any], baselines: Dict[str, Dict[str, Dict[str, float]]]
                     ) -> List[str]:
    """Markdown rows: the kept rung against every tuned baseline, on the same sets."""
    lines = ["| method | in domain: RMSE after / settling / diverged | out of domain | "
             "named: RMSE after / settling |", "|---|---|---|---|"]
    rows = [(f"ours (`{ours['rung']}`)", ours["sets"])] + list(baselines.items())
    for name, sets in rows:
        named = sets["named"]
        lines.append(f"| {name} | {_cell(sets['in_domain'])} | {_cell(sets['out_of_domain'])} | "
                     f"{_f(named['rmse_after_transient'])} / "
                     f"{_f(named['convergence_time_s'], ' s')} |")
    return lines


@dataclass
class SystemOutcome:
    """One variant's ablation records, the kept rung and the verdict per test set."""

    variant: Variant
    records: List[Dict[str, Any]]
    chosen: Dict[str, Any]
    baselines: Dict[str, Dict[str, Dict[str, float]]]
    verdicts: Dict[str, Dict[str, Any]]

    @property
    def wins(self) -> bool:
        return all(v["wins"] for v in self.verdicts.values())


def outcome(variant: Variant, records: List[Dict[str, Any]], comparison_json: Path,
            output: Path) -> SystemOutcome:
    """
    Choose the rung (on validation) and judge it against the baselines (on test).

    The baselines are the best of them with the Euler model and with every other model a
    rung uses.
    """
    chosen = chosen_rung(records)
    base = all_baselines(comparison_json, output, variant, records)
    verdicts = {s: verdict(chosen["sets"], base, s) for s in ("in_domain", "out_of_domain")}
    return SystemOutcome(variant, records, chosen, base, verdicts)


def saturated_goal_lines(peaking: Mapping[str, Any]) -> List[str]:
    """
    Return the goal check again with every method's estimate saturated to the shipped box.

    From ``benchmarks/peaking.py``'s JSON (ours against the RK4-model high-gain observer,
    EKF and UKF, the bar of every system it covers), as Markdown lines.
    """
    lines = ["#### With the estimate saturated to the shipped box", "",
             "The shipped configurations of the systems below hold every method's estimate in "
             "a box (`observer.estimate_lower/upper`, against high-gain peaking); the ladder "
             "above scores without it. The same test sets with every method boxed "
             "([`benchmarks/peaking.py`](benchmarks.md"
             "#peaking-and-the-saturation-box-venvbinpython-benchmarkspeakingpy)"
             "; ours against the RK4-model high-gain observer, EKF and UKF):", "",
             "| system | box (lower … upper) | best baseline in / out | ours in | best in "
             "| ours out | best out | lower RMSE and faster settling, in / out |",
             "|---|---|---|---|---|---|---|---|"]
    for system in peaking["systems"]:
        boxed = {r["method"]: r for r in system["rows"] if r["saturated"]}
        ours = boxed.pop("ours")
        v = {k: verdict(ours, boxed, k) for k in ("in_domain", "out_of_domain")}
        box = f"{system['observer.estimate_lower']} … {system['observer.estimate_upper']}"
        best = {k: boxed[v[k]["best"]][k] for k in v}
        lines.append(f"| {system['title']} | {box} | {v['in_domain']['best']} / "
                     f"{v['out_of_domain']['best']} | {_cell(ours['in_domain'])} | "
                     f"{_cell(best['in_domain'])} | {_cell(ours['out_of_domain'])} | "
                     f"{_cell(best['out_of_domain'])} | "
                     + " / ".join("yes" if v[k]["wins"] else "no" for k in v) + " |")
    return lines + [""]


def section(outcomes: Sequence[SystemOutcome], comparison_dir: str, command: str,
            peaking: Optional[Mapping[str, Any]] = None) -> List[str]:
    """
    Return the results-document section of issue 6.

    Goal check, then per system the ablation table and the comparison against every
    baseline. ``comparison_dir`` is the baselines' folder relative to ``docs/`` (the section
    goes into ``docs/results.md``); ``peaking``, ``benchmarks/peaking.py``'s JSON, adds the
    goal check with the saturation box.
    """
    lines = ["## Beyond the paper: the learned observer against the best tuned baseline", "",
             f"Regenerated by `{command}`. Truth integrated finely (preset `fine_truth`: RK4, "
             "10 sub-steps per sample), so that no observer is rewarded for sharing the "
             "simulator's Euler step; the baselines' tuned results are those of "
             f"[docs/{comparison_dir}/results.md]({comparison_dir}/results.md), on the same test "
             "sets. Where a rung integrates the observer's model otherwise than with Euler, "
             "every baseline is tuned again with that model on the same validation set (rows "
             "`<method>, rk4 model`), and the best baseline is the best of all of them: "
             "the fewest "
             "diverged runs, then the lowest RMSE after the transient. Each "
             "rung adds one change to the rung above it and is trained from "
             "simulated measurements only. The rung kept per system is the one with the lowest "
             "validation score (mean RMSE after the transient over 20 validation conditions in "
             "the training box and 20 outside it; infinite if any diverged; where every rung "
             "diverged somewhere, the one with the fewest diverged validation runs): chosen "
             "on validation, never on the test sets. Cells: RMSE after the transient (mean over "
             "the conditions) / median settling time / diverged runs of 50.", "",
             "### Goal check", "",
             "| system | kept rung | best baseline in / out | RMSE ratio ours ÷ best, in / out "
             f"| lower RMSE and faster settling, in / out | within {NOISE_FACTOR:g}× of the "
             "best, in / out | ours diverged (in + out + named) |",
             "|---|---|---|---|---|---|---|"]
    yes = lambda flag: "yes" if flag else "no"  # noqa: E731
    for o in outcomes:
        v, s = o.verdicts, o.chosen["sets"]
        div = s["in_domain"]["diverged"] + s["out_of_domain"]["diverged"] + s["named"]["diverged"]
        near = [yes(v[k]["ratio"] <= NOISE_FACTOR) for k in ("in_domain", "out_of_domain")]
        lines.append(f"| {o.variant.title} | `{o.chosen['rung']}` | {v['in_domain']['best']} / "
                     f"{v['out_of_domain']['best']} | {v['in_domain']['ratio']:.2g} / "
                     f"{v['out_of_domain']['ratio']:.2g} | {yes(v['in_domain']['wins'])} / "
                     f"{yes(v['out_of_domain']['wins'])} | {near[0]} / {near[1]} | {div} |")
    won = sum(o.wins for o in outcomes)
    lines += ["", f"Variants won on both sets: {won} of {len(outcomes)}.", ""]
    for o in outcomes:
        if o.variant.key in TARGETS:
            key, bound, what = TARGETS[o.variant.key]
            got = o.chosen["sets"]["in_domain"][key]
            lines.append(f"- {o.variant.title}, {what}: {got:.3g} in domain "
                         f"({'met' if got < bound else 'missed'}).")
    lines.append("")
    if peaking:
        lines += saturated_goal_lines(peaking)
    for o in outcomes:
        lines += [f"### {o.variant.title}", "", "Ablation (each rung adds one change):", "",
                  *ablation_table(o.records, o.chosen["rung"]), "",
                  "Kept rung against every tuned baseline:", "",
                  *comparison_table(o.chosen, o.baselines), ""]
    return lines
