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

"""Helpers shared by the command-line tools: config options, reports, figures."""
from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple

from ..bag.rosbag2 import BagError
from ..config import Config, ConfigError, load_config, parse_override, resolve_share_file
from ..core.model_file import ModelFileError
from ..core.threads import use_one_intra_op_thread
from ..experiment import Evaluation
from ..plotting import plot_error_band, plot_estimates

DEFAULT_CONFIG = "sin_cos_oscillator.yaml"


def add_config_arguments(parser: argparse.ArgumentParser) -> None:
    """``--config`` and repeatable ``--set name=value``."""
    parser.add_argument("--config", default=DEFAULT_CONFIG,
                        help="ROS 2 parameter file (a path, or a file name under "
                             f"share/nn_smo_ros/config); default {DEFAULT_CONFIG}")
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="NAME=VALUE",
                        help="override a parameter, e.g. --set training.adam_steps=50")


def config_from_args(args: argparse.Namespace) -> Config:
    """Load the configuration named by the arguments."""
    path = resolve_share_file(args.config, "config")
    overrides = dict(parse_override(o) for o in args.overrides)
    return load_config(path, overrides=overrides)


def run_main(fn, argv: Optional[List[str]] = None) -> int:
    """
    Run a CLI body; configuration and model errors become one clear line and exit 2.

    Torch gets one intra-op thread unless ``OMP_NUM_THREADS`` says otherwise
    (:mod:`nn_smo_ros.core.threads`).
    """
    use_one_intra_op_thread()
    try:
        return fn(argv)
    except (ConfigError, ModelFileError, BagError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


def command_line(prog: str, argv: Optional[List[str]]) -> str:
    """How this tool was invoked (for the documents it writes), shell-quoted."""
    return " ".join([prog, *(shlex.quote(a) for a in (sys.argv[1:] if argv is None else argv))])


def add_bag_topic_arguments(parser: argparse.ArgumentParser, state_use: str) -> None:
    """``--output-topic``, ``--input-topic`` and ``--state-topic`` (``state_use``: what for)."""
    parser.add_argument("--output-topic", default=None,
                        help="measured-output topic in the bag (default bag.output_topic)")
    parser.add_argument("--input-topic", default=None,
                        help="input topic in the bag (default bag.input_topic)")
    parser.add_argument("--state-topic", default=None,
                        help=f"true-state topic, {state_use} (default bag.state_topic)")


def bag_topics(cfg: Config, args: argparse.Namespace) -> Tuple[str, str, str]:
    """Return the (output, input, true-state) topics: the flags, else ``bag.*``."""
    return (args.output_topic or cfg.bag.output_topic,
            args.input_topic or cfg.bag.input_topic,
            cfg.bag.state_topic if args.state_topic is None else args.state_topic)


def format_headline(h: Dict[str, float]) -> str:
    """One readable block of the headline metrics."""
    return (f"  RMSE (whole horizon)        {h['rmse_whole']:.4e}\n"
            f"  RMSE (after transient)      {h['rmse_after_transient']:.4e}\n"
            f"  MSE  (after transient)      {h['mse_after_transient']:.4e}\n"
            f"  MAE  (after transient)      {h['mae_after_transient']:.4e}\n"
            f"  convergence time (median)   {h['convergence_time_s']:.3f} s\n"
            f"  settled / diverged          {h['settled_fraction'] * 100:.0f} % / {h['diverged']}")


def write_evaluation_figures(cfg: Config, ev: Evaluation, figures: Path, stem: str) -> List[Path]:
    """Trajectory figure (the first, default condition) and the error band over all."""
    plant = cfg.plant
    t = ev.trajectories.t.numpy()
    x = ev.trajectories.x.numpy()
    measured = plant.measured_states
    paths = [
        plot_estimates(t, x[0], ev.xhat[0], plant.state_names, figures / f"{stem}_trajectory.png",
                       title=f"{plant.name} (y = {', '.join(plant.output_names)}): "
                             f"x0 = {x[0, 0].round(3).tolist()}", measured=measured),
        plot_error_band(t, x, ev.xhat, figures / f"{stem}_error.png",
                        title=f"{plant.name}: error norm over {x.shape[0]} held-out conditions"),
    ]
    return paths


def write_json(data: Any, path: Path) -> Path:
    """Write JSON (creating the folder)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2, default=float))
    return path
