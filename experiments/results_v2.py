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
``python -m experiments.results_v2``: the shipped models against the honest bar (issue 16).

For every configuration of a shipped model and every v2 variant
(:mod:`experiments.conditions_v2`): tunes every baseline twice (oracle, state-free;
:mod:`experiments.bar_v2`), scores them and the shipped model on the same test sets,
and writes ``<output>/v2/results_v2.md`` (the headline table, the verdict counts, every
cell), the records as JSON and a figure; the headline block goes at the top of
``<output>/results.md`` (the older tables below it stay as they are).

Resumable: each configuration × variant is saved under ``<output>/v2/records/`` as it
finishes, and a run started again skips the saved ones (``--fresh`` redoes them). A saved
record whose shipped model file has changed since (its SHA-256) keeps its bar and has the
shipped model scored again. The
documented report: ``--output docs``, written only when named; the default output is
``./nn_smo_results_v2_output``.
"""
from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

import torch

from nn_smo_ros.cli.common import run_main
from nn_smo_ros.config import Config, load_config
from nn_smo_ros.core.metrics import Headline
from nn_smo_ros.core.model_file import (RICCATI_FORMAT, check_model, load_model,
                                        riccati_gain_from_model, sha256_of)

from experiments.bar_v2 import (HIGH_GAIN_THETAS, KALMAN_P0, KALMAN_Q, KALMAN_R,
                                TUNINGS, best_baseline, candidates, run_variant, score_ours,
                                verdict)
from experiments.conditions_v2 import (CONFIGS, MANIFEST, QUICK, REPO, SEED, TEST_SETS,
                                       TRUTH_SUBSTEPS, VARIANTS, VARIANT_BY_NAME, Sizes,
                                       config_path, make_conditions, output_spread,
                                       read_manifest)

BEGIN, END = "<!-- v2 headline: begin -->", "<!-- v2 headline: end -->"
MANIFEST_NAME = f"experiments/{MANIFEST.name}"


def record_path(records: Path, config: str, variant: str) -> Path:
    """Return where one configuration × variant's record is saved, in folder ``records``."""
    return records / f"{config}__{variant}.json"


def shipped_path(cfg: Config) -> Path:
    """Return the configuration's shipped model file, ``models/<observer.model>``."""
    return REPO / "models" / cfg.observer.model


def shipped_model(cfg: Config) -> torch.nn.Module:
    """
    Load the configuration's shipped model, checked against its plant, as it is run.

    A learned Riccati gain's file is returned as its :class:`RiccatiGain` (its constants).
    """
    net, metadata = load_model(shipped_path(cfg), cfg.observer.model_sha256)
    check_model(metadata, cfg.plant, cfg.dt, cfg.observer.integrator)
    if metadata["format"] == RICCATI_FORMAT:
        net = riccati_gain_from_model(net, metadata)
    return net


def saved_records(configs: List[str], variants: List[str], sizes: Sizes, records_dir: Path
                  ) -> Tuple[Dict[str, Dict[str, Dict[str, Any]]], List[str]]:
    """
    Read the saved records of every configuration whose variants are all there.

    Returns the records and the configuration × variant pairs still missing.
    """
    records, missing = {}, []
    for name in configs:
        found = {}
        for variant in variants:
            path = record_path(records_dir, name, variant)
            record = json.loads(path.read_text()) if path.is_file() else None
            if record is None or record.get("sizes") != sizes.__dict__:
                missing.append(f"{name} / {variant}")
            else:
                found[variant] = record
        if len(found) == len(variants):
            records[name] = found
    return records, missing


