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
The learned Riccati gain on the v2 bar (issue 17, design 2).

For each configuration and variant: the v2 conditions (their hashes checked against the
bar's record), the learned Riccati observer (:mod:`nn_smo_ros.core.riccati`) trained from
the ``training`` set's measurements alone (the state-free baselines' data) in the
:data:`DESIGNS` (the calibrating one, without the SMC term; its ablations calibrating
beside the SMC term and not calibrating), each design's seed the best on the ``tuning``
set's measurements (its state is never read); then scored on
the test sets in both forms (prediction ``x̂(k|k-1)``, the bar's information set, and
filtered ``x̂(k|k)``) and judged against the bar's record
(:func:`experiments.bar_v2.verdict`) and against the whole bar tuned again on the
calibrated model (what the calibration alone is worth).

Then the two-stage design, :data:`TUNED`: the model calibrated without the SMC term
(:data:`CALIBRATION`, ``calibration_from``) is fixed, and the gain (with the SMC term)
is trained again on it from that model's state-free filter, because in joint training ``Q``
has already grown to absorb the model error the training starts with; a calibration that
diverged or is implausible is not tuned (as in the core). The identifiability guard keeps
the calibrated model only where it predicts the tuning set's measurements better than the
datasheet's does (``kept``: :data:`TUNED` or ``riccati_smc``). Where the measurements are
noisy, the calibrating designs fit the innovations' likelihood instead, and the guard is
the likelihood's against :data:`LIKELIHOOD_DATASHEET`, as in the core.

