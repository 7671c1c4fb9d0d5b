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
Fleet scale: one batched observer for N plants against N single-plant observers (issue 7).

For N = 1, 10, 100, 1000 plants of system 3 (the shipped model), measured side by side in
one run on one thread, over ``--ticks`` ticks each (every plant has one new measurement
per tick, on its own time base):

* ``fleet``: :meth:`FleetObserver.update_batch` of the N measurements as arrays (the
  checks and the time bases in arrays over plants, one batched NumPy step), i.e. what
  ``fleet_observer_node`` computes per tick; issue 20's target is a p99 of 5 ms at
  N = 1000 (100 Hz);
* ``fleet_list``: :meth:`FleetObserver.update`, the same from a list of measurements to a
  list of :class:`Update` objects;
* ``separate``: N :class:`OnlineObserver` updates, what N ``observer_node`` processes
  compute between them per tick;
* the same two with the message work of the nodes (JointState in, three JointStates out
  per plant), which is the same per plant either way.

It also starts one real ``observer_node`` and one ``fleet_observer_node`` for 1000 plants
(loopback, a domain of its own) to read their resident memory, since N separate
observers are N processes.

    .venv/bin/python benchmarks/fleet.py [--ticks 200] [--out docs/benchmarks]

Prints the table and writes ``fleet.json`` and ``fleet.png``.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

from nn_smo_ros.nodes.collector import ros_environment, start_node, stop_node

ENV = ros_environment()  # before rclpy starts (loopback, this run's own domain)

import numpy as np  # noqa: E402
import torch  # noqa: E402
from _machine import machine, save_figure, shipped_gain_network  # noqa: E402

from nn_smo_ros.results_file import dump_json  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
SIZES = (1, 10, 100, 1000)


def _stats(samples_us):
    a = np.asarray(samples_us)
    return {"median_us": float(np.median(a)), "p99_us": float(np.percentile(a, 99)),
            "ticks": int(a.size)}


def bench(n_plants: int, ticks: int) -> dict:
    from nn_smo_ros.core import InputSignal, Observer, simulate
    from nn_smo_ros.core.fleet import FleetObserver
    from nn_smo_ros.core.online import OnlineObserver
    from nn_smo_ros.nodes.messages import from_joint_state, to_joint_state

    # The gain network (mode nn): the fleet's figures are its, measured before the learned
    # Riccati gain became the configurations' default.
    cfg, module = shipped_gain_network(REPO / "config" / "sin_cos_oscillator.yaml")
    plant = cfg.plant
    observer = Observer(plant, cfg.observer_settings(), module)
    dt = cfg.dt
    lo, hi = (torch.tensor(v, dtype=torch.float64) for v in plant.x0_range)
    x0 = lo + (hi - lo) * torch.rand(n_plants, plant.n, generator=torch.Generator().manual_seed(0))
    y = simulate(plant, x0, InputSignal(), dt, ticks + 20).y.numpy()  # (N, K, m)
    origin = (np.arange(n_plants) + 1) * 1000.0  # stamp 0 is refused (not set)
    fleet = FleetObserver(observer, cfg.xhat0, n_plants)
    fleet_list = FleetObserver(observer, cfg.xhat0, n_plants)
    separate = [OnlineObserver(observer, cfg.xhat0) for _ in range(n_plants)]
    names = (plant.state_names, plant.output_names, plant.output_names)

    def messages_in(k):
        return [from_joint_state(to_joint_state(origin[i] + k * dt, plant.output_names, y[i, k]),
                                 plant.output_names) for i in range(n_plants)]

    def messages_out(values):
        for n, v in zip(names, values):
            to_joint_state(0.0, n, v)

    index = np.arange(n_plants)
    out = {"plants": n_plants}
    for label, with_messages in (("", False), ("_with_messages", True)):
        fleet_us, list_us, sep_us = [], [], []
        for k in range(ticks + 20):
            start = time.perf_counter_ns()
            if with_messages:
                stamps, values = zip(*messages_in(k))
                result = fleet.update_batch(index, np.array(stamps), np.stack(values))
                for j in np.flatnonzero(result.accepted).tolist():
                    messages_out(result.published(j))
            else:
                fleet.update_batch(index, origin + k * dt, y[:, k])
            mid = time.perf_counter_ns()
            if not with_messages:  # the same, one Update object per plant
                fleet_list.update([(i, origin[i] + k * dt, y[i, k]) for i in range(n_plants)])
            listed = time.perf_counter_ns()
            if with_messages:
                measurements = messages_in(k)
            for i, obs in enumerate(separate):
                u = obs.update(*(measurements[i] if with_messages
                                 else (origin[i] + k * dt, y[i, k])))
                if with_messages:
                    messages_out(u.published())
            end = time.perf_counter_ns()
            if k >= 20:  # after a warm-up
                fleet_us.append((mid - start) / 1000)
                list_us.append((listed - mid) / 1000)
                sep_us.append((end - listed) / 1000)
        for i in range(n_plants):
            fleet.reset(i)
            fleet_list.reset(i)
            separate[i].reset()
        out[f"fleet{label}"] = _stats(fleet_us)
        if not with_messages:
            out["fleet_list"] = _stats(list_us)
        out[f"separate{label}"] = _stats(sep_us)
    return out