def run_all(configs: List[str], variants: List[str], sizes: Sizes, records_dir: Path,
            fresh: bool, device: str, shard: Tuple[int, int] = (0, 1)
            ) -> Dict[str, Dict[str, Dict[str, Any]]]:
    """
    Run (or read back) every configuration × variant; return the records.

    With ``shard`` ``(i, N)`` this process runs only the tasks (configuration × variant, in
    order) whose index is ``i`` modulo ``N``, and returns nothing: N processes share a run.
    """
    records: Dict[str, Dict[str, Dict[str, Any]]] = {}
    index = 0
    for name in configs:
        cfg = load_config(config_path(name))
        paths = {v: record_path(records_dir, name, v) for v in variants}
        mine = {v for k, v in enumerate(variants, start=index) if k % shard[1] == shard[0]}
        index += len(variants)
        saved = {v: json.loads(p.read_text()) for v, p in paths.items()
                 if v in mine and not fresh and p.is_file()}
        saved = {v: r for v, r in saved.items() if r.get("sizes") == sizes.__dict__}
        sha = sha256_of(shipped_path(cfg))
        # Saved, and scored this very model file: nothing to do.
        todo = [v for v in paths if v in mine and not (
            v in saved and saved[v].get("ours", {}).get("model_sha256") == sha)]
        records[name] = {}
        if todo:
            net = shipped_model(cfg)
            nominal = make_conditions(name, VARIANTS[0], sizes, cfg=cfg)
            spread = output_spread(nominal.sets["in_domain"])
        for variant in todo:
            record = saved.get(variant)
            started = time.perf_counter()
            conditions = nominal if variant == VARIANTS[0].name else make_conditions(
                name, VARIANT_BY_NAME[variant], sizes, spread, cfg)
            print(f"{name} / {variant}: conditions in {time.perf_counter() - started:.0f} s,"
                  f" noise σ {conditions.noise_std}", flush=True)
            if record is None:
                record = run_variant(cfg, conditions, net, device=device, model_sha256=sha,
                                     progress=lambda line: print(line, flush=True))
                record["sizes"] = sizes.__dict__
            else:
                # The bar is saved; only the shipped model changed: score it again alone.
                if record["hashes"] != conditions.hashes():
                    raise ValueError(f"{paths[variant]}: its test sets' hashes differ from the "
                                     "conditions made now; run it again with --fresh")
                record["ours"] = score_ours(cfg, conditions, net, sha)
                print(f"{name} / {variant}: the shipped model scored again "
                      f"({cfg.observer.model})", flush=True)
            paths[variant].parent.mkdir(parents=True, exist_ok=True)
            paths[variant].write_text(json.dumps(record, default=float) + "\n")
            print(f"{name} / {variant}: {record['seconds']:.0f} s", flush=True)
        if shard[1] == 1:
            for variant, path in paths.items():
                records[name][variant] = json.loads(path.read_text())
    return records


# ---- the report -----------------------------------------------------------------------
def cell(h: Dict[str, Any]) -> str:
    """Return a Headline dict as "RMSE · median settling · diverged"."""
    settle = h["convergence_time_s"]
    return (f"{h['rmse_after_transient']:.2e} · "
            f"{'never' if not math.isfinite(settle) else f'{settle:.2f} s'} · "
            f"{h['diverged']}")


def bar_cell(record: Dict[str, Any], tuning: str, set_name: str) -> str:
    """Return one bar as "RMSE (whose) · settling (whose) · diverged"."""
    bar = best_baseline(record, tuning, set_name)
    settle = 'never' if not math.isfinite(bar.settling) else f"{bar.settling:.2f} s"
    return (f"{bar.rmse:.2e} ({bar.rmse_method}) · {settle} ({bar.settling_method}) · "
            f"{bar.diverged}")


def _dt(record: Dict[str, Any]) -> float:
    return load_config(config_path(record["config"])).dt


def counts(records: Dict[str, Dict[str, Dict[str, Any]]], variants: List[str]
           ) -> Dict[str, Dict[str, Dict[str, int]]]:
    """
    Return per variant and bar how many configurations ours won, tied and lost.

    ``rmse_lower`` counts those where ours has the lower RMSE in and out of the box,
    whatever the settling times say (under a mismatch nobody may settle).
    """
    table: Dict[str, Dict[str, Dict[str, int]]] = {}
    for variant in variants:
        table[variant] = {}
        for tuning in TUNINGS:
            tally = {"won": 0, "tied": 0, "lost": 0, "rmse_lower": 0}
            for by_variant in records.values():
                record = by_variant[variant]
                outcome, detail = verdict(record, tuning, _dt(record))
                tally[outcome] += 1
                tally["rmse_lower"] += all(d["rmse"] > 0 for d in detail.values())
            table[variant][tuning] = tally
    return table


