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
``nn_smo_demo``: the main job on the embedded default, with no hardware and no services.

By default: the ROS demo. ``plant_simulator_node`` and ``observer_node`` (with the shipped
learned Riccati gain for system 3 of the paper, y = x1) run as separate processes talking over
DDS on loopback for a fixed simulated horizon; the demo gathers their topics, prints the
estimation metrics and writes the figure of true vs estimated states.

With ``--offline``: trains the configured design (``training.design``, the learned Riccati
gain unless set otherwise) for the configured plant, evaluates it on
held-out initial conditions, prints the metrics and writes the figures (no ROS).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import List, Optional

from ..experiment import evaluate, headline, save_trained, summary, train
from ..plotting import plot_loss_curve
from ..config import resolve_share_file
from .common import (add_config_arguments, config_from_args, format_headline, run_main,
                     write_evaluation_figures, write_json)
from .train import design_name


def main_body(argv: Optional[List[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog="nn_smo_demo",
                                     description=__doc__.strip().splitlines()[0])
    add_config_arguments(parser)
    parser.add_argument("--output-dir", type=Path, default=Path("nn_smo_demo_output"),
                        help="where the model, metrics and figures go")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--offline", action="store_true",
                        help="train and evaluate without ROS instead of running the nodes")
    parser.add_argument("--horizon", type=float, default=20.0,
                        help="simulated seconds of the ROS demo (default 20)")
    parser.add_argument("--rate-factor", type=float, default=2.0,
                        help="simulated seconds per wall second in the ROS demo (default 2)")
    args = parser.parse_args(argv)
    cfg = config_from_args(args)
    out = args.output_dir
    if not args.offline:
        return ros_main(cfg, args)
    print(f"[1/3] training the {design_name(cfg)} for {cfg.plant!r} ({cfg.source})",
          file=sys.stderr)
    model = train(cfg, progress=not args.quiet)
    model_path = save_trained(model, out / "model.pt")
    plot_loss_curve(model.result.history, out / "loss.png",
                    title=f"training loss: {cfg.plant.name}")
    print(f"[2/3] evaluating on {cfg.evaluation.trajectories} held-out initial conditions",
          file=sys.stderr)
    ev = evaluate(cfg, model.gain_network, model.metadata)
    figures = write_evaluation_figures(cfg, ev, out, "estimate")
    write_json({"training": {"best_loss": model.result.best_loss,
                             "wall_time_s": model.result.wall_time_s},
                **summary(ev)}, out / "metrics.json")
    print("[3/3] results", file=sys.stderr)
    print(f"{cfg.plant!r}: trained in {model.result.wall_time_s:.1f} s "
          f"(best loss {model.result.best_loss:.3e}); held-out metrics, "
          f"{ev.metrics['trajectories']} conditions over {cfg.evaluation.horizon} s, "
          f"after-transient window t >= {cfg.evaluation.transient} s:")
    print(format_headline(headline(ev.metrics)))
    print(f"model {model_path}\nfigures {', '.join(str(p) for p in figures)}, {out / 'loss.png'}")
    return 0


def ros_main(cfg, args) -> int:
    """Run the ROS demo (see the module docstring)."""
    from .ros_demo import run_ros_demo  # imports rclpy only when the demo needs it
    config_path = resolve_share_file(args.config, "config")
    print(f"running plant_simulator_node and observer_node for {args.horizon} s of simulated "
          f"time ({cfg.plant!r}, {config_path}, model {cfg.observer.model})", file=sys.stderr)
    result = run_ros_demo(cfg, config_path, args.output_dir, args.rate_factor, args.horizon)
    write_json(result, args.output_dir / "ros_demo_metrics.json")
    print(f"{result['matched_samples']} estimates matched to the true state "
          f"(messages per topic: {result['messages']}); after-transient window "
          f"t >= {cfg.evaluation.transient} s:")
    print(format_headline(result["headline"]))
    print(f"figure {result['figure']}\nlogs {args.output_dir}/observer.log, "
          f"{args.output_dir}/simulator.log")
    return 0


def main(argv: Optional[List[str]] = None) -> int:
    """Console-script entry point."""
    return run_main(main_body, argv)


if __name__ == "__main__":
    sys.exit(main())
