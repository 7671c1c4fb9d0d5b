"""``nn_smo_compare``: the learned observer against tuned classical observers on one system.

Builds the shared test sets (in domain, out of domain, the named condition), tunes every
baseline on a separate validation set, scores all methods on the same data and writes a
markdown report, the metrics as JSON and the error-over-time figures (see
:mod:`nn_smo_ros.comparison` for the protocol).
"""
from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path
from typing import List, Optional

import torch

from ..comparison import BUDGET, METHODS, compare, describe_params, make_test_sets, results_table
from ..config import resolve_share_file
from ..core.model_file import check_model, load_model
from ..plotting import plot_method_errors
from .common import add_config_arguments, config_from_args, run_main


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="nn_smo_compare", description=__doc__.splitlines()[0])
    add_config_arguments(parser)
    parser.add_argument("--model", default=None,
                        help="gain-network model (default: observer.model of the configuration)")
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
    parser.add_argument("--output", type=Path, default=Path("docs/results"),
                        help="folder for <system>.md, <system>.json and the figures")
    return parser


def main_body(argv: Optional[List[str]] = None) -> int:
    args = build_parser().parse_args(argv)
    cfg = config_from_args(args)
    if args.quick:
        args.trajectories, args.validation, args.budget = 4, 3, 3
    horizon = args.horizon or cfg["evaluation.horizon"]
    gain_network = None
    model_name = args.model or cfg["observer.model"]
    if model_name:
        path = resolve_share_file(model_name, "models")
        gain_network, metadata = load_model(path, cfg["observer.model_sha256"])
        check_model(metadata, cfg.plant, cfg["simulation.dt"], cfg["observer.integrator"])
    torch.set_num_threads(1)
    start = time.perf_counter()
    sets = make_test_sets(cfg, args.trajectories, cfg["evaluation.seed"], horizon,
                          validation_count=args.validation)
    results = compare(cfg, gain_network, sets, args.methods, args.budget,
                      progress=lambda line: print(f"  {line}", file=sys.stderr, flush=True))
    wall = time.perf_counter() - start
    plant = cfg.plant
    stem = (Path(cfg.source).stem if cfg.source.endswith(".yaml") else plant.name) + (
        f"_{args.tag}" if args.tag else "")
    out = args.output
    out.mkdir(parents=True, exist_ok=True)
    t = sets["in_domain"].trajectories.t.numpy()
    figures = {}
    for set_name in ("in_domain", "out_of_domain", "named"):
        figures[set_name] = plot_method_errors(
            t, {m: r.errors[set_name] for m, r in results.items()},
            out / f"{stem}_errors_{set_name}.png",
            title=f"{plant.name} (y = {', '.join(plant.output_names)}): {set_name.replace('_', ' ')}")
    lines = [f"# {plant.name}, y = {', '.join(plant.output_names)} ({cfg.source})", "",
             f"{args.trajectories} conditions per test set, {horizon:g} s each at dt = "
             f"{cfg['simulation.dt']:g} s ({cfg['observer.integrator']}); measurement noise std "
             f"{cfg['simulation.measurement_noise_std']:g}, process noise "
             f"{cfg['simulation.process_noise_std']:g}; the plant (the truth) integrated with "
             f"{cfg['simulation.integrator']} in {cfg['simulation.substeps']} step(s) per "
             f"sample. Baselines tuned on {args.validation} "
             f"validation conditions, {args.budget} candidates each. After-transient window: "
             f"t >= {cfg['evaluation.transient']:g} s; convergence: error norm below "
             f"{cfg['evaluation.threshold']:g} from then on. Model: {model_name or 'none'}."
             + (" **Quick mode: tiny sets, not results.**" if args.quick else ""), ""]
    for set_name in ("in_domain", "out_of_domain", "named"):
        lines += [f"## {set_name.replace('_', ' ')}", "", results_table(results, set_name), "",
                  f"![errors]({figures[set_name].name})", ""]
    lines += ["## Tuned parameters", "", "| method | parameters | validation RMSE after transient |",
              "|---|---|---|"]
    lines += [f"| {m} | {describe_params(r.params)} | {r.validation_score:.3e} |"
              for m, r in results.items()]
    lines += ["", f"Machine: {platform.platform()}, torch {torch.__version__}; wall time "
              f"{wall:.0f} s."]
    report = out / f"{stem}.md"
    report.write_text("\n".join(lines) + "\n")
    data = {m: {"params": r.params, "validation_score": r.validation_score,
                "metrics": r.metrics} for m, r in results.items()}
    (out / f"{stem}.json").write_text(json.dumps(data, indent=2, default=float))
    print(f"report {report} ({wall:.0f} s)")
    print(results_table(results, "in_domain"))
    return 0


def main(argv: Optional[List[str]] = None) -> int:
    """Console-script entry point."""
    return run_main(main_body, argv)


if __name__ == "__main__":
    sys.exit(main())
