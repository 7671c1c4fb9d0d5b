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
Per-tick cost of the observer, for each shipped model, on one CPU thread (issue 7).

Measured side by side in one run, over ``--ticks`` ticks each (after a warm-up):

* ``forward``: the TorchScript gain network alone, one sample;
* ``forward_fast``: the same network on the NumPy fast path (weights read from the module);
* ``forward_float``: the same network as the float step calls it (one row in, ``L`` out);
* ``core_step``: :meth:`Observer.step` in torch (network + SMC + one integration step);
* ``core_step_fast``: the same step on the fast path (:mod:`nn_smo_ros.core.fast_path`),
  what the node runs: one plant's step on floats, the network's layers on NumPy;
* ``core_step_array``: the same step on the fast path's NumPy array step (what a fleet's
  batch runs, and what the node ran before the float step);
* ``online``: :meth:`OnlineObserver.update` (checks, time base, step, outputs), fast path;
* ``online_torch``: the same with the fast path off;
* ``with_messages``: what ``observer_node`` does per measurement without DDS:
  JointState -> arrays, the online update, three JointStates refilled (the node keeps one
  per estimate topic);
* ``riccati_step_float``: the learned Riccati observer's step (update with ``y_k``, SMC
  term, prediction of the estimate and its covariance) on the filters' fast path
  (:mod:`nn_smo_ros.core.fast_filter`), with every coefficient of the plant calibrated
  (``observer.mode: riccati``; issue 17's target is a median of at most 100 µs);
* ``riccati_step_torch``: the same step through torch;
* ``riccati_online``: :meth:`OnlineObserver.update` of the Riccati observer, fast path;
* ``riccati_unscented_step_float``, ``riccati_unscented_step_torch``,
  ``riccati_unscented_online``: the same three for the unscented recursion
  (``training.riccati_recursion: unscented``), whose prediction moves 2n+1 sigma points
  through the model instead of one mean and a Jacobian.

    .venv/bin/python benchmarks/tick_cost.py [--ticks 10000] [--out docs/benchmarks]

Prints median / p99 / max in µs and writes ``tick_cost.json``. Issue 7's target is a p99
of at most 40 µs for the core step.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import nn_smo_ros.nodes  # noqa: F401  (first: one BLAS thread, as in the nodes)
import numpy as np
import torch
from _machine import machine, shipped_gain_network

from nn_smo_ros.results_file import dump_json

REPO = Path(__file__).resolve().parent.parent


def _stats(samples_us):
    a = np.asarray(samples_us)
    return {"median_us": float(np.median(a)), "p99_us": float(np.percentile(a, 99)),
            "max_us": float(a.max()), "ticks": int(a.size)}


def _time(fn, ticks: int, warmup: int = 200):
    for k in range(warmup):
        fn(k)
    out = []
    for k in range(ticks):
        start = time.perf_counter_ns()
        fn(warmup + k)
        out.append((time.perf_counter_ns() - start) / 1000.0)
    return _stats(out)


def bench_config(config: Path, ticks: int) -> dict:
    from nn_smo_ros.core.fast_path import NumpyObserver, fast_observer
    from nn_smo_ros.core.observer import Observer
    from nn_smo_ros.core.online import OnlineObserver
    from nn_smo_ros.nodes.messages import from_joint_state, to_joint_state

    cfg, module = shipped_gain_network(config)  # models/gain_network, run as trained
    plant = cfg.plant
    observer = Observer(plant, cfg.observer_settings(), module)
    dt = cfg.dt
    xhat = torch.tensor([cfg.xhat0], dtype=torch.float64)
    u = torch.zeros(plant.p, dtype=torch.float64)
    y = plant.output(torch.tensor([cfg.x0], dtype=torch.float64))
    feats = (torch.zeros(1, 1, dtype=torch.float64), u.reshape(1, -1), y, y, xhat)

    results = {}
    with torch.inference_mode():
        results["forward"] = _time(lambda k: module(*feats), ticks)
        results["core_step"] = _time(lambda k: observer.step(xhat, k * dt, u, y), ticks)
    fast = fast_observer(observer)
    xhat_np, u_np, y_row = xhat.numpy(), u.numpy(), y.numpy()
    feats_np = (np.zeros((1, 1)), u_np.reshape(1, -1), y_row, y_row, xhat_np)
    results["forward_fast"] = _time(lambda k: fast.gain_network(*feats_np), ticks)
    if hasattr(fast, "_gain_one"):  # the float step's network call: one row in, L out
        one = (0.0, u_np.tolist(), y_row[0].tolist(), y_row[0].tolist(), [0.0] * plant.m,
               xhat_np[0].tolist())
        results["forward_float"] = _time(lambda k: fast._gain_one(*one), ticks)
    results["core_step_fast"] = _time(lambda k: fast.step(xhat_np, k * dt, u_np, y_row), ticks)
    array = NumpyObserver(observer)
    results["core_step_array"] = _time(lambda k: array.step(xhat_np, k * dt, u_np, y_row),
                                       ticks)
    y_np = y[0].numpy()
    slow = OnlineObserver(observer, cfg.xhat0, fast_path=False)
    results["online_torch"] = _time(lambda k: slow.update(k * dt, y_np), ticks)
    online = OnlineObserver(observer, cfg.xhat0)
    results["online"] = _time(lambda k: online.update(k * dt, y_np), ticks)
    online.reset()

    # The node refills one message per estimate topic (nodes.endpoints.EstimatePublishers).
    outs = [to_joint_state(0.0, names, np.zeros(len(names)))
            for names in (plant.state_names, plant.output_names, plant.output_names)]

    def node_path(k):
        msg = to_joint_state(1.0 + k * dt, plant.output_names, y_np)  # a stamp of 0 is refused
        t, values = from_joint_state(msg, plant.output_names)
        upd = online.update(t, values)
        for out, vals in zip(outs, (upd.xhat, upd.yhat, upd.s)):
            out.header.stamp = msg.header.stamp
            out.position = np.asarray(vals, dtype=np.float64).reshape(-1).tolist()
    results["with_messages"] = _time(node_path, ticks)
    riccati_backend = _bench_riccati(cfg, ticks, results)
    return {"config": config.name, "model": Path(cfg.observer.model).name,
            "features": list(module.features), "riccati_backend": riccati_backend,
            "results": results}


def _bench_riccati(cfg, ticks: int, results: dict) -> str:
    """
    Time the learned Riccati observer's step both ways and online; return its backend.

    Both recursions: ``riccati_*`` carries the covariance through the Jacobian,
    ``riccati_unscented_*`` through sigma points (``training.riccati_recursion``).
    """
    from nn_smo_ros.core.online import FilterStepper, OnlineObserver
    from nn_smo_ros.core.riccati import RiccatiGain, riccati_observer
    plant, dt = cfg.plant, cfg.dt
    coefficients = plant.calibratable_params()

    def observer(recursion):
        gain = RiccatiGain(plant.n, plant.m, q=1e-3, r=1e-4, p0=1.0, k0=cfg.observer.k0,
                           boundary_layer=cfg.observer.boundary_layer,
                           alpha=cfg.observer.alpha, coefficients=coefficients,
                           recursion=recursion)
        return riccati_observer(plant, cfg.filter_settings(), gain)
    xhat = np.array([cfg.xhat0])
    y = plant.output(torch.tensor([cfg.x0], dtype=torch.float64)).numpy()
    u = np.zeros(plant.p)
    backends = []
    for recursion, prefix in (("jacobian", "riccati"), ("unscented", "riccati_unscented")):
        for name, fast in (("step_float", True), ("step_torch", False)):
            stepper = FilterStepper(observer(recursion), fast)
            results[f"{prefix}_{name}"] = _time(lambda k: stepper.step(xhat, k * dt, u, y),
                                                ticks)
        online = OnlineObserver(observer(recursion), cfg.xhat0)
        results[f"{prefix}_online"] = _time(lambda k: online.update(k * dt, y[0]), ticks)
        backends.append(online.backend)
    return "/".join(backends)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--ticks", type=int, default=10000)
    parser.add_argument(
        "--out", type=Path, default=Path("benchmark_output"),
        help="where the JSON and the figures go (docs/benchmarks: the committed ones)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    from nn_smo_ros.config import load_config
    configs = [c for c in sorted((REPO / "config").glob("*.yaml"))
               if load_config(c).observer.model
               and (REPO / "models" / "gain_network"
                    / Path(load_config(c).observer.model).name).is_file()]
    report = {"benchmark": "observer per-tick cost, one thread", "machine": machine(),
              "models": []}
    print(f"{'model':38s} {'path':14s} {'median µs':>10s} {'p99 µs':>10s} {'max µs':>10s}")
    for config in configs:
        entry = bench_config(config, args.ticks)
        report["models"].append(entry)
        for path, s in entry["results"].items():
            print(f"{entry['model']:38s} {path:14s} {s['median_us']:10.1f} {s['p99_us']:10.1f} "
                  f"{s['max_us']:10.1f}", flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    dump_json(report, args.out / "tick_cost.json")
    print(f"written {args.out / 'tick_cost.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
