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
``nn_smo_evaluate``: evaluate a model file on held-out conditions, or on a bag.

Prints the metrics, writes them as JSON and draws the trajectory and error figures. The
model is ``--model``, else the configuration's ``observer.model``, found as
``observer_node`` finds it (a path, or a file name under ``share/nn_smo_ros/models``).

With ``--bag`` it scores the observer on a recording from the measurements alone, as a
user of a real robot must (:mod:`nn_smo_ros.core.scorecard`): the innovations' mean, RMS
and whiteness, the ``--ahead`` output prediction error, and the same for an EKF tuned on
that bag from its measurements alone, side by side, with a figure. A true-state topic in
the bag, where there is one, adds the state RMSE of each as a check of the scorecard.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import List, Optional

from ..config import ConfigError, resolve_share_file
from ..core.model_file import RICCATI_FORMAT, check_model, load_model, riccati_gain_from_model
from ..experiment import evaluate, headline, run_as_trained, summary
from .common import (add_bag_topic_arguments, add_config_arguments, bag_topics,
                     config_from_args, format_headline, run_main, write_evaluation_figures,
                     write_json)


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
    parser.add_argument("--bag", type=Path, default=None, metavar="BAG",
                        help="score on this rosbag2 bag from its measurements alone")
    parser.add_argument("--ahead", type=float, default=0.2,
                        help="with --bag: the output prediction horizon, s (default 0.2)")
    add_bag_topic_arguments(parser, "for the check column")
    return parser


def bag_scorecard(cfg, module, args, stem: str) -> int:
    """Score the observer and a state-free-tuned EKF on ``args.bag``; print and draw them."""
    import torch

    from ..bag.trainer import load_bag_data
    from ..core.baselines import ExtendedKalmanFilter
    from ..core.riccati import RiccatiGain
    from ..core.scorecard import card, tune_kalman_state_free
    from ..experiment import observer_for
    from ..plotting import plot_scorecard
    _, data = load_bag_data(cfg, [args.bag], *bag_topics(cfg, args))
    piece = max(data.pieces, key=lambda p: p.t.shape[0])
    dt, integrator = cfg.dt, cfg.observer.integrator
    steps = max(1, int(round(args.ahead / dt)))
    start = min(int(round(cfg.evaluation.transient / dt)), piece.t.shape[0] - steps - 2)
    if start < 0:
        raise ConfigError(f"bag '{args.bag}': {piece.t.shape[0]} samples are too few for a "
                          f"{args.ahead} s prediction")
    f64 = torch.float64
    t = torch.as_tensor(piece.t - piece.t[0], dtype=f64)
    u, y = torch.as_tensor(piece.u, dtype=f64), torch.as_tensor(piece.y, dtype=f64)[None]
    x = None if piece.x is None else torch.as_tensor(piece.x, dtype=f64)[None]
    xhat0 = torch.tensor([cfg.xhat0], dtype=f64)
    with torch.no_grad():
        rollout = observer_for(cfg, module).rollout(t, u, y, xhat0)
    # The learned Riccati gain carries a covariance as the EKF does: its NIS too.
    ours, ours_cov = rollout.xhat, getattr(rollout, "innovation_cov", None)
    params, ekf, scores, ekf_cov = tune_kalman_state_free(
        cfg.plant, ExtendedKalmanFilter, u, y, xhat0, dt, integrator, steps, start)
    mode = "riccati" if isinstance(module, RiccatiGain) else cfg.observer.mode
    scored = [card(f"observer ({mode})", {}, cfg.plant, u, y, ours, steps, dt, integrator,
                   start, x, ours_cov),
              card("EKF, tuned from the bag alone", params, cfg.plant, u, y, ekf, steps, dt,
                   integrator, start, x, ekf_cov)]
    cards = [c for c, _, _ in scored]
    print(f"{cfg.plant!r} on {args.bag}: {t.numel()} samples at dt = {dt} s, scored from "
          f"t = {start * dt:.1f} s, {steps}-step ({steps * dt:.2f} s) output prediction")
    print("| estimator | innovation mean | innovation RMS | |rho| max (lags 1-20) | lags "
          "outside 95 % | NIS (95 % band) | prediction RMSE | true-state RMSE (check) |")
    print("|---|---|---|---|---|---|---|---|")
    for c in cards:
        w = c.whiteness
        true = "—" if c.true_rmse is None else f"{c.true_rmse:.3e}"
        nis = ("— (no covariance)" if c.nis is None else
               f"{c.nis['mean']:.2f} ({c.nis['band_low']:.2f}–{c.nis['band_high']:.2f})")
        print(f"| {c.name} | {', '.join(f'{v:+.2e}' for v in c.innovation_mean)} | "
              f"{c.innovation_rms:.3e} | {w.get('max_abs_rho', float('nan')):.2f} | "
              f"{100 * w.get('outside_fraction', float('nan')):.0f} % | {nis} | "
              f"{c.prediction_rmse:.3e} | {true} |")
    print(f"  EKF tuned from the bag ({len(scores)} candidates): q = {params['q']:.0e}, "
          f"r = {params['r']:.0e}, P0 = {params['p0']:g} I")
    figure = plot_scorecard(
        t.numpy(), {c.name: e[0].numpy() for c, e, _ in scored},
        {c.name: p[0].numpy() for c, _, p in scored}, steps,
        args.figures / f"{stem}_scorecard.png",
        title=f"{cfg.plant.name}: scored from the measurements alone")
    print(f"  figure {figure}")
    if args.json:
        import dataclasses
        print(f"  scorecard {write_json([dataclasses.asdict(c) for c in cards], args.json)}")
    return 0


def main_body(argv: Optional[List[str]] = None) -> int:
    args = build_parser().parse_args(argv)
    cfg = config_from_args(args)
    name = args.model or cfg.observer.model
    if not name:
        raise ConfigError(f"no model to evaluate: give --model, or set observer.model in "
                          f"{cfg.source}")
    path = resolve_share_file(name, "models")
    module, metadata = load_model(path, cfg.observer.model_sha256)
    if metadata["format"] == RICCATI_FORMAT:  # its constants, in the learned Riccati observer
        module = riccati_gain_from_model(module, metadata)
    cfg = run_as_trained(cfg, metadata)  # a gain network under a riccati configuration
    if args.bag is not None:
        for difference in check_model(metadata, cfg.plant, cfg.dt,
                                      cfg.observer.integrator, source=f"model file '{path}'",
                                      accept_params=cfg.observer.accept_model_params):
            print(f"warning: model trained for another plant: {difference}", file=sys.stderr)
        return bag_scorecard(cfg, module, args, Path(path).stem)
    ev = evaluate(cfg, module, metadata, count=args.trajectories)
    print(f"{cfg.plant!r}, model {path}, {ev.metrics['trajectories']} held-out conditions, "
          f"{cfg.evaluation.horizon} s, "
          f"after-transient window t >= {cfg.evaluation.transient} s")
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