def _not_run(missing: List[str]) -> List[str]:
    if not missing:
        return []
    configs = sorted({m.split(" / ")[0] for m in missing})
    return [f"**Not run yet** ({len(missing)} configuration × variant records; the run "
            f"resumes where it stopped): {', '.join(configs)}. The counts below are of the "
            f"configurations that have every variant.", ""]


def headline_block(records, variants: List[str], sizes: Sizes, quick: bool,
                   link: str, missing: Sequence[str] = ()) -> str:
    """Return the block that opens ``results.md``: the verdict counts and the headline."""
    tally = counts(records, variants)
    total = len(records)
    lines = [BEGIN, "# Results", "",
             "## v2: the shipped models against the honest bar (issue 16)", "",
             "Built by `python -m experiments.results_v2 --output docs`"
             + (" **in quick mode: tiny sets, not results**" if quick else "")
             + f"; every cell, the protocol and the tuned parameters: [{link}]({link}).", "",
             f"![ours' RMSE over the best baseline's]({Path(link).parent.as_posix()}/"
             "rmse_ratio.png)", "",
             *_not_run(list(missing)),
             f"Won: lower RMSE after the transient **and** faster median settling than the "
             f"bar (each metric's best baseline on that test set), in and out of the training "
             f"box, never diverging; tied: nothing worse and something level (RMSE within "
             f"5 % or both below 1e−8, settling within a sample). Of {total} configurations:",
             "", "| variant | vs oracle-tuned: won / tied / lost (lower RMSE) | "
                 "vs state-free-tuned: won / tied / lost (lower RMSE) |", "|---|---|---|"]
    for variant in variants:
        cells = [f"{tally[variant][t]['won']} / {tally[variant][t]['tied']} / "
                 f"{tally[variant][t]['lost']} ({tally[variant][t]['rmse_lower']})"
                 for t in TUNINGS]
        lines.append(f"| {variant} | {cells[0]} | {cells[1]} |")
    lines += ["", "(lower RMSE): the configurations where ours has the lower RMSE after the "
                  "transient in and out of the box, whatever the settling times."]
    lines += ["", "In the training box: RMSE after the transient · median settling · "
                  "diverged runs (of the set), ours against the best baseline of each "
                  "tuning (which one in brackets).", "",
              "| system | variant | ours | best oracle-tuned | best state-free-tuned | "
              "verdict (oracle / state-free) |", "|---|---|---|---|---|---|"]
    for name, by_variant in records.items():
        for variant in variants:
            record = by_variant[variant]
            verdicts = " / ".join(verdict(record, t, _dt(record))[0] for t in TUNINGS)
            lines.append(f"| {name} | {variant} | {cell(record['ours']['sets']['in_domain'])}"
                         f" | {bar_cell(record, 'oracle', 'in_domain')} | "
                         f"{bar_cell(record, 'state_free', 'in_domain')} | {verdicts} |")
    lines += ["", END]
    return "\n".join(lines)


def manifest_check(records, quick: bool) -> str:
    """Say whether every record's conditions are the pinned ones (a quick run's never are)."""
    if quick:
        return "Quick mode: the conditions are not the pinned ones."
    pinned = read_manifest()["configs"]
    differ = [f"{name} {variant}" for name, by_variant in records.items()
              for variant, record in by_variant.items()
              if pinned.get(name, {}).get(variant, {}).get("hashes") != record["hashes"]]
    total = sum(len(v) for v in records.values())
    if differ:
        return (f"**{len(differ)} of {total} records were run on conditions other than the "
                f"pinned ones**: {', '.join(differ)}.")
    return f"The conditions of all {total} records have the hashes pinned in `{MANIFEST_NAME}`."


def _headline_cell(h: Dict[str, Any]) -> str:
    h = Headline(**h)
    return f"{h.rmse_after_transient:.3e} · {h.convergence_time_s:.2f} · {h.diverged}"


def _params_cell(params: Dict[str, Any]) -> str:
    return ", ".join(f"{k} = {v:.3g}" if isinstance(v, float) else
                     f"{k} = [{', '.join(f'{g:.3g}' for g in v)}]" for k, v in params.items())


