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

r"""
``python -m experiments.ablate``: the ablation ladder against the tuned baselines (issue 6).

For every variant (or those named with ``--systems``) and every rung of
:data:`experiments.ablation.LADDER` (or those named with ``--rungs``): train the rung's gain
network from simulated measurements, score it on the comparison's test sets and on two
validation sets, and keep per system the rung with the best validation score. The
baselines' tuned results come from ``python -m experiments.reproduce --preset fine_truth``
(``--comparison``), run on the same sets. Results are resumable: a rung already scored
under ``--output`` is not run again.

    # the baselines, first
    python -m experiments.reproduce --preset fine_truth --output docs/fine_truth
    # every system and rung
    python -m experiments.ablate --output docs/ablation
    python -m experiments.ablate --output docs/ablation --systems sin_cos_oscillator \
        --rungs paper no_smc

Writes ``<output>/<system>/<rung>.json.gz``, the trained rungs under ``--models`` and
``<output>/ablation.md`` (the section that ``python -m experiments.reproduce`` adds to
``results.md``). The output is ``./nn_smo_ablate_output`` unless named: the documented results
(``docs/ablation``) are written only by ``--output docs/ablation`` (and ``models/`` and
``docs/`` by ``--ship``, which says so).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import List, Optional

from nn_smo_ros.cli.common import command_line, run_main
from nn_smo_ros.config import ConfigError
from nn_smo_ros.results_file import saved_json

from experiments.ablation import (LADDER, ablation_sets, load_records, model_integrators, outcome,
                                  rung_by_key, run_rung, section, ship, tune_model_baselines)
from experiments.reproduction import VARIANTS, variant_by_key, variant_config

#: Variants the ladder runs on by default: one per benchmark configuration at dt = 0.01
#: (the paper-dt Rössler variant reproduces the paper only).
DEFAULT_SYSTEMS = [v.key for v in VARIANTS if v.key != "rossler_paper_dt"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m experiments.ablate",
                                     description=__doc__.strip().splitlines()[0])
    parser.add_argument("--systems", nargs="+", default=DEFAULT_SYSTEMS, metavar="KEY",
                        help="variants (default: " + ", ".join(DEFAULT_SYSTEMS) + ")")
    parser.add_argument("--rungs", nargs="+", default=[r.key for r in LADDER], metavar="RUNG",
                        help="rungs to run (default all): " + ", ".join(r.key for r in LADDER))
    parser.add_argument("--output", type=Path, default=Path("nn_smo_ablate_output"),
                        help="folder of the per-rung JSON and ablation.md (default "
                             "./nn_smo_ablate_output; the documented one: docs/ablation)")
    parser.add_argument("--models", type=Path, default=Path("ablation_models"),
                        help="folder for the trained rungs' model files "
                             "(default ./ablation_models)")
    parser.add_argument("--paper-models", type=Path, default=Path("models/paper"),
                        help="the paper's shipped models (rung 'paper'; default models/paper)")
    parser.add_argument("--comparison", type=Path, default=Path("docs/fine_truth/results"),
                        help="per-system JSON of the fine-truth reproduction (the baselines)")
    parser.add_argument("--trajectories", type=int, default=50, help="conditions per test set")
    parser.add_argument("--validation", type=int, default=20,
                        help="conditions per validation set (in and out of the box)")
    parser.add_argument("--ship", action="store_true",
                        help="copy each system's kept rung to models/gain_network/ and "
                             "document its accuracy beside it, <model>_eval.json (its "
                             "configuration file must carry the rung's settings, but for the "
                             "mode, SMC gains and integrator, which its model file carries)")
    parser.add_argument("--report-only", action="store_true",
                        help="run nothing: write ablation.md from the scored rungs")
    parser.add_argument("--rescore", action="store_true",
                        help="train nothing: score every rung's saved model again and tune "
                             "the model baselines again, on the test sets as they are drawn "
                             "now (after a change of the protocol); rungs never scored are "
                             "left out")
    return parser


def main_body(argv: Optional[List[str]] = None) -> int:
    args = build_parser().parse_args(argv)
    variants = [variant_by_key(k) for k in args.systems]
    rungs = [rung_by_key(k).key for k in args.rungs]
    start = time.perf_counter()
    say = lambda line: print(f"  {line}", file=sys.stderr, flush=True)  # noqa: E731
    outcomes = []
    for variant in variants:
        comparison = saved_json(args.comparison, variant.key)
        if not comparison.is_file():
            raise ConfigError(f"no baseline results for '{variant.key}' at {comparison}; run "
                              "python -m experiments.reproduce --preset fine_truth --output "
                              f"{args.comparison.parent} first")
        base = variant_config(variant, "fine_truth")
        if not args.report_only:
            print(f"== {variant.key}: {variant.title}", file=sys.stderr, flush=True)
            sets = ablation_sets(base, args.trajectories, args.validation)
            chosen = rungs
            if args.rescore:
                saved = load_records(args.output, variant)
                chosen = [k for k in rungs if k in {r["rung"] for r in saved}]
                for integrator in model_integrators(saved):
                    tune_model_baselines(variant, base, sets, integrator, args.output, say,
                                         again=True)
            for key in chosen:
                run_rung(variant, key, sets, base, args.models, args.paper_models, args.output,
                         say, rescore=args.rescore)
        records = load_records(args.output, variant)
        if records:
            outcomes.append(outcome(variant, records, comparison, args.output))
            if args.ship:
                target = ship(variant, outcomes[-1].chosen, Path("models") / "gain_network")
                say(f"{variant.key}: shipped rung '{outcomes[-1].chosen['rung']}' as {target}")
    command = command_line("python -m experiments.ablate", argv)
    # The goal check with the saturation box, where benchmarks/peaking.py has measured it.
    peaking_json = Path("docs/benchmarks/peaking.json")
    peaking = json.loads(peaking_json.read_text()) if peaking_json.is_file() else None
    lines = section(outcomes, Path(os.path.relpath(args.comparison.parent, "docs")).as_posix(),
                    command, peaking)
    args.output.mkdir(parents=True, exist_ok=True)
    (args.output / "ablation.md").write_text("\n".join(lines) + "\n")
    print(f"{args.output / 'ablation.md'} ({time.perf_counter() - start:.0f} s)")
    return 0


def main(argv: Optional[List[str]] = None) -> int:
    """Console-script entry point."""
    return run_main(main_body, argv)


if __name__ == "__main__":
    sys.exit(main())
