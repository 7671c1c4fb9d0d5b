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
``python -m experiments.reproduce``: regenerate the whole reproduction of the paper (issue 5).

For every variant of :data:`experiments.reproduction.VARIANTS` (or those named with
``--systems``): train its gain network if it is not shipped (or with ``--retrain``), run
the comparison protocol against the tuned baselines, measure the paper's method under the
readings of its protocol the paper leaves open, and write ``<output>/results.md`` with
the per-system reports and figures under ``<output>/results/``.

    # everything, into docs/ (shipped models reused)
    python -m experiments.reproduce --output docs
    # and retrain them there
    python -m experiments.reproduce --output docs --retrain --models models/paper
    # the whole pipeline on tiny budgets (CI)
    python -m experiments.reproduce --quick --output /tmp/r
    # redraw the figures of the saved comparisons, tuning nothing again
    python -m experiments.reproduce --output docs --figures-only

Nothing is written under ``docs/`` or ``models/`` unless named: the default output is
``./nn_smo_reproduce_output``, and models trained without ``--models`` (``--retrain``, or
one not shipped) go to ``<output>/models``. Quick mode's models go to ``<output>/models``.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import List, Optional

from nn_smo_ros.cli.common import command_line, run_main
from nn_smo_ros.config import ConfigError
from nn_smo_ros.evaluation import BUDGET

from experiments.reproduction import (PAPER_MODELS, PRESETS, VARIANTS,
                                      load_variant_result, redraw_variant, run_variant,
                                      variant_by_key, write_summary)

#: Where results go unless ``--output`` names a folder (never docs/: see the docstring).
DEFAULT_OUTPUT = "nn_smo_reproduce_output"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m experiments.reproduce",
                                     description=__doc__.strip().splitlines()[0])
    parser.add_argument("--systems", nargs="+", default=[v.key for v in VARIANTS],
                        metavar="KEY", help="variants to run (default: all): "
                        + ", ".join(v.key for v in VARIANTS))
    parser.add_argument("--preset", default="paper", choices=sorted(PRESETS))
    parser.add_argument("--retrain", action="store_true",
                        help="train every gain network again (default: reuse shipped ones)")
    parser.add_argument("--quick", action="store_true",
                        help="tiny budgets: checks the pipeline, not the method")
    parser.add_argument("--trajectories", type=int, default=50, help="conditions per test set")
    parser.add_argument("--validation", type=int, default=20, help="conditions of the tuning set")
    parser.add_argument("--budget", type=int, default=BUDGET, help="candidates per tuned method")
    parser.add_argument("--summary-only", action="store_true",
                        help="run nothing: rebuild results.md from the variants saved under "
                             "<output>/results (and the ablation section, if there is one)")
    parser.add_argument("--figures-only", action="store_true",
                        help="tune nothing: redraw the figures of the variants saved under "
                             "<output>/results (each method run again with its saved "
                             "parameters, refused where its metrics differ from the saved)")
    parser.add_argument("--output", type=Path, default=None,
                        help="folder for results.md and results/ (default "
                             f"./{DEFAULT_OUTPUT}; the documented ones: docs, or docs/fine_truth "
                             "with --preset fine_truth; required with --quick)")
    parser.add_argument("--models", type=Path, default=None,
                        help=f"folder of the paper's models: read from it, and trained into it "
                             f"with --retrain or where one is missing (default: read the "
                             f"shipped {PAPER_MODELS}, train into <output>/models)")
    return parser


def main_body(argv: Optional[List[str]] = None) -> int:
    args = build_parser().parse_args(argv)
    if args.quick and args.output is None:
        # A summary covers every variant saved under its output: tiny-budget results must
        # not join a real run's in the default folder.
        raise ConfigError("--quick needs --output (a folder of its own for tiny-budget results)")
    if args.quick and args.models is not None:
        raise ConfigError("--quick trains its tiny models into <output>/models; --models "
                          "does not apply")
    if args.retrain and args.preset != "paper":
        raise ConfigError(f"--retrain trains the paper's models ({PAPER_MODELS}); use it with "
                          f"--preset paper, not '{args.preset}'")
    variants = [variant_by_key(k) for k in args.systems]
    # docs/ and models/ (the source tree's, from the repository root) only when named.
    output = args.output or Path(DEFAULT_OUTPUT)
    models = output / "models" if args.quick else (args.models or PAPER_MODELS)
    train_dir = None if args.quick or args.models else output / "models"
    start = time.perf_counter()
    if args.figures_only:
        if args.summary_only or args.retrain:
            raise ConfigError("--figures-only redraws saved comparisons: it does not combine "
                              "with --summary-only or --retrain")
        refused = []  # each variant on its own: one refused leaves the others redrawn
        for variant in variants:
            try:
                figures = redraw_variant(variant, models, output / "results", args.preset)
            except ValueError as error:
                refused.append(str(error))
                continue
            print(f"{variant.key}: redrew {len(figures)} figures", file=sys.stderr, flush=True)
        if refused:
            raise ConfigError(f"{len(refused)} of {len(variants)} variants not redrawn: "
                              + "; ".join(refused))
        print(f"redrew {len(variants)} variants ({time.perf_counter() - start:.0f} s)")
        return 0
    fresh = {}
    for variant in ([] if args.summary_only else variants):
        print(f"== {variant.key}: {variant.title}", file=sys.stderr, flush=True)
        fresh[variant.key] = run_variant(
            variant, models, output / "results", args.preset, args.quick,
            args.retrain, not args.quick,
            args.trajectories,
            args.validation, args.budget,
            progress=lambda line: print(f"  {line}", file=sys.stderr, flush=True),
            train_dir=train_dir)
        print(f"   {fresh[variant.key].report} ({fresh[variant.key].wall_time_s:.0f} s)",
              file=sys.stderr, flush=True)
    # The summary covers every variant saved under the output, not only those run now.
    done = [fresh.get(v.key) or load_variant_result(v, output / "results", args.preset, models,
                                                    args.trajectories) for v in VARIANTS]
    done = [d for d in done if d is not None]
    if not done:
        raise ConfigError(f"no variant results under {output / 'results'}")
    command = command_line("python -m experiments.reproduce", argv)
    wall = sum(d.wall_time_s for d in done)
    ablation = output / "ablation" / "ablation.md"
    summary = write_summary(done, output / "results.md", args.preset, args.quick,
                            3 if args.quick else args.trajectories,
                            2 if args.quick else args.validation,
                            2 if args.quick else args.budget,
                            wall, command,
                            ablation.read_text() if ablation.is_file() else "")
    print(f"summary {summary} ({time.perf_counter() - start:.0f} s)")
    return 0


def main(argv: Optional[List[str]] = None) -> int:
    """Console-script entry point."""
    return run_main(main_body, argv)


if __name__ == "__main__":
    sys.exit(main())
