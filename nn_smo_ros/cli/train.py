"""``nn_smo_train``: train the gain network for a configured plant and save the model file.

Without ``--bag`` the training data are simulated from the configuration (only ``t, u, y``
and the observers' initial states reach the loss).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import List, Optional

from ..experiment import save_trained, train
from ..plotting import plot_loss_curve, save_history_csv
from .common import add_config_arguments, config_from_args, run_main


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="nn_smo_train", description=__doc__.splitlines()[0])
    add_config_arguments(parser)
    parser.add_argument("--output", type=Path, default=None,
                        help="model file to write (default: training.output or models/<plant>.pt)")
    parser.add_argument("--figures", type=Path, default=Path("figures"),
                        help="folder for the loss curve (PNG and CSV); default ./figures")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    return parser


def main_body(argv: Optional[List[str]] = None) -> int:
    args = build_parser().parse_args(argv)
    cfg = config_from_args(args)
    output = args.output or cfg.model_output_path()
    print(f"training the gain network for {cfg.plant!r} from {cfg.source}", file=sys.stderr)
    model = train(cfg, progress=not args.quiet)
    path = save_trained(model, output)
    stem = path.stem
    curve = plot_loss_curve(model.result.history, args.figures / f"{stem}_loss.png",
                            title=f"training loss: {cfg.plant.name}")
    save_history_csv(model.result.history, args.figures / f"{stem}_loss.csv")
    print(f"model written to {path}\n  best loss {model.result.best_loss:.4e}, "
          f"training wall time {model.result.wall_time_s:.1f} s\n  loss curve {curve}")
    return 0


def main(argv: Optional[List[str]] = None) -> int:
    """Console-script entry point."""
    return run_main(main_body, argv)


if __name__ == "__main__":
    sys.exit(main())