def resident_memory_mb(tmp: Path, plants: int) -> dict:
    """Measure the VmRSS of a running observer_node and a fleet_observer_node for ``plants``."""
    config = str(REPO / "config" / "sin_cos_oscillator.yaml")
    result = {}
    for name, args in (("observer_node", []),
                       ("fleet_observer_node", ["-p", f"fleet.count:={plants}"])):
        proc = start_node(name, ["--params-file", config, *args], ENV, tmp / f"{name}.log")
        try:
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline and proc.poll() is None:
                if "observing" in (tmp / f"{name}.log").read_text():
                    break
                time.sleep(0.2)
            time.sleep(2.0)
            status = Path(f"/proc/{proc.pid}/status").read_text()
            kb = int(next(line for line in status.splitlines()
                          if line.startswith("VmRSS")).split()[1])
            result[name] = round(kb / 1024, 1)
        finally:
            stop_node(proc)
    return result


def plot(rows: list, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4.5))
    n = [r["plants"] for r in rows]
    for key, style in (("fleet", "o-"), ("fleet_list", "^-"), ("separate", "s-"),
                       ("fleet_with_messages", "o--"),
                       ("separate_with_messages", "s--")):
        ax.loglog(n, [r[key]["median_us"] for r in rows], style, label=f"{key} (median)")
    ax.set_xlabel("plants N")
    ax.set_ylabel("compute per tick (µs)")
    save_figure(fig, ax, path, "One batched fleet observer vs N single-plant observers")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--ticks", type=int, default=200)
    parser.add_argument("--sizes", type=int, nargs="+", default=list(SIZES),
                        help="fleet sizes N to time")
    parser.add_argument("--memory-plants", type=int, default=1000,
                        help="plants of the fleet_observer_node whose memory is read")
    parser.add_argument(
        "--out", type=Path, default=Path("benchmark_output"),
        help="where the JSON and the figures go (docs/benchmarks: the committed ones)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    rows = []
    print(f"{'N':>5s} {'fleet µs':>9s} {'p99':>8s} {'list µs':>9s} {'separate µs':>12s} "
          f"{'ratio':>6s}   {'fleet+msg µs':>12s} {'separate+msg µs':>15s} {'ratio':>6s}")
    for n in args.sizes:
        r = bench(n, args.ticks)
        rows.append(r)
        ratio_with_messages = (r["separate_with_messages"]["median_us"]
                               / r["fleet_with_messages"]["median_us"])
        print(f"{n:5d} {r['fleet']['median_us']:9.1f} {r['fleet']['p99_us']:8.1f} "
              f"{r['fleet_list']['median_us']:9.1f} {r['separate']['median_us']:12.1f} "
              f"{r['separate']['median_us'] / r['fleet']['median_us']:6.1f}   "
              f"{r['fleet_with_messages']['median_us']:12.1f} "
              f"{r['separate_with_messages']['median_us']:15.1f} "
              f"{ratio_with_messages:6.1f}",
              flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        memory = resident_memory_mb(Path(tmp), args.memory_plants)
    print(f"resident memory: observer_node {memory['observer_node']} MB (N plants as N processes: "
          f"N x that), fleet_observer_node with {args.memory_plants} plants "
          f"{memory['fleet_observer_node']} MB")
    report = {"benchmark": "fleet observer vs separate observers, one thread",
              "machine": machine(), "rows": rows, "resident_memory_mb": memory,
              "memory_plants": args.memory_plants}
    args.out.mkdir(parents=True, exist_ok=True)
    dump_json(report, args.out / "fleet.json")
    plot(rows, args.out / "fleet.png")
    print(f"written {args.out / 'fleet.json'} and {args.out / 'fleet.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
