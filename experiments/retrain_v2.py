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
``python -m experiments.retrain_v2``: the learned observer retrained on the real plant's bags.

Issue 16, item 4. In a mismatch variant the plant is not the model, and a user retrains
from what the plant logged. For every configuration and mismatch variant
(:mod:`experiments.conditions_v2`) this runs the README's record → retrain path with the
perturbed simulator as "the real plant":

1. **record**: one bag per initial condition of the configuration's own training draw
   (``training.trajectories`` + ``training.validation_trajectories``, ``training.seed``,
   as :func:`nn_smo_ros.experiment.training_data` draws them), each from
   ``plant_simulator_node`` with the variant's truth (``simulation.plant_params``, RK4 in
   :data:`~experiments.conditions_v2.TRUTH_SUBSTEPS` sub-steps, the variant's output
   noise) through ``bag_recorder``, as real processes on loopback;
2. **retrain**: ``nn_smo_train --bag`` on those bags with the configuration's own training
   budget (the same as the shipped model's); the model stays nominal;
3. **score**: the retrained model on the variant's v2 test sets, beside the shipped model
   and the bars (oracle- and state-free-tuned baselines) of that cell's
   :mod:`experiments.results_v2` record, which is run first if it is not saved.

Writes ``<output>/v2/retrain/retrain_v2.md`` (the table, the verdicts against each bar)
and, per cell under ``--work``, the bags, the model, the trainer's loss curve and a JSON
record.
Resumable: a cell whose record is saved is read back, a recorded bag is kept (``--fresh``
redoes them). The default output is ``./nn_smo_retrain_v2_output``; ``--output docs`` writes
the documented report; the bags and models stay in ``--work``, outside ``docs/``.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence

from nn_smo_ros.bag import BagReader
from nn_smo_ros.cli.common import run_main
from nn_smo_ros.config import Config, load_config
from nn_smo_ros.core.model_file import (RICCATI_FORMAT, check_model, load_model,
                                        riccati_gain_from_model)
from nn_smo_ros.experiment import initial_conditions
from nn_smo_ros.nodes.collector import ros_environment, start_node, stop_node
from nn_smo_ros.nodes.plant_simulator import SIM_TIME_ORIGIN
from nn_smo_ros.nodes.runner import ros_value

from experiments.bar_v2 import TUNINGS, best_baseline, run_variant, verdict
from experiments.conditions_v2 import (CONFIGS, QUICK, TRUTH_SUBSTEPS, VARIANT_BY_NAME,
                                       VARIANTS, Conditions, Sizes, config_path,
                                       make_conditions, output_spread, truth_config)
from experiments.results_v2 import cell, check_device, record_path, run_all

#: The variants where the plant is not the model: the ones this retrains for.
MISMATCH_VARIANTS = tuple(v.name for v in VARIANTS if v.mismatch)
#: Simulated seconds recorded beyond ``training.horizon``: a recorder whose side of the
#: discovery lags may miss the first samples, and the trainer needs a whole segment.
SLACK_S = 1.0
#: ``--quick``: three bags, a short horizon and a few optimiser steps of a gain network, run
#: in mode nn (checks the pipeline; the learned Riccati gain's own budget is minutes).
QUICK_TRAINING = {"training.trajectories": 2, "training.validation_trajectories": 1,
                  "training.horizon": 1.0, "training.adam_steps": 3, "training.lbfgs_steps": 0,
                  "training.design": "gain_network", "observer.mode": "nn"}


def simulator_arguments(cfg: Config, conditions: Conditions, x0: Sequence[float],
                        horizon: float, seed: int) -> List[str]:
    """
    Return the ``-p`` arguments of ``plant_simulator_node`` for the variant's truth.

    The truth of :func:`~experiments.conditions_v2.truth_config` (its coefficients, fine
    RK4) from ``x0`` for ``horizon`` s, with the variant's output noise (one σ for every
    output: the simulator has one; a variant whose outputs differ in σ is refused).
    """
    truth = truth_config(cfg, conditions.variant)
    noise = set(conditions.noise_std)
    if len(noise) > 1:
        raise ValueError(f"{conditions.config} / {conditions.variant.name}: output noise σ "
                         f"{conditions.noise_std} differs between outputs; "
                         "simulation.measurement_noise_std is one σ for all")
    args = {"simulation.integrator": "rk4", "simulation.substeps": TRUTH_SUBSTEPS,
            "simulation.x0": [float(v) for v in x0], "simulation.horizon": float(horizon),
            "simulation.measurement_noise_std": float(noise.pop() if noise else 0.0),
            "simulation.process_noise_std": 0.0, "simulation.seed": int(seed),
            **{f"simulation.plant_params.{k}": float(v)
               for k, v in truth.truth_params.items()}}
    return [a for k, v in args.items() for a in ("-p", f"{k}:={ros_value(v)}")]


def _last_stamp(bag: Path, topic: str) -> float:
    """Return the latest publish time (s) on ``topic`` of a bag being written, or -1."""
    if not (bag / "metadata.yaml").is_file():
        return -1.0
    return max((m.publish_time * 1e-9 for m in BagReader([bag]).messages([topic])),
               default=-1.0)


def _wait(condition, timeout: float, what: str, procs: Sequence[subprocess.Popen] = (),
          logs: Sequence[Path] = (), period: float = 0.2) -> None:
    """Poll ``condition`` until true; raise naming ``what`` (and the logs) after ``timeout``."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline or any(p.poll() not in (None, 0) for p in procs):
            tails = "\n".join(f"--- {log}:\n" + log.read_text()[-2000:]
                              for log in logs if log.is_file())
            raise RuntimeError(f"timed out or failed waiting for {what}\n{tails}")
        time.sleep(period)  # polling a file another process writes; no event to wait on


def record_bag(config_file: Path, sim_args: List[str], topics: List[str], bag: Path,
               horizon: float, env: Dict[str, str], rate_factor: float = 20.0,
               timeout: float = 120.0) -> int:
    """
    Record one run of the simulated plant into ``bag`` through ``bag_recorder``.

    Both are real processes on loopback (``env`` from :func:`ros_environment`). The
    simulator waits for the recorder, runs ``horizon`` s of simulated time at
    ``rate_factor`` × real time, and the recorder is stopped once the bag holds the last
    sample. Returns the number of measurements in the bag.
    """
    common = ["--params-file", str(config_file), "-p", "qos.reliability:=reliable",
              "-p", "qos.depth:=1000"]
    bag.parent.mkdir(parents=True, exist_ok=True)
    logs = [bag.parent / f"{bag.name}_recorder.log", bag.parent / f"{bag.name}_simulator.log"]
    recorder = start_node("bag_recorder", [
        *common, "-p", f"recorder.output:={ros_value(str(bag))}",
        "-p", f"recorder.topics:={ros_value(topics)}"], env, logs[0])
    simulator = None
    try:
        _wait(lambda: (bag / "metadata.yaml").is_file(), timeout, "the recorder's bag",
              [recorder], logs)
        simulator = start_node("plant_simulator_node", [
            *common, *sim_args, "-p", f"simulator.rate_factor:={rate_factor}",
            "-p", "simulator.wait_for_subscribers:=1"], env, logs[1])
        if simulator.wait(timeout) != 0:
            raise RuntimeError(f"plant_simulator_node failed:\n{logs[1].read_text()[-2000:]}")
        last = SIM_TIME_ORIGIN + horizon - 1e-6
        _wait(lambda: _last_stamp(bag, topics[0]) >= last, 30.0,
              f"the bag to hold t = {last:.2f} s on {topics[0]}", [recorder], logs, 0.5)
    finally:
        if simulator is not None and simulator.poll() is None:
            stop_node(simulator)
        code = stop_node(recorder)
    if code != 0:
        raise RuntimeError(f"bag_recorder exited with {code}:\n{logs[0].read_text()[-2000:]}")
    return sum(1 for _ in BagReader([bag]).messages([topics[0]]))


def record_bags(cfg: Config, conditions: Conditions, folder: Path, overrides: Dict[str, Any],
                fresh: bool, progress=print) -> List[Path]:
    """
    Record the training and validation bags of one cell (kept ones are reused).

    One bag per initial condition of the configuration's training draw, in order: the
    first ``training.trajectories`` train, the rest validate.
    """
    cfg = cfg.with_overrides(overrides)
    n_train, n_val = cfg.training.trajectories, cfg.training.validation_trajectories
    x0, _ = initial_conditions(cfg, n_train + n_val, cfg.training.seed,
                               cfg.training.include_default_ic)
    horizon = cfg.training.horizon + SLACK_S
    topics = ["/measured_output"] + (["/input"] if cfg.plant.p else [])
    env = ros_environment()
    bags = []
    for k in range(len(x0)):
        bag = folder / f"run_{k:02d}"
        bags.append(bag)
        done = bag / "recorded.json"
        if done.is_file() and not fresh:
            continue
        shutil.rmtree(bag, ignore_errors=True)
        started = time.perf_counter()
        count = record_bag(config_path(conditions.config),
                           simulator_arguments(cfg, conditions, x0[k].tolist(), horizon,
                                               cfg.training.seed + k),
                           topics, bag, horizon, env)
        done.write_text(json.dumps({"x0": x0[k].tolist(), "measurements": count}) + "\n")
        progress(f"  bag {bag.name}: {count} measurements in "
                 f"{time.perf_counter() - started:.1f} s")
    return bags


def retrain(cfg: Config, conditions: Conditions, bags: List[Path], folder: Path,
            overrides: Dict[str, Any], fresh: bool) -> Path:
    """Run ``nn_smo_train --bag`` on ``bags``; return the model file (kept if there)."""
    model = folder / "retrained.pt"
    if model.is_file() and not fresh:
        return model
    cfg = cfg.with_overrides(overrides)
    total = cfg.training.trajectories + cfg.training.validation_trajectories
    sets = {**overrides,
            "bag.validation_fraction": cfg.training.validation_trajectories / total}
    script = Path(sys.executable).parent / "nn_smo_train"  # the console script users run
    train = [str(script)] if script.exists() else [sys.executable, "-m", "nn_smo_ros.cli.train"]
    cmd = train + [
        "--config", str(config_path(conditions.config)), "--bag", *map(str, bags),
        "--output", str(model), "--force", "--figures", str(folder / "figures"), "--quiet",
        *[a for k, v in sets.items() for a in ("--set", f"{k}={v}")]]
    log = folder / "train.log"
    with open(log, "w") as out:
        code = subprocess.run(cmd, stdout=out, stderr=subprocess.STDOUT,
                              env={**os.environ, "MPLBACKEND": "Agg"}).returncode
    if code != 0:
        raise RuntimeError(f"nn_smo_train failed ({code}):\n{log.read_text()[-3000:]}")
    return model


def run_cell(name: str, variant: str, sizes: Sizes, records: Path, folder: Path, fresh: bool,
             quick: bool, device: str, progress=print) -> Dict[str, Any]:
    """Record, retrain and score one configuration × mismatch variant; return its record."""
    path = folder / "record.json"
    if path.is_file() and not fresh:
        saved = json.loads(path.read_text())
        if saved.get("sizes") == sizes.__dict__:
            return saved
    started = time.perf_counter()
    run_all([name], [variant], sizes, records, False, device)  # the bars, if not saved yet
    bar_record = json.loads(record_path(records, name, variant).read_text())
    cfg = load_config(config_path(name))
    nominal = make_conditions(name, VARIANTS[0], sizes, cfg=cfg)
    conditions = make_conditions(name, VARIANT_BY_NAME[variant], sizes,
                                 output_spread(nominal.sets["in_domain"]), cfg)
    overrides = dict(QUICK_TRAINING) if quick else {}
    bags = record_bags(cfg, conditions, folder / "bags", overrides, fresh, progress)
    recorded = time.perf_counter()
    model = retrain(cfg, conditions, bags, folder, overrides, fresh)
    trained = time.perf_counter()
    net, metadata = load_model(model)
    check_model(metadata, cfg.plant, cfg.dt, cfg.observer.integrator)
    if metadata["format"] == RICCATI_FORMAT:  # the learned Riccati gain: its constants
        net = riccati_gain_from_model(net, metadata)
    # Run as trained: the configuration's mode, or the one the overrides set.
    scored = run_variant(cfg.with_overrides(overrides), conditions, net, baselines=(),
                         device=device)
    record = {"config": name, "variant": variant, "sizes": sizes.__dict__,
              "hashes": conditions.hashes(), "bars_hashes": bar_record["hashes"],
              "perturbed": conditions.perturbed, "noise_std": conditions.noise_std,
              "bags": len(bags), "training": {**{k: cfg.with_overrides(overrides)[k] for k in (
                  "training.trajectories", "training.validation_trajectories",
                  "training.design", "training.horizon", "training.adam_steps",
                  "training.lbfgs_steps")}},
              "retrained": scored["ours"], "shipped": bar_record["ours"],
              "methods": bar_record["methods"],
              "seconds": {"record": recorded - started, "train": trained - recorded,
                          "score": time.perf_counter() - trained}}
    if record["hashes"] != record["bars_hashes"]:
        raise RuntimeError(f"{name} / {variant}: the saved bar record was scored on other "
                           f"test sets than these (hashes differ); rerun it with --fresh")
    path.write_text(json.dumps(record, default=float) + "\n")
    return record


def verdicts(record: Dict[str, Any], who: str) -> Dict[str, str]:
    """Return ``who`` ('retrained' or 'shipped') against each bar: won / tied / lost."""
    as_ours = {"ours": record[who], "methods": record["methods"]}
    dt = load_config(config_path(record["config"])).dt
    return {tuning: verdict(as_ours, tuning, dt)[0] for tuning in TUNINGS}


def report(cells: List[Dict[str, Any]], quick: bool, missing: Sequence[str] = ()) -> str:
    """Return the Markdown report of every cell."""
    lines = ["# v2: the learned observer retrained on the real plant's bags", "",
             "Built by `python -m experiments.retrain_v2"
             + (" --quick" if quick else "") + "` (issue 16, item 4)"
             + (": **quick run, a pipeline check, not a result**." if quick else "."), "",
             "The plant is perturbed (the variant's coefficients), the observer's model stays "
             "nominal. *Shipped*: the model of `models/`, trained on the nominal plant. "
             "*Retrained*: the same configuration and training budget, trained by "
             "`nn_smo_train --bag` on bags recorded by `bag_recorder` from "
             "`plant_simulator_node` with `simulation.plant_params` set to the truth's "
             "coefficients, one bag per initial condition of the training draw. The bars "
             "are the cell's [v2 record](../results_v2.md) (oracle- and state-free-tuned "
             "EKF, UKF, high-gain and constant-gain observers, the best per metric on the "
             "test set).", "",
             "In the training box: RMSE after the transient · median settling · diverged "
             "runs; verdicts as in the v2 report (won: lower RMSE and faster settling, in "
             "and out of the box).", "",
             "| system | variant | shipped | retrained | best oracle-tuned | "
             "best state-free-tuned | retrained: oracle / state-free | "
             "shipped: oracle / state-free |",
             "|---|---|---|---|---|---|---|---|"]
    tally = {t: {"won": 0, "tied": 0, "lost": 0} for t in TUNINGS}
    for c in cells:
        bars = []
        for tuning in TUNINGS:
            bar = best_baseline(c, tuning, "in_domain")
            settle = "never" if not math.isfinite(bar.settling) else f"{bar.settling:.2f} s"
            bars.append(f"{bar.rmse:.2e} ({bar.rmse_method}) · {settle} "
                        f"({bar.settling_method}) · {bar.diverged}")
        mine, shipped = verdicts(c, "retrained"), verdicts(c, "shipped")
        for tuning in TUNINGS:
            tally[tuning][mine[tuning]] += 1
        lines.append(f"| {c['config']} | {c['variant']} | "
                     f"{cell(c['shipped']['sets']['in_domain'])} | "
                     f"{cell(c['retrained']['sets']['in_domain'])} | {bars[0]} | {bars[1]} | "
                     f"{' / '.join(mine[t] for t in TUNINGS)} | "
                     f"{' / '.join(shipped[t] for t in TUNINGS)} |")
    lines += ["", "Retrained, of " + str(len(cells)) + " cells: " + "; ".join(
        f"against the {t.replace('_', '-')}-tuned bar won {n['won']}, tied {n['tied']}, "
        f"lost {n['lost']}" for t, n in tally.items()) + ".", "",
        "Out of the training box:", "",
        "| system | variant | shipped | retrained |", "|---|---|---|---|"]
    for c in cells:
        lines.append(f"| {c['config']} | {c['variant']} | "
                     f"{cell(c['shipped']['sets']['out_of_domain'])} | "
                     f"{cell(c['retrained']['sets']['out_of_domain'])} |")
    costs = "; ".join(
        f"{c['config']} / {c['variant']}: record {c['seconds']['record']:.0f}, train "
        f"{c['seconds']['train']:.0f}, score {c['seconds']['score']:.0f}" for c in cells)
    lines += ["", "Cost per cell (s; record includes running the cell's bars, where their "
              f"record was not saved yet): {costs}.", ""]
    if missing:
        lines += ["Not run yet: " + ", ".join(missing) + ".", ""]
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m experiments.retrain_v2",
                                     description=__doc__.strip().splitlines()[0])
    parser.add_argument("--configs", nargs="+", default=list(CONFIGS), choices=CONFIGS)
    parser.add_argument("--variants", nargs="+", default=list(MISMATCH_VARIANTS),
                        choices=MISMATCH_VARIANTS)
    parser.add_argument("--quick", action="store_true",
                        help="tiny sets, three short bags, a few training steps: checks the "
                             "pipeline, not the method")
    parser.add_argument("--fresh", action="store_true",
                        help="record, train and score again what is saved")
    parser.add_argument("--records", type=Path, default=None,
                        help="folder of the results_v2 records (the bars; default "
                             "<output>/v2/records); a missing one is run first")
    parser.add_argument("--work", type=Path, default=Path("nn_smo_retrain_v2_work"),
                        help="folder of the bags, models and per-cell records, the run's "
                             "state (default ./nn_smo_retrain_v2_work: outside --output, so "
                             "that --output docs gets the report alone)")
    parser.add_argument("--report-only", action="store_true",
                        help="run nothing: write the report from the saved cells, naming the "
                             "missing ones (after runs split over processes by --variants)")
    parser.add_argument("--device", default="cpu",
                        help="torch device of the bars' tuning rollouts, if they are run")
    parser.add_argument("--output", type=Path, default=Path("nn_smo_retrain_v2_output"),
                        help="folder of v2/retrain/retrain_v2.md (default "
                             "./nn_smo_retrain_v2_output; docs only if named)")
    return parser


def main_body(argv: Optional[List[str]] = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    check_device(parser, args.device)
    sizes = QUICK if args.quick else Sizes()
    records = args.records or args.output / "v2" / "records"
    work = args.work
    started = time.perf_counter()
    cells, missing = [], []
    for name in args.configs:
        for variant in args.variants:
            if args.report_only:
                path = work / f"{name}__{variant}" / "record.json"
                saved = json.loads(path.read_text()) if path.is_file() else None
                if saved is None or saved.get("sizes") != sizes.__dict__:
                    missing.append(f"{name} / {variant}")
                else:
                    cells.append(saved)
                continue
            print(f"{name} / {variant}", flush=True)
            c = run_cell(name, variant, sizes, records, work / f"{name}__{variant}",
                         args.fresh, args.quick, args.device,
                         lambda line: print(line, flush=True))
            print(f"  shipped {cell(c['shipped']['sets']['in_domain'])}; retrained "
                  f"{cell(c['retrained']['sets']['in_domain'])}", flush=True)
            cells.append(c)
    if not cells:
        parser.error(f"no saved cell under {work} for these configurations and variants")
    out = args.output / "v2" / "retrain" / "retrain_v2.md"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(report(cells, args.quick, missing))
    print(f"report {out} ({time.perf_counter() - started:.0f} s)")
    return 0


def main(argv: Optional[List[str]] = None) -> int:
    """Console entry point."""
    return run_main(main_body, argv)


if __name__ == "__main__":
    sys.exit(main())