def config_tables(by_variant: Dict[str, Dict[str, Any]]) -> List[str]:
    """
    Return one configuration's two tables: every method's results, and its tuned parameters.

    The results: a row per variant and test set, a column per method and tuning (every one
    any variant has, "—" where a variant has not), each cell "RMSE after the transient ·
    median settling (s) · diverged runs", ours first. The parameters: a row per variant
    (the tuning does not depend on the test set).
    """
    columns = list(dict.fromkeys((method, tuning) for record in by_variant.values()
                                 for method, tunings in record["methods"].items()
                                 for tuning in tunings))
    heads = [f"{method} ({'O' if tuning == 'oracle' else 'S'})" for method, tuning in columns]
    modes = sorted({str(r["ours"].get("mode", "?")) for r in by_variant.values()})

    def entry(record, method, tuning):
        return record["methods"].get(method, {}).get(tuning)

    # A filter mode publishes x̂(k|k) as well: its own column, beside the bar's x̂(k|k−1).
    filtered = any("sets_filtered" in r["ours"] for r in by_variant.values())
    ours_heads = "**ours** | ours, filtered" if filtered else "**ours**"
    lines = [f"Ours: the shipped model, run in mode {', '.join(f'`{m}`' for m in modes)}. "
             "RMSE after the transient · median settling (s) · diverged runs; (O) tuned on "
             "the true states (oracle), (S) on the measurements only (state-free)."
             + (" *ours* is the estimate x̂(k|k−1) at each stamp, the information set of "
                "every baseline, on which the verdicts rest; *ours, filtered* is the "
                "x̂(k|k) the node publishes." if filtered else ""), "",
             f"| variant | set | {ours_heads} | {' | '.join(heads)} |",
             "|---|---|---|" + "---|" * (len(columns) + filtered)]
    for variant, record in by_variant.items():
        for set_name in TEST_SETS:
            ours = [record["ours"]["sets"]] + (
                [record["ours"].get("sets_filtered")] if filtered else [])
            cells = [_headline_cell(sets[set_name]) if sets else "—" for sets in ours] + [
                _headline_cell(e["sets"][set_name]) if (e := entry(record, m, t)) else "—"
                for m, t in columns]
            lines.append(f"| {variant} | {set_name} | {' | '.join(cells)} |")
    lines += ["", "Tuned parameters:", "", f"| variant | {' | '.join(heads)} |",
              "|---|" + "---|" * len(columns)]
    for variant, record in by_variant.items():
        cells = [_params_cell(e["params"]) if (e := entry(record, m, t)) else "—"
                 for m, t in columns]
        lines.append(f"| {variant} | {' | '.join(cells)} |")
    return lines


