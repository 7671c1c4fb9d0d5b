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
``python -m experiments.compare``: the learned observer against tuned classical observers.

On one system: builds the shared test sets (in domain, out of domain, the named condition),
tunes every baseline on a separate validation set, scores all methods on the same data and
writes a markdown report, the metrics as JSON and the error-over-time figures (see
:mod:`nn_smo_ros.evaluation` for the protocol), into ``--output`` (default
``./nn_smo_compare_output``; the documented reports: ``--output docs/results``, which this
tool writes only when named: run from the repository root, the old default rewrote them).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import List, Optional

from nn_smo_ros.cli.common import add_config_arguments, config_from_args, run_main
from nn_smo_ros.config import resolve_share_file
from nn_smo_ros.core.model_file import RICCATI_FORMAT, check_model, load_model
from nn_smo_ros.evaluation import BUDGET, METHODS
from nn_smo_ros.experiment import run_as_trained

from experiments.comparison import results_table, write_comparison


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m experiments.compare",
                                     description=__doc__.strip().splitlines()[0])
    add_config_arguments(parser)
    parser.add_argument("--model", default=None,
                        help="gain-network model (default: the configuration's, "
                             "gain_network/<name> where observer.model is a Riccati gain)")
    parser.add_argument("--trajectories", type=int, default=50,
                        help="conditions per test set (default 50)")
    parser.add_argument("--validation", type=int, default=20,
                        help="conditions of the tuning set (default 20)")
    parser.add_argument("--budget", type=int, default=BUDGET,
                        help=f"candidates tried per tunable method (default {BUDGET})")
    parser.add_argument("--horizon", type=float, default=None,
                        help="seconds per run (default evaluation.horizon)")
    parser.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS)
    parser.add_argument("--quick", action="store_true",
                        help="tiny sets and budget: checks the pipeline, not the method")
    parser.add_argument("--tag", default="", help="suffix of the report's file names")
    parser.add_argument("--output", type=Path, default=Path("nn_smo_compare_output"),
                        help="folder for <system>.md, <system>.json.gz and the figures "
                             "(default ./nn_smo_compare_output; docs/results only if named)")
    return parser


def main_body(argv: Optional[List[str]] = None) -> int:
    args = build_parser().parse_args(argv)
    cfg = config_from_args(args)
    if args.quick:
        args.trajectories, args.validation, args.budget = 4, 3, 3
    gain_network = None
    model_name = args.model or cfg.observer.model
    if model_name:
        path = resolve_share_file(model_name, "models")
        gain_network, metadata = load_model(path, cfg.observer.model_sha256)
        if metadata["format"] == RICCATI_FORMAT:
            # The comparison is of the paper's method: the configuration's gain network,
            # run as it was trained.
            model_name = f"gain_network/{Path(model_name).name}"
            gain_network, metadata = load_model(resolve_share_file(model_name, "models"))
            print(f"  comparing the gain network {model_name}, run as it was trained",
                  file=sys.stderr)
        cfg = run_as_trained(cfg, metadata)
        check_model(metadata, cfg.plant, cfg.dt, cfg.observer.integrator)
    stem = (Path(cfg.source).stem if cfg.source.endswith(".yaml") else cfg.plant.name) + (
        f"_{args.tag}" if args.tag else "")
    done = write_comparison(cfg, gain_network, model_name, args.output, stem,
                            args.trajectories, args.validation, args.budget, args.horizon,
                            args.methods, args.quick,
                            progress=lambda line: print(f"  {line}", file=sys.stderr, flush=True))
    print(f"report {done.report} ({done.wall_time_s:.0f} s)")
    print(results_table(done.results, "in_domain"))
    return 0


def main(argv: Optional[List[str]] = None) -> int:
    """Console-script entry point."""
    return run_main(main_body, argv)


if __name__ == "__main__":
    sys.exit(main())
