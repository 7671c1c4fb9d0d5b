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
``nn_smo_evaluate``: evaluate a model file on held-out initial conditions.

Prints the metrics, writes them as JSON and draws the trajectory and error figures. The
model is ``--model``, else the configuration's ``observer.model``, found as
``observer_node`` finds it (a path, or a file name under ``share/nn_smo_ros/models``).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import List, Optional

from ..config import ConfigError, resolve_share_file
from ..core.model_file import load_model
from ..experiment import evaluate, headline, summary
from .common import (add_config_arguments, config_from_args, format_headline, run_main,
                     write_evaluation_figures, write_json)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="nn_smo_evaluate",
                                     description=__doc__.strip().splitlines()[0])
    add_config_arguments(parser)
    parser.add_argument("--model", default=None,
                        help="model file (a path, or a name under share/nn_smo_ros/models); "
                             "default: observer.model of the configuration")
    parser.add_argument("--trajectories", type=int, default=None,
                        help="number of held-out conditions (default evaluation.trajectories)")
    parser.add_argument("--figures", type=Path, default=Path("figures"),
                        help="folder for the figures; default ./figures")
    parser.add_argument("--json", type=Path, default=None, help="write the metrics here")
    return parser


def main_body(argv: Optional[List[str]] = None) -> int:
    args = build_parser().parse_args(argv)
    cfg = config_from_args(args)
    name = args.model or cfg["observer.model"]
    if not name:
        raise ConfigError(f"no model to evaluate: give --model, or set observer.model in "
                          f"{cfg.source}")
    path = resolve_share_file(name, "models")
    module, metadata = load_model(path, cfg["observer.model_sha256"])
    ev = evaluate(cfg, module, metadata, count=args.trajectories)
    print(f"{cfg.plant!r}, model {path}, {ev.metrics['trajectories']} held-out conditions, "
          f"{cfg['evaluation.horizon']} s, "
          f"after-transient window t >= {cfg['evaluation.transient']} s")
    print(format_headline(headline(ev.metrics)))
    for p in write_evaluation_figures(cfg, ev, args.figures, Path(path).stem):
        print(f"  figure {p}")
    if args.json:
        print(f"  metrics {write_json(summary(ev), args.json)}")
    return 0


def main(argv: Optional[List[str]] = None) -> int:
    """Console-script entry point."""
    return run_main(main_body, argv)


if __name__ == "__main__":
    sys.exit(main())