def full_report(records, variants: List[str], sizes: Sizes, quick: bool, wall: float,
                missing: Sequence[str] = ()) -> str:
    """Return ``results_v2.md``: the protocol, the verdict counts, every set and method."""
    grid = len(KALMAN_Q) * len(KALMAN_R) * len(KALMAN_P0)
    gains = len(candidates(load_config(config_path(next(iter(records)))), "constant_gain"))
    lines = ["# v2: the shipped models against the honest bar", "",
             "Built by `python -m experiments.results_v2 --output docs`"
             + (" (quick mode: tiny sets, not results)" if quick else "") + ".", "",
             "## Protocol", "",
             f"- **Conditions** (`experiments/conditions_v2.py`, seed {SEED}, hashes pinned in "
             f"`experiments/conditions_v2.json`): per configuration, {sizes.test} in-domain and "
             f"{sizes.test} out-of-domain conditions and the named one; the truth integrated "
             f"by RK4 in {TRUTH_SUBSTEPS} sub-steps per sample. Variants: "
             + ", ".join(f"`{v}`" for v in variants) + ". Noise: a fraction of each output's "
             "spread over the nominal in-domain trajectories (absolute σ per configuration "
             "below). Mismatch: every coefficient of the truth (not g) scaled by 1.1 or 0.9; "
             "every observer keeps the nominal model.",
             f"- **Baselines** (`experiments/bar_v2.py`), on the RK4 model with the "
             f"observer's saturation box: EKF and UKF over a {grid}-candidate log grid (q "
             f"{KALMAN_Q[0]:g}…{KALMAN_Q[-1]:g}, r {KALMAN_R[0]:g}…{KALMAN_R[-1]:g}, "
             f"P0 {'/'.join(f'{p:g}' for p in KALMAN_P0)}), the high-gain observer over "
             f"{len(HIGH_GAIN_THETAS)} θ ({HIGH_GAIN_THETAS[0]:g}…{HIGH_GAIN_THETAS[-1]:g}), the "
             f"constant-gain observer over {gains} seeded random gains."
             " Each tuned for every variant, twice: **oracle** (true-state "
             f"RMSE after the transient on {sizes.tuning} separate tuning conditions) and "
             f"**state-free** (the output prediction RMSE a tenth of the transient ahead, on "
             f"the first {sizes.tuning} of the learned observer's own training conditions, "
             "measurements only; after the transient where the training record is long "
             "enough, else over the whole record: the harmonic oscillator and the Rössler "
             "system).",
             "- **Ours**: the shipped model of each configuration (`models/`: the learned "
             "Riccati gain, or the configuration's gain network where it runs one), run as "
             "its configuration runs it (its mode and integrator), trained on measurements "
             "of the nominal plant (see `docs/models.md` for their output noise).",
             "- Estimates are the one-step predictions x̂(k|k−1) for every method, the "
             "verdicts' information set; a filter mode's published x̂(k|k) is shown beside "
             "(*ours, filtered*).", "",
             manifest_check(records, quick), "", *_not_run(list(missing)),
             "![ours' RMSE over the best baseline's](rmse_ratio.png)", ""]
    tally = counts(records, variants)
    lines += ["## Verdict counts", "", "| variant | bar | won | tied | lost | lower RMSE |",
              "|---|---|---|---|---|---|"]
    for variant in variants:
        for tuning in TUNINGS:
            t = tally[variant][tuning]
            lines.append(f"| {variant} | {tuning} | {t['won']} | {t['tied']} | {t['lost']} | "
                         f"{t['rmse_lower']} |")
    for name, by_variant in records.items():
        lines += ["", f"## {name}", ""]
        sigmas = [f"{v}: {r['noise_std']}" for v, r in by_variant.items() if any(r["noise_std"])]
        mismatches = [f"{v}: {r['perturbed']}" for v, r in by_variant.items() if r["perturbed"]]
        if sigmas:
            lines += ["Output noise σ (absolute): " + "; ".join(sigmas) + ".", ""]
        if mismatches:
            lines += ["The truth's coefficients: " + "; ".join(mismatches) + ".", ""]
        lines += config_tables(by_variant)
    lines += ["", f"Machine: {platform.platform()}, torch {torch.__version__}, "
              f"one torch thread per process; "
              f"{sum(r['seconds'] for v in records.values() for r in v.values()) / 60:.0f} "
              f"min of compute summed over the records (this invocation {wall:.0f} s)."]
    return "\n".join(lines) + "\n"


def existing_headline(results_md: Path) -> str:
    """Return the v2 headline block at the top of ``results_md``, or ''."""
    old = results_md.read_text() if results_md.is_file() else ""
    if BEGIN in old and END in old:
        return old[old.index(BEGIN):old.index(END) + len(END)]
    return ""


def ratio_figure(records, variants: List[str], path: Path) -> Path:
    """Draw ours' RMSE after the transient over each bar's, in the box, per cell."""
    import numpy as np

    from nn_smo_ros.plotting import plot_ratio_grid
    names = list(records)
    grids = {}
    for tuning in TUNINGS:
        grid = np.full((len(names), len(variants)), np.nan)
        for i, name in enumerate(names):
            for j, variant in enumerate(variants):
                record = records[name][variant]
                ours = record["ours"]["sets"]["in_domain"]
                bar = best_baseline(record, tuning, "in_domain")
                if not ours["diverged"] and bar.rmse > 0:
                    grid[i, j] = ours["rmse_after_transient"] / bar.rmse
        grids[f"ours / best {tuning.replace('_', '-')}-tuned baseline"] = grid
    return plot_ratio_grid(grids, names, variants, path,
                           title="RMSE after the transient, in the training box "
                                 "(below 1: ours is better)")


