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
``nn_smo_train``: train the gain network for a configured plant and save the model file.

Without ``--bag`` the training data are simulated from the configuration; with ``--bag``
they are the measured output and input recorded in one or more rosbag2 MCAP bags. Either
way only ``t, u, y`` and the observers' initial states reach the loss. A bag's true-state
topic, if present, gives an evaluation report and figure after training.

``training.design: riccati`` (the default, and the shipped configurations') trains the
learned Riccati gain (issue 17): the model's coefficients calibrated from the
measurements, Q, R, P0 and the SMC term tuned on it, the calibration kept only where the
validation measurements resolve it; the file runs with ``observer.mode: riccati``.
``--set training.design=gain_network`` trains the paper's gain network instead.

The model goes where ``--output`` (or ``training.output``) says, replacing a file there;
by default to ``./<observer.model file name>`` in the working directory, which is never
overwritten without ``--force``. Nothing is written under ``models/`` unless named: run in
a checkout, the old default (``models/<observer.model>``) replaced a shipped model.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import List, Optional

from ..config import ConfigError
from ..experiment import headline, run_as_trained, save_trained, train
from ..plotting import plot_estimates, plot_loss_curve, save_history_csv
from .common import (add_bag_topic_arguments, add_config_arguments, bag_topics, config_from_args,
                     format_headline, run_main)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="nn_smo_train",
                                     description=__doc__.strip().splitlines()[0])
    add_config_arguments(parser)
    parser.add_argument("--output", type=Path, default=None,
                        help="model file to write, replacing one there (default: "
                             "training.output, else ./<observer.model file name>, which an "
                             "existing file blocks unless --force)")
    parser.add_argument("--force", action="store_true",
                        help="let the default output replace an existing file")
    parser.add_argument("--figures", type=Path, default=Path("figures"),
                        help="folder for the loss curve (PNG and CSV); default ./figures")
    parser.add_argument("--bag", type=Path, nargs="+", default=None, metavar="BAG",
                        help="train from these bags (directories or .mcap files)")
    add_bag_topic_arguments(parser, "for the evaluation report")
    parser.add_argument("--accept-damaged", action="store_true",
                        help="train on the readable part of a cut-off or corrupt bag file")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    return parser


def design_name(cfg) -> str:
    """Say what ``training.design`` trains, and how to run it."""
    return ("learned Riccati gain (run it with observer.mode: riccati)"
            if cfg.training.design == "riccati" else "gain network")


def main_body(argv: Optional[List[str]] = None) -> int:
    args = build_parser().parse_args(argv)
    cfg = config_from_args(args)
    output = args.output or cfg.model_output_path()
    named = args.output is not None or bool(cfg.training.output)
    # Checked before training: a default the user did not name must not replace a file.
    if not named and output.exists() and not args.force:
        raise ConfigError(f"'{output}' exists and no output was named; refusing to overwrite "
                          "it: name the file to write with --output (or training.output), or "
                          "add --force to replace it")
    evaluation = None
    if args.bag:
        from ..bag.trainer import bag_data_source, evaluate_on_recording, load_bag_data
        topics = bag_topics(cfg, args)
        recordings, data = load_bag_data(cfg, args.bag, *topics,
                                         accept_damaged=args.accept_damaged)
        print(f"training the {design_name(cfg)} for {cfg.plant!r} from {len(args.bag)} bag(s), "
              f"configuration {cfg.source}", file=sys.stderr)
        for path, recording in zip(args.bag, recordings):
            print(f"{path}:\n{recording.describe()}", file=sys.stderr)
            for problem in recording.problems:
                print(f"  warning: using the readable part only: {problem}", file=sys.stderr)
        print(f"  {data.describe()}", file=sys.stderr)
        model = train(cfg, data.train, data.validation, progress=not args.quiet,
                      data_source=bag_data_source(args.bag, topics[0], topics[1], recordings,
                                                  data))
        evaluation = evaluate_on_recording(run_as_trained(cfg, model.metadata),
                                           model.gain_network, data)
    else:
        print(f"training the {design_name(cfg)} for {cfg.plant!r} from {cfg.source}",
              file=sys.stderr)
        model = train(cfg, progress=not args.quiet)
    path = save_trained(model, output)
    stem = path.stem
    curve = plot_loss_curve(model.result.history, args.figures / f"{stem}_loss.png",
                            title=f"training loss: {cfg.plant.name}")
    save_history_csv(model.result.history, args.figures / f"{stem}_loss.csv")
    print(f"model written to {path}\n  best loss {model.result.best_loss:.4e}, "
          f"training wall time {model.result.wall_time_s:.1f} s\n  loss curve {curve}")
    if evaluation is not None:
        plant = cfg.plant
        figure = plot_estimates(evaluation.t, evaluation.x, evaluation.xhat, plant.state_names,
                                args.figures / f"{stem}_bag_estimate.png",
                                title=f"{plant.name}: retrained observer on the recording "
                                      "(true state from the bag)",
                                measured=plant.measured_states)
        print(f"evaluation against the recorded true state ({evaluation.t[-1]:.1f} s, "
              f"after-transient window t >= {cfg.evaluation.transient} s):\n"
              f"{format_headline(headline(evaluation.metrics))}\n  figure {figure}")
    return 0


def main(argv: Optional[List[str]] = None) -> int:
    """Console-script entry point."""
    return run_main(main_body, argv)


if __name__ == "__main__":
    sys.exit(main())