Training starts from the state-free-tuned EKF of the record, or its UKF for
``--recursion unscented`` (isotropic q, r, p0, the
datasheet's coefficients) and learns diagonal Q, R, P0, the SMC's k0 and boundary layer
and the coefficient factors on the same objective family: the output predicted
:func:`~nn_smo_ros.core.riccati_training.ahead_steps` ahead, over the whole record and after the
transient, each counted in decades (``log_terms``); on noisy measurements the calibrating
designs and :data:`LIKELIHOOD_DATASHEET` fit the innovations' likelihood.

Run: ``python -m experiments.riccati_v2 --records DIR --output DIR [--configs ...]
[--variants ...] [--shard I/N]``; ``--report-only`` writes the report from saved results;
``--reuse DIR`` takes the designs of saved results and runs the stages after them again.
"""
from __future__ import annotations

import argparse
import math
import time
from pathlib import Path
from typing import Any, Dict, List, Optional

from nn_smo_ros.cli.common import run_main
from nn_smo_ros.config import Config, load_config
from nn_smo_ros.core.baselines import FilterSettings
from nn_smo_ros.core.choices import CALIBRATION_OBJECTIVES as CORE_CALIBRATION_OBJECTIVES
from nn_smo_ros.core.choices import CALIBRATION_RECURSIONS, RECURSIONS
from nn_smo_ros.core.riccati_training import (CALIBRATION_RECURSION, EVALUATIONS, SmcStart,
                                              calibration_recursions, keeps_calibration,
                                              likelihood_guard, likelihood_objective,
                                              measurements_noisy, objective,
                                              output_noise_share, pick_calibration,
                                              validation_nll)
from nn_smo_ros.core.riccati_training import train_design as core_train_design
from nn_smo_ros.core.training import TrainingData
from nn_smo_ros.results_file import dump_json, load_json

from experiments.bar_v2 import (FilteredEstimate, baseline_config, run_variant, score_sets,
                                scoring_config, verdict)
from experiments.conditions_v2 import (CONFIGS, QUICK, VARIANT_BY_NAME, VARIANTS, Conditions,
                                       Sizes, config_path, make_conditions, output_spread)
from experiments.results_v2 import bar_cell, cell, record_path

#: Seeds of each design with the SMC term; the ablation without it gets one.
SEEDS = 2
#: The paper's seven systems, one configuration each.
SYSTEMS = ("rossler", "harmonic_oscillator", "sin_cos_oscillator", "sanfelice",
           "sanfelice_modified", "three_tank_exp1", "reverse_duffing")


def training_data(test_set) -> TrainingData:
    """Return a set's measurements and initial estimates (never its states)."""
    traj = test_set.trajectories
    return TrainingData(t=traj.t, u=traj.u, y=traj.y, xhat0=test_set.xhat0)


def objective_for(cfg: Config, conditions: Conditions):
    """Return ``seed -> TrainingSettings``: the core's objective on this cell's sets."""
    span = float(conditions.sets["training"].trajectories.t[-1])
    return lambda seed: objective(cfg.dt, conditions.transient, span, seed)


def filter_settings(cfg: Config) -> FilterSettings:
    """Return the filter's settings: the baselines' RK4 model and saturation box."""
    lower, upper = cfg.estimate_box()
    return FilterSettings(dt=cfg.dt, integrator="rk4",
                          estimate_lower=lower, estimate_upper=upper)


#: The designs: name -> (SMC term on, model calibrated). ``riccati_cal`` calibrates the
#: model (one start, as in the core), the others are ablations: ``riccati_smc_cal``
#: calibrates beside the SMC term, ``riccati_smc`` is the datasheet's model (as many seeds:
#: the identifiability guard weighs it against the calibrated one).
DESIGNS = {"riccati_smc_cal": (True, True), "riccati_cal": (False, True),
           "riccati_smc": (True, False)}
#: The design whose calibrated coefficients the tune stage takes.
CALIBRATION = "riccati_cal"


#: Objectives of the calibrating designs (the core's ``training.calibration_objective``):
#: 'auto', the likelihood where the measurements are noisy, else the output predicted ahead;
#: or either forced, as an ablation.
CALIBRATION_OBJECTIVES = CORE_CALIBRATION_OBJECTIVES
#: With the likelihood's calibration, the datasheet model's filter fitted the same way (no
#: SMC term, one start): what the likelihood's guard weighs the calibration against.
LIKELIHOOD_DATASHEET = "riccati_lik"


def train_design(label: str, cfg: Config, conditions: Conditions, start: Dict[str, float],
                 smc: bool, calibrate: bool, seeds: int, evaluations: int,
                 progress=print, likelihood: bool = False,
                 recursion: str = "jacobian") -> Dict[str, Any]:
    """
    Train one design (:func:`nn_smo_ros.core.riccati_training.train_design`) on the cell.

    From the ``training`` set's measurements, the seed best on the ``tuning`` set's (its
    state is never read), on the innovations' likelihood where ``likelihood``
    (:func:`~nn_smo_ros.core.riccati_training.likelihood_objective`), else on the output
    predicted ahead, on ``recursion``'s covariance. Returns the design's record, with each
    tuning run's likelihood (``val_nll_runs``) where ``likelihood``, and the trained
    observer under ``"observer"`` (dropped before the record is saved).
    """
    prefix = f"{cfg.plant.name} / {conditions.variant.name} {label}"
    tuning = training_data(conditions.sets["tuning"])
    design = core_train_design(
        cfg.plant, filter_settings(cfg), training_data(conditions.sets["training"]), tuning,
        start,
        SmcStart(cfg.observer.k0, cfg.observer.boundary_layer, cfg.observer.alpha)
        if smc else None, cfg.plant.calibratable_params() if calibrate else None, seeds,
        likelihood_objective if likelihood else objective_for(cfg, conditions), progress,
        prefix, evaluations, recursion)
    out = {"seed": design.seed, "val_loss": design.val_loss,
           "values": design.observer.gain_network.values(), "tries": design.tries,
           "observer": design.observer}
    if likelihood:
        out["val_nll_runs"] = validation_nll(design.observer, tuning).tolist()
    return out


#: The baseline whose state-free tuning each recursion starts from.
RECURSION_BASELINE = {"jacobian": "ekf", "unscented": "ukf"}


def recursions_of(result: Dict[str, Any]):
    """Return a saved cell's ``(recursion, calibration_recursion)`` (older: the Jacobian's)."""
    recursion = result.get("recursion", "jacobian")
    return recursion, result.get("calibration_recursion", recursion)


def select_calibration(cells: Dict[str, Dict[str, Any]]) -> Dict[str, Any]:
    """
    Return the cell of the calibration recursion the core would keep.

    ``cells`` maps each calibration recursion (in order) to its cell's result; the one kept
    is :func:`~nn_smo_ros.core.riccati_training.pick_calibration`'s (a kept calibration
    before the datasheet design, then the lower validation objective), and carries
    ``calibration_selection``: the pick, and per recursion that objective, what it kept and
    its kept design's RMSE after the transient per test set (predicted form).
    """
    losses = {r: c["designs"][c["kept"]]["val_loss"] for r, c in cells.items()}
    picked = pick_calibration({r: ("tuned" if c["kept"] == TUNED else "nominal", losses[r])
                               for r, c in cells.items()})
    out = dict(cells[picked])
    out["calibration_selection"] = {
        "picked": picked, "val_loss": losses, "kept": {r: c["kept"] for r, c in cells.items()},
        "rmse_after_transient": {r: {name: s["rmse_after_transient"] for name, s in c[
            "designs"][c["kept"]]["predicted"]["sets"].items()} for r, c in cells.items()}}
    return out


def _selection_line(result: Dict[str, Any]) -> str:
    """Return the report's words on a cell's choice of calibration recursion ('' if none)."""
    selection = result.get("calibration_selection")
    if not selection:
        return ""
    return (f"; the calibration through the {selection['picked']} recursion kept on the "
            "tuning set's objective (" + "; ".join(
                f"{r}: {loss:.4f}, in-domain RMSE "
                f"{selection['rmse_after_transient'][r]['in_domain']:.3g}"
                for r, loss in selection["val_loss"].items()) + ")")


def design_recursion(smc: bool, calibrate: bool, recursion: str,
                     calibration_recursion: str) -> str:
    """
    Return the recursion a design of :data:`DESIGNS` (or the likelihood's) goes through.

    The calibrating designs and the likelihood guard's datasheet filter (no SMC term) share
    the calibration's, as in the core; the datasheet design with the SMC term is the tuned
    one's.
    """
    return calibration_recursion if calibrate or not smc else recursion


#: The two-stage design: the model calibrated by the calibrating design, then fixed, and the
#: gain tuned again on it, starting from the state-free filter of that model.
TUNED = "riccati_smc_tuned"


def run_one(name: str, variant: str, records: Path, seeds: int = SEEDS,
            sizes: Sizes = Sizes(), evaluations: int = EVALUATIONS,
            progress=print, reuse: Optional[Dict[str, Any]] = None,
            calibration: str = "auto", recursion: str = "jacobian",
            calibration_recursion: Optional[str] = None) -> Dict[str, Any]:
    """
    Train, select and score the learned Riccati observer on one configuration × variant.

    ``calibration`` is the calibrating designs' objective (:data:`CALIBRATION_OBJECTIVES`);
    with the likelihood's, :data:`LIKELIHOOD_DATASHEET` is trained too, and the guard is
    the likelihood's, as in the core. ``recursion`` carries the covariance
    (:data:`~nn_smo_ros.core.choices.RECURSIONS`); each design starts from the state-free
    tuning of the baseline with the same recursion (the EKF's or the UKF's).
    ``calibration_recursion`` (one of :data:`~nn_smo_ros.core.choices.RECURSIONS`; None:
    ``recursion``) is the calibrating designs' and the likelihood guard's datasheet filter's
    (:func:`design_recursion`): the model is calibrated through one recursion and the gain
    tuned on it through the same or the other. The core's default, both and the better
    kept (:data:`~nn_smo_ros.core.riccati_training.CALIBRATION_RECURSION`), is a cell run
    once per recursion and :func:`select_calibration` (as :func:`main` does).

    ``reuse``, a saved result of the same cell under the same objective, gives the designs
    it holds already trained and scored (their training is deterministic per seed), each
    where it went through the recursion it would go through here; the others are trained,
    and the stages after them run again, the calibrated bar and :data:`TUNED`.
    """
    calibration_recursion = calibration_recursion or recursion
    if calibration_recursion not in RECURSIONS:
        raise ValueError(f"calibration_recursion '{calibration_recursion}': one cell runs one "
                         f"of {list(RECURSIONS)}; select_calibration picks between cells")
    started = time.perf_counter()
    path = record_path(records, name, variant)
    if not path.is_file():
        raise SystemExit(f"{name} / {variant}: no bar record at {path}; run "
                         "experiments.results_v2 first (with the same sizes)")
    record = load_json(path)
    cfg = load_config(config_path(name))
    nominal = make_conditions(name, VARIANTS[0], sizes, cfg=cfg)
    conditions = nominal if variant == VARIANTS[0].name else make_conditions(
        name, VARIANT_BY_NAME[variant], sizes, output_spread(nominal.sets["in_domain"]), cfg)
    if conditions.hashes() != record["hashes"]:
        raise SystemExit(f"{name} / {variant}: the conditions' hashes differ from the "
                         "record's; rerun experiments.results_v2 first")
    base_cfg = scoring_config(baseline_config(cfg), conditions)
    baseline = RECURSION_BASELINE[recursion]
    starts = {r: record["methods"][RECURSION_BASELINE[r]]["state_free"]["params"]
              for r in (recursion, calibration_recursion)}
    start = starts[recursion]
    noise_share = output_noise_share(conditions.sets["training"].trajectories.y).tolist()
    if calibration == "auto":
        calibration = "likelihood" if measurements_noisy(
            training_data(conditions.sets["training"])) else "ahead"
    out: Dict[str, Any] = {"config": name, "variant": variant, "start": start, "designs": {},
                           "calibration_objective": calibration, "noise_share": noise_share,
                           "recursion": recursion,
                           "calibration_recursion": calibration_recursion}
    dt = cfg.dt
    observers: Dict[str, Any] = {}
    reused_sets: Dict[str, Dict[str, Any]] = {}  # label -> form -> sets, of reused designs
    if reuse is not None and (reuse["config"], reuse["variant"]) != (name, variant):
        raise SystemExit(f"{name} / {variant}: the result to reuse is for "
                         f"{reuse['config']} / {reuse['variant']}")
    if reuse is not None and reuse.get("calibration_objective", "ahead") != calibration:
        raise SystemExit(f"{name} / {variant}: the result to reuse calibrated on "
                         f"'{reuse.get('calibration_objective', 'ahead')}', this run on "
                         f"'{calibration}'; run it afresh or pass --calibration")
    designs = dict(DESIGNS, **({LIKELIHOOD_DATASHEET: (False, False)}
                               if calibration == "likelihood" else {}))
    for label, (smc, calibrate) in designs.items():
        own = design_recursion(smc, calibrate, recursion, calibration_recursion)
        theirs = design_recursion(smc, calibrate, *recursions_of(reuse)) \
            if reuse is not None and label in reuse["designs"] else None
        if theirs is not None and theirs != own:
            progress(f"{name} / {variant} {label}: trained again, the result to reuse ran it "
                     f"through the '{theirs}' recursion, this run through '{own}'")
        elif theirs is not None:  # scored: its sets are kept
            saved = reuse["designs"][label]
            if calibration == "likelihood" and label in (CALIBRATION, LIKELIHOOD_DATASHEET) \
                    and "val_nll_runs" not in saved:
                raise SystemExit(f"{name} / {variant}: the result to reuse predates the "
                                 "likelihood's guard (no val_nll_runs); run it afresh")
            out["designs"][label] = {k: v for k, v in saved.items()
                                     if k not in ("predicted", "filtered")}
            reused_sets[label] = {form: saved[form]["sets"] for form in ("predicted", "filtered")}
            continue
        design = train_design(label, base_cfg, conditions, starts[own], smc, calibrate,
                              seeds if smc else 1, evaluations, progress,
                              calibration == "likelihood" and (calibrate or not smc), own)
        observers[label] = design.pop("observer")
        out["designs"][label] = design
    # The tune stage takes the calibration made without the SMC term, as the core does: the
    # term absorbs model error, so a calibration beside it is confounded with it.
    out["calibration_from"] = CALIBRATION
    # The hardest honest bar for a calibrated design: every baseline tuned again, both
    # ways, on the calibrating design's calibrated model (what the calibration alone is worth).
    found = out["designs"][CALIBRATION]["values"].get("coefficients", {})
    out["calibration_found"] = found  # then off the plant's output symmetries, as the core
    coefficients = cfg.plant.off_output_symmetries(found)
    calibrated_cfg = cfg.with_overrides({f"plant.params.{k}": v
                                         for k, v in coefficients.items()})
    calibrated = run_variant(calibrated_cfg, conditions, None, device="cpu")
    out["calibrated_bar"] = {"coefficients": coefficients, "methods": calibrated["methods"]}
    # Calibrate first, then tune: joint training lets Q absorb the model error it starts
    # with, so the gain is tuned again with the model fixed, from that model's filter. As in
    # the core, a calibration that diverged or is implausible is not tuned.
    tuned_loss = math.inf
    if math.isfinite(out["designs"][CALIBRATION]["val_loss"]):
        design = train_design(TUNED, scoring_config(baseline_config(calibrated_cfg), conditions),
                              conditions, calibrated["methods"][baseline]["state_free"]["params"],
                              True, False, seeds, evaluations, progress, recursion=recursion)
        observers[TUNED] = design.pop("observer")
        design["values"]["coefficients"] = coefficients
        out["designs"][TUNED], tuned_loss = design, design["val_loss"]
    # The identifiability guard: the calibrated model only where the tuning set's
    # measurements resolve it (with noisy ones, their likelihood, as in the core).
    out["guard"] = {"objective": calibration}
    if calibration == "likelihood":
        runs = [out["designs"][k]["val_nll_runs"] for k in (CALIBRATION, LIKELIHOOD_DATASHEET)]
        out["guard"].update(likelihood_guard(*runs))
    out["kept"] = TUNED if keeps_calibration(
        tuned_loss, out["designs"]["riccati_smc"]["val_loss"],
        resolved=out["guard"].get("resolved")) else "riccati_smc"
    for label, design in out["designs"].items():
        if label in reused_sets:
            for form, sets in reused_sets[label].items():
                design[form] = {"sets": sets}
        else:
            observer = observers[label]
            for form, estimator in (("predicted", observer),
                                    ("filtered", FilteredEstimate(observer))):
                design[form] = {"sets": score_sets(base_cfg, estimator, conditions.sets)[0]}
        for form in ("predicted", "filtered"):
            judged = dict(record, ours={"sets": design[form]["sets"]})
            for tuning in ("oracle", "state_free"):
                design[form][tuning] = verdict(judged, tuning, dt)[0]
                design[form][f"{tuning}_calibrated"] = verdict(
                    dict(judged, methods=calibrated["methods"]), tuning, dt)[0]
    out["truth_coefficients"] = {**cfg.plant.params, **conditions.perturbed}
    out["dt"] = dt
    out["seconds"] = time.perf_counter() - started
    return out


def calibrated_pick(result: Dict[str, Any]):
    """
    Return the method, and its scores, that a user without states would keep.

    Of the baselines tuned state-free on the calibrated model, the one with the lowest
    state-free objective (the same objective for all): calibration, tuning and choice all
    from measurements.
    """
    methods = result["calibrated_bar"]["methods"]
    method = min(methods, key=lambda m: methods[m]["state_free"]["objective"])
    return method, methods[method]["state_free"]["sets"]


def _kept_summary(results: List[Dict[str, Any]], records: Path) -> List[str]:
    """Return the table of the kept design per cell (the guard's choice), prediction form."""
    rows = ["## The kept design per cell", "",
            "The design the identifiability guard keeps (`kept`), the prediction x̂(k|k−1): "
            "RMSE after the transient · median settling in the box, then its verdicts.", "",
            "| configuration | variant | kept | in domain | out of domain | O | S | O cal | "
            "S cal |", "|---|---|---|---|---|---|---|---|---|"]
    tally: Dict[str, Dict[str, int]] = {}
    for r in results:
        kept = r.get("kept", next(iter(DESIGNS)))
        d = r["designs"][kept]["predicted"]
        verdicts = [d[k] for k in ("oracle", "state_free", "oracle_calibrated",
                                   "state_free_calibrated")]
        for key, v in zip(("O", "S", "O cal", "S cal"), verdicts):
            tally.setdefault(key, {"won": 0, "tied": 0, "lost": 0})[v] += 1
        rows.append(f"| {r['config']} | {r['variant']} | {kept} | "
                    f"{cell(d['sets']['in_domain'])} | {cell(d['sets']['out_of_domain'])} | "
                    + " | ".join(verdicts) + " |")
    rows += ["", "Cells won / tied / lost: " + "; ".join(
        f"{key} {t['won']} / {t['tied']} / {t['lost']}" for key, t in tally.items()), ""]
    return rows


def _guard_text(guard: Dict[str, Any]) -> str:
    """Return how the likelihood's guard judged, for the report ('' for the ahead guard)."""
    if guard.get("objective") != "likelihood":
        return ""
    return (f", by the likelihood: NLL {guard['calibrated_nll']:.4f} calibrated against "
            f"{guard['datasheet_nll']:.4f} on the datasheet model, "
            + ("resolved" if guard["resolved"] else "not resolved"))


def report(results: List[Dict[str, Any]], records: Path) -> str:
    """Return the markdown report: per cell ours (both forms) against the bars."""
    lines = ["# The learned Riccati gain on the v2 bar (issue 17)", "",
             "Generated by `python -m experiments.riccati_v2`. Each cell: RMSE after the "
             "transient · median settling · diverged runs (of 50). *pred* is the estimate "
             "x̂(k|k−1), the bar's information set; *filt* is x̂(k|k). Verdicts against the "
             "best oracle-tuned (O) and state-free-tuned (S) baseline per metric, on the "
             "nominal model (the v2 bar) and on the calibrated model the tune stage took (O "
             "cal, S cal: every baseline tuned again on it).", ""]
    lines += _kept_summary(results, records)
    for r in results:
        record = load_json(record_path(records, r["config"], r["variant"]))
        calibrated = dict(record, methods=r["calibrated_bar"]["methods"])
        truth = r["truth_coefficients"]
        learned = r["calibrated_bar"]["coefficients"]
        lines += [f"## {r['config']} / {r['variant']}", "",
                  f"Recursion: {recursions_of(r)[0]}"
                  + (f" (calibrated through the {recursions_of(r)[1]} recursion)"
                     if len(set(recursions_of(r))) > 1 and "calibration_selection" not in r
                     else "") + _selection_line(r), "",
                  "Calibrated coefficients (truth): " + ", ".join(
                      f"{k} {v:.4g} ({truth[k]:.4g})" for k, v in learned.items())
                  + ("" if r.get("calibration_found", learned) == learned else
                     "; found " + ", ".join(f"{k} {v:.4g}" for k, v in
                                            r["calibration_found"].items())
                     + ", then projected off the plant's output symmetries"), "",
                  "Calibration taken from: "
                  f"{r.get('calibration_from', next(iter(DESIGNS)))} (objective: "
                  f"{r.get('calibration_objective', 'ahead')}"
                  + (f"; output noise σ/spread {', '.join(f'{v:.2g}' for v in r['noise_share'])}"
                     if "noise_share" in r else "") + "); kept on the tuning "
                  "set's measurements (the identifiability guard"
                  + _guard_text(r.get("guard", {})) + "): "
                  f"{r.get('kept', next(iter(DESIGNS)))}", "",
                  "| | in domain | out of domain | O | S | O cal | S cal |",
                  "|---|---|---|---|---|---|---|"]
        for label, rec in (("bar", record), ("bar, calibrated model", calibrated)):
            for tuning in ("oracle", "state_free"):
                lines.append(f"| {label}, {tuning} | {bar_cell(rec, tuning, 'in_domain')} | "
                             f"{bar_cell(rec, tuning, 'out_of_domain')} | | | | |")
        for label, design in r["designs"].items():
            for form in ("predicted", "filtered"):
                d = design[form]
                lines.append(f"| {label}, {form[:4]} | {cell(d['sets']['in_domain'])} | "
                             f"{cell(d['sets']['out_of_domain'])} | {d['oracle']} | "
                             f"{d['state_free']} | {d['oracle_calibrated']} | "
                             f"{d['state_free_calibrated']} |")
        method, pick = calibrated_pick(r)
        verdicts = [verdict(dict(rec, ours={"sets": pick}), tuning, r["dt"])[0]
                    for rec in (record, calibrated) for tuning in ("oracle", "state_free")]
        lines.append(f"| calibrated model + {method} (state-free pick), pred | "
                     f"{cell(pick['in_domain'])} | {cell(pick['out_of_domain'])} | "
                     + " | ".join(verdicts) + " |")
        lines.append("")
    return "\n".join(lines) + "\n"


def _through(args: argparse.Namespace, cell: Optional[Dict[str, Any]] = None):
    """Return the calibration recursions of this run (``auto``: one without noise, by ``cell``)."""
    noisy = cell is None or cell.get("calibration_objective") == "likelihood"
    return calibration_recursions(args.recursion, args.calibration_recursion, noisy)


def _check_done(args: argparse.Namespace, name: str, variant: str, path: Path) -> None:
    """Refuse a saved cell at ``path`` of another recursion or calibration than this run's."""
    saved = load_json(path)
    done, done_cal = recursions_of(saved)
    picked = saved.get("calibration_selection", {}).get("val_loss", [done_cal])
    through = _through(args, saved)
    if done != args.recursion or list(picked) != list(through):
        raise SystemExit(f"{name} / {variant}: {path} holds the '{done}' recursion's result "
                         f"(calibrated through {' and '.join(repr(r) for r in picked)}), not "
                         f"'{args.recursion}' calibrated through "
                         f"{' and '.join(repr(r) for r in through)}; use another --output")


def _saved_part(args: argparse.Namespace, name: str, variant: str, part: Path,
                recursion: str) -> Dict[str, Any]:
    """Return a saved calibration's cell, refused where it is not this run's."""
    cell = load_json(part)
    if args.calibration != "auto" and cell.get("calibration_objective") != args.calibration:
        raise SystemExit(f"{name} / {variant}: {part} calibrated on "
                         f"'{cell.get('calibration_objective')}', this run on "
                         f"'{args.calibration}'; use another --output")
    if recursions_of(cell) != (args.recursion, recursion):
        raise SystemExit(f"{name} / {variant}: {part} is not the '{args.recursion}' "
                         f"recursion calibrated through '{recursion}'; use another --output")
    return cell


def run_calibrations(args: argparse.Namespace, name: str, variant: str, path: Path,
                     reuse: Optional[Dict[str, Any]]) -> Dict[str, Any]:
    """
    Run a cell once per calibration recursion of this run and return the one kept.

    With more than one, each calibration's cell is saved beside ``path``
    (``<cell>__calibrated_<r>.json``, resumed from there), the second reusing the first's
    datasheet designs, and :func:`select_calibration` keeps one; ``auto`` stops after the
    Jacobian's cell where it was calibrated without noise (:func:`_through`).
    """
    through = _through(args)
    cells: Dict[str, Dict[str, Any]] = {}
    for r in through:
        if cells and r not in _through(args, next(iter(cells.values()))):
            break  # auto without noise: the Jacobian's calibration alone
        part = path.with_name(f"{path.stem}__calibrated_{r}.json")
        if len(through) > 1 and part.is_file():
            cells[r] = _saved_part(args, name, variant, part, r)
            continue
        cells[r] = run_one(name, variant, args.records, args.seeds,
                           QUICK if args.quick else Sizes(), 2 if args.quick else EVALUATIONS,
                           # the datasheet designs of the first calibration's cell
                           reuse=reuse or next(iter(cells.values()), None),
                           calibration=args.calibration, recursion=args.recursion,
                           calibration_recursion=r)
        if len(through) > 1:
            dump_json(cells[r], part)
        print(f"{name} / {variant} calibrated through {r}: {cells[r]['seconds']:.0f} s",
              flush=True)
    return select_calibration(cells) if len(cells) > 1 else next(iter(cells.values()))


def main(argv: Optional[List[str]] = None) -> int:
    """Run the learned Riccati gain on the v2 bar."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument("--records", type=Path, required=True,
                        help="the bar's records (experiments.results_v2 --output DIR/v2/records)")
    parser.add_argument("--output", type=Path, required=True, help="folder for results")
    parser.add_argument("--configs", nargs="+", default=list(SYSTEMS), choices=CONFIGS)
    parser.add_argument("--variants", nargs="+", default=[v.name for v in VARIANTS],
                        choices=[v.name for v in VARIANTS])
    parser.add_argument("--seeds", type=int, default=SEEDS)
    parser.add_argument("--shard", default="0/1", help="I/N: run every N-th task from I")
    parser.add_argument("--report-only", action="store_true")
    parser.add_argument("--reuse", type=Path,
                        help="folder of saved results of the same cells: the designs they "
                             "hold are taken as trained, and the calibrated bar and the tune "
                             "stage run again")
    parser.add_argument("--calibration", choices=CALIBRATION_OBJECTIVES, default="auto",
                        help="the calibrating designs' objective: as the core chooses by the "
                        "measurements' noise (auto), or the output predicted ahead or the "
                        "innovations' likelihood forced (an ablation)")
    parser.add_argument("--recursion", choices=RECURSIONS, default="jacobian",
                        help="the learned gain's covariance: through the model's Jacobian "
                        "(the EKF's) or sigma points (the UKF's), each started from that "
                        "baseline's state-free tuning")
    parser.add_argument("--calibration-recursion", choices=CALIBRATION_RECURSIONS,
                        default=CALIBRATION_RECURSION,
                        help="the calibrating designs' recursion (and the likelihood guard's "
                        "datasheet filter's): as the core, auto = the Jacobian's and the "
                        "gain's own, each cell run through each (saved beside it as "
                        "<cell>__calibrated_<recursion>.json) and the better on the tuning "
                        "set kept; or one forced (an ablation)")
    parser.add_argument("--quick", action="store_true",
                        help="quick sizes, two rollouts per seed (a smoke run, not a result)")
    args = parser.parse_args(argv)
    index, count = (int(v) for v in args.shard.split("/"))
    args.output.mkdir(parents=True, exist_ok=True)
    tasks = [(c, v) for c in args.configs for v in args.variants]
    if not args.report_only:
        for k, (name, variant) in enumerate(tasks):
            path = args.output / f"{name}__{variant}.json"
            if k % count != index:
                continue
            if path.is_file():  # done; a result of the other recursion would be misread
                _check_done(args, name, variant, path)
                continue
            saved = None if args.reuse is None else args.reuse / path.name
            if saved is not None and not saved.is_file():
                raise SystemExit(f"{name} / {variant}: --reuse has no {saved}")
            result = run_calibrations(args, name, variant, path,
                                      None if saved is None else load_json(saved))
            dump_json(result, path)
    results = [load_json(args.output / f"{c}__{v}.json") for c, v in tasks
               if (args.output / f"{c}__{v}.json").is_file()]
    (args.output / "riccati_v2.md").write_text(report(results, args.records))
    print(f"wrote {args.output / 'riccati_v2.md'} ({len(results)} of {len(tasks)} cells)")
    return 0


if __name__ == "__main__":
    raise SystemExit(run_main(main))