def splice_headline(results_md: Path, block: str) -> None:
    """Put ``block`` at the top of ``results_md``, replacing an older block, keeping the rest."""
    old = results_md.read_text() if results_md.is_file() else ""
    previous = existing_headline(results_md)
    rest = old[old.index(previous) + len(previous):].lstrip("\n") if previous else old
    results_md.write_text(block + "\n\n" + rest)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m experiments.results_v2",
                                     description=__doc__.strip().splitlines()[0])
    parser.add_argument("--configs", nargs="+", default=list(CONFIGS), choices=CONFIGS)
    parser.add_argument("--variants", nargs="+", default=[v.name for v in VARIANTS],
                        choices=[v.name for v in VARIANTS])
    parser.add_argument("--quick", action="store_true",
                        help="tiny sets and short runs: checks the pipeline, not the method")
    parser.add_argument("--fresh", action="store_true", help="redo the saved records too")
    parser.add_argument("--records", type=Path, default=None,
                        help="folder of the per-record JSON files (default <output>/v2/records;"
                             " they are the run's state, not a document: docs/v2/records is "
                             "ignored by git)")
    parser.add_argument("--report-only", action="store_true",
                        help="run nothing: write the report from the saved records of the "
                             "configurations that have them all, naming the rest")
    parser.add_argument("--shard", default="0/1", metavar="I/N",
                        help="run only every N-th task from the I-th (0-based) and write no "
                             "report: N processes share a run; then one run without --shard "
                             "reads their records and writes the report")
    parser.add_argument("--device", default="cpu",
                        help="torch device of the tuning rollouts (cpu, or cuda where there "
                             "is one)")
    parser.add_argument("--output", type=Path, default=Path("nn_smo_results_v2_output"),
                        help="folder of v2/ and results.md (default "
                             "./nn_smo_results_v2_output; docs only if named)")
    return parser


def check_device(parser: argparse.ArgumentParser, device: str) -> None:
    """End with a usage error unless ``device`` is cpu, or cuda where there is a CUDA GPU."""
    if device != "cpu" and not (device.startswith("cuda") and torch.cuda.is_available()):
        parser.error(f"--device {device}: expected cpu, or cuda on a machine with a "
                     f"CUDA GPU (torch.cuda.is_available() is {torch.cuda.is_available()})")


def main_body(argv: Optional[List[str]] = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    check_device(parser, args.device)
    try:
        shard = tuple(int(v) for v in args.shard.split("/"))
        if len(shard) != 2 or not 0 <= shard[0] < shard[1]:
            raise ValueError
    except ValueError:
        parser.error(f"--shard {args.shard}: expected I/N with 0 <= I < N, e.g. 0/2")
    sizes = QUICK if args.quick else Sizes()
    started = time.perf_counter()
    missing: List[str] = []
    saved = args.records or args.output / "v2" / "records"
    if args.report_only:
        records, missing = saved_records(args.configs, args.variants, sizes, saved)
        if not records:
            parser.error(f"--report-only: no configuration has all its records under {saved}")
    else:
        records = run_all(args.configs, args.variants, sizes, saved, args.fresh,
                          args.device, shard)
    wall = time.perf_counter() - started
    if shard[1] > 1:
        print(f"shard {args.shard} done ({wall:.0f} s)")
        return 0
    folder = args.output / "v2"
    folder.mkdir(parents=True, exist_ok=True)
    report = folder / "results_v2.md"
    ratio_figure(records, args.variants, folder / "rmse_ratio.png")
    report.write_text(full_report(records, args.variants, sizes, args.quick, wall, missing))
    splice_headline(args.output / "results.md",
                    headline_block(records, args.variants, sizes, args.quick,
                                   "v2/results_v2.md", missing))
    tally = counts(records, args.variants)
    for variant in args.variants:
        print(f"{variant}: " + "; ".join(
            f"vs {t}: won {tally[variant][t]['won']}, tied {tally[variant][t]['tied']}, "
            f"lost {tally[variant][t]['lost']}" for t in TUNINGS))
    print(f"report {report}, headline at the top of {args.output / 'results.md'} "
          f"({wall:.0f} s)")
    return 0


def main(argv: Optional[List[str]] = None) -> int:
    """Console entry point."""
    return run_main(main_body, argv)


if __name__ == "__main__":
    sys.exit(main())
