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
Training cost: wall time per shipped model, and batched-rollout throughput (issue 7).

Two parts, in one run:

* **Shipped gain networks.** Each ``models/gain_network/*.pt`` records the wall time of the
  run that made it (``training.wall_time_s`` in its metadata, measured by ``nn_smo_train`` on this
  kind of machine), with its budget. ``--retrain NAME ...`` (or ``--retrain all``) trains
  those models again, in this process, with the same configuration and seed, and puts the
  new wall time beside the recorded one (the models in ``models/`` are not touched).
* **Rollout throughput.** Trajectory-steps per second of :meth:`Observer.rollout` for
  batch sizes 1 ... 1024 over ``--steps`` steps of system 3, forward only and forward +
  backward of the training loss, for a gain network whose gains depend only on
  ``(t, y)`` (the paper's features: one batched network call per rollout), one that
  reads the estimate (``y, s, xhat``: one network call per step), the same with every
  operation of the model step recorded by autograd (the step before the one-node step of
  :func:`~nn_smo_ros.core.integrators.model_step`, side by side), and the learned
  Riccati gain (:mod:`nn_smo_ros.core.riccati`: a covariance carried through every step)
  with the prediction objective ``experiments.riccati_v2`` trains it on. All with RK4,
  the shipped configurations' integrator.

    .venv/bin/python benchmarks/training.py [--device cpu|cuda] [--retrain all] \
        [--out docs/benchmarks]

Writes ``training.json`` (or ``training_<device>.json``) and ``training_throughput.png``.
Nothing needs a GPU; ``--device cuda`` runs the throughput part on one when there is one.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import torch
from _machine import machine, save_figure

from nn_smo_ros.results_file import dump_json

REPO = Path(__file__).resolve().parent.parent
BATCHES = (1, 4, 16, 64, 256, 1024)


def shipped_models(retrain) -> list:
    """Return the recorded (and, for names in ``retrain``, re-measured) training wall times."""
    from nn_smo_ros.config import load_config
    from nn_smo_ros.core.model_file import load_model, trained_settings
    from nn_smo_ros.experiment import train

    # By file name: the tanks' configurations name gain_network/<file> themselves.
    configs = {Path(load_config(c).observer.model).name: c
               for c in sorted((REPO / "config").glob("*.yaml"))}
    rows = []
    # The gain networks' training (the Riccati design's budget is fixed: nn_smo_train's log).
    for path in sorted((REPO / "models" / "gain_network").glob("*.pt")):
        _, meta = load_model(path)
        tr = meta["training"]
        row = {"model": path.name, "config": configs.get(path.name, Path("?")).name,
               "adam_steps": tr["adam_steps"], "lbfgs_steps": tr["lbfgs_steps"],
               "trajectories": tr["trajectories"], "horizon_s": tr["horizon_s"],
               "steps_per_trajectory": int(round(tr["horizon_s"] / meta["dt"])) + 1,
               "recorded_wall_time_s": round(tr["wall_time_s"], 1), "retrained_wall_time_s": None}
        if path.name in configs and ("all" in retrain or path.name in retrain
                                     or path.stem in retrain):
            cfg = load_config(configs[path.name], overrides=trained_settings(meta))
            start = time.perf_counter()
            train(cfg, progress=False)
            row["retrained_wall_time_s"] = round(time.perf_counter() - start, 1)
        rows.append(row)
        retrained = row["retrained_wall_time_s"]
        print(f"{row['model']:36s} {row['adam_steps']:4d}+{row['lbfgs_steps']:<3d} "
              f"{row['trajectories']:3d} x {row['steps_per_trajectory']:5d} steps  "
              f"recorded {row['recorded_wall_time_s']:7.1f} s  retrained "
              f"{retrained if retrained is not None else '-'}",
              flush=True)
    return rows


def rollout_throughput(device: str, steps: int, repeats: int, batches=BATCHES) -> list:
    """Trajectory-steps/s of the batched rollout, per batch size and network kind."""
    from nn_smo_ros.core import (GainNetwork, Observer, ObserverSettings, RiccatiGain,
                                 RiccatiObserver, make_plant)
    from nn_smo_ros.core.baselines import FilterSettings
    from nn_smo_ros.core.systems import Plant
    from nn_smo_ros.core.training import TrainingData, TrainingSettings, observer_loss

    plant = make_plant("sin_cos_oscillator")
    dev = torch.device(device)
    # The Riccati gain's objective: k-step output predictions, as riccati_v2 trains it.
    prediction = TrainingSettings(mse_d_weight=0.0, mse_y_weight=0.0, weight_penalty=0.0,
                                  ahead_steps=min(50, steps // 5), ahead_weight=1.0,
                                  ahead_late_weight=1.0, late_start=0.5 * steps * 0.01,
                                  ahead_every=10, log_terms=True)

    class AutogradSinCos(type(plant)):
        """System 3 without its closed-form Jacobian: autograd records every operation."""

        drift_jacobian = Plant.drift_jacobian

    designs = []
    for kind, features, model in (
            ("gain(t, y)", ("t", "y"), plant), ("gain(y, s, xhat)", ("y", "s", "xhat"), plant),
            ("gain(y, s, xhat), autograd step", ("y", "s", "xhat"), AutogradSinCos())):
        torch.manual_seed(0)
        net = GainNetwork(plant.n, plant.m, plant.p, features=features).double().to(dev)
        designs.append((kind, Observer(model, ObserverSettings(dt=0.01, integrator="rk4"), net),
                        TrainingSettings()))
    gain = RiccatiGain(plant.n, plant.m, k0=0.5).to(dev)
    designs.append(("riccati(q, r, p0)", RiccatiObserver(
        plant, FilterSettings(dt=0.01, integrator="rk4"), gain), prediction))
    rows = []
    for kind, observer, settings in designs:
        net = observer.gain_network
        for batch in batches:
            gen = torch.Generator().manual_seed(batch)
            t = torch.arange(steps, dtype=torch.float64) * 0.01
            data = TrainingData(
                t=t.to(dev), u=torch.zeros(steps, 0, dtype=torch.float64, device=dev),
                y=torch.rand(batch, steps, 1, generator=gen, dtype=torch.float64).to(dev),
                xhat0=torch.rand(batch, 2, generator=gen, dtype=torch.float64).to(dev))
            timings = {}
            for phase in ("forward", "forward_backward"):
                best = float("inf")
                for _ in range(repeats):
                    net.zero_grad(set_to_none=True)
                    _sync(dev)
                    start = time.perf_counter()
                    if phase == "forward":
                        with torch.no_grad():
                            observer_loss(observer, data, settings)
                    else:
                        observer_loss(observer, data, settings)["loss"].backward()
                    _sync(dev)
                    best = min(best, time.perf_counter() - start)
                timings[phase] = best
            row = {"network": kind, "batch": batch, "steps": steps, "device": device,
                   "forward_s": timings["forward"],
                   "forward_backward_s": timings["forward_backward"],
                   "forward_traj_steps_per_s": batch * steps / timings["forward"],
                   "train_traj_steps_per_s": batch * steps / timings["forward_backward"]}
            rows.append(row)
            print(f"{kind:32s} batch {batch:5d}: forward {row['forward_traj_steps_per_s']:12.0f} "
                  f"traj-steps/s, forward+backward {row['train_traj_steps_per_s']:12.0f} "
                  "traj-steps/s",
                  flush=True)
    return rows


def _sync(dev: torch.device) -> None:
    if dev.type == "cuda":
        torch.cuda.synchronize(dev)


def plot(rows: list, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for kind in dict.fromkeys(r["network"] for r in rows):
        sel = [r for r in rows if r["network"] == kind]
        b = [r["batch"] for r in sel]
        ax.loglog(b, [r["forward_traj_steps_per_s"] for r in sel], "o-", label=f"{kind}, forward")
        ax.loglog(b, [r["train_traj_steps_per_s"] for r in sel], "s--",
                  label=f"{kind}, forward+backward")
    ax.set_xlabel("batch (trajectories)")
    ax.set_ylabel("trajectory-steps / s")
    save_figure(fig, ax, path, f"Batched observer rollout, system 3, {rows[0]['steps']} steps, "
                               f"{rows[0]['device']}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--device", default="cpu", help="cpu (default) or cuda")
    parser.add_argument("--steps", type=int, default=500, help="rollout length (steps)")
    parser.add_argument("--repeats", type=int, default=3, help="timed repeats; the best is kept")
    parser.add_argument("--batches", type=int, nargs="+", default=list(BATCHES),
                        help=f"batch sizes (default {' '.join(map(str, BATCHES))})")
    parser.add_argument("--retrain", nargs="*", default=[],
                        help="model names (or 'all') to train again and time")
    parser.add_argument("--threads", type=int, default=torch.get_num_threads(),
                        help="torch intra-op threads (default: all cores)")
    parser.add_argument(
        "--out", type=Path, default=Path("benchmark_output"),
        help="where the JSON and the figures go (docs/benchmarks: the committed ones)")
    args = parser.parse_args()
    if args.device.startswith("cuda") and not torch.cuda.is_available():
        print("--device cuda: torch sees no CUDA device here (this build or machine has none); "
              "run with --device cpu", file=sys.stderr)
        return 2
    torch.set_num_threads(args.threads)
    start = time.perf_counter()
    report = {"benchmark": "training cost", "machine": machine(), "cpu_threads": args.threads,
              "device": args.device}
    if args.device == "cpu":
        report["shipped_models"] = shipped_models(set(args.retrain))
    report["rollout_throughput"] = rollout_throughput(
        args.device, args.steps, args.repeats, args.batches)
    report["wall_time_s"] = round(time.perf_counter() - start, 1)
    args.out.mkdir(parents=True, exist_ok=True)
    name = ("training.json" if args.device == "cpu"
            else f"training_{args.device.replace(':', '')}.json")
    dump_json(report, args.out / name)
    png = args.out / ("training_throughput.png" if args.device == "cpu"
                      else f"training_throughput_{args.device.replace(':', '')}.png")
    plot(report["rollout_throughput"], png)
    print(f"written {args.out / name} and {png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
