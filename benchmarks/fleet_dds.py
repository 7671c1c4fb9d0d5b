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
The DDS side of a fleet: real namespaced topics at 100 Hz, and where it saturates (issue 20).

For each fleet size N (``--sizes``), three processes on this machine's cores, DDS on
loopback in a domain of this run's own:

* one ``fleet_observer_node`` (the installed console script, ``fleet.count:=N``, reliable
  QoS), subscribing ``/plant<i>/measured_output`` and publishing ``/plant<i>/estimated_state``,
  ``estimated_output`` and ``output_error`` for every plant;
* a **feeder** (a subprocess of this file): N publishers, one ``JointState`` per plant every
  period (``--rate``, 100 Hz), stamped ``k dt`` in every plant's sensor time base; its
  pacing is absolute, and it writes the start of every period (``time.monotonic_ns()``)
  into a table shared with this process;
* this process, the **receiver**: subscribes every plant's ``estimated_state`` (rclpy's
  EventsExecutor), counts the distinct stamps per plant, and times each estimate from the
  start of its period's publishing (so the latency includes the feeder's own time to
  publish the N messages of a period).

Per size: messages offered, sent and estimated per second, the fraction lost, the
latency, the CPU of each process (fraction of one core, from ``/proc``) and the fleet's
own per-tick compute from its ``/diagnostics``. The fleet saturates at the first size
where less than 99 % of what was sent comes back as estimates, or the feeder cannot
keep its rate.

    .venv/bin/python benchmarks/fleet_dds.py [--sizes 10 30 100 300 1000] [--seconds 5] \
        [--out docs/benchmarks]

Writes ``fleet_dds.json`` and ``fleet_dds.png``.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from nn_smo_ros.nodes.collector import ros_environment, start_node, stop_node

ENV = ros_environment()  # before rclpy starts (loopback, this run's own domain)

import numpy as np  # noqa: E402
from _machine import machine, save_figure  # noqa: E402
from _ros_bench import make_executor, plant_outputs, read_proc  # noqa: E402

from nn_smo_ros.results_file import dump_json  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
CONFIG = REPO / "config" / "sin_cos_oscillator.yaml"
SIZES = (10, 30, 100, 300, 1000)
DELIVERED = 0.99  # below this fraction of what was sent, the fleet has saturated


def _topic(i: int, name: str) -> str:
    return f"/plant{i}/{name}"


# ---- the feeder subprocess ---------------------------------------------------------------------
def _feeder_main(spec_path: str) -> int:
    """Publish one measurement per plant per period (module docstring); print JSON stats."""
    spec = json.loads(Path(spec_path).read_text())
    import rclpy
    from rclpy.context import Context
    from sensor_msgs.msg import JointState
    from nn_smo_ros.nodes.messages import measurement_qos

    context = Context()
    rclpy.init(args=[], context=context)
    node = rclpy.create_node("fleet_feeder", context=context)
    qos = measurement_qos("reliable", spec["depth"])
    pubs = [node.create_publisher(JointState, _topic(i, "measured_output"), qos)
            for i in range(spec["plants"])]
    deadline = time.monotonic() + spec["wait_timeout_s"]
    while any(p.get_subscription_count() < 1 for p in pubs):
        if time.monotonic() > deadline:
            missing = sum(p.get_subscription_count() < 1 for p in pubs)
            print(json.dumps({"error": f"{missing} of {len(pubs)} measurement topics have no "
                                       f"subscriber after {spec['wait_timeout_s']} s"}),
                  flush=True)
            return 1
        time.sleep(0.05)
    print(json.dumps({"matched": True}), flush=True)
    if sys.stdin.readline().strip() != "go":
        return 1
    y = np.load(spec["y_path"])                                        # (periods, m)
    table = np.memmap(spec["table_path"], dtype=np.int64, mode="r+", shape=(spec["periods"],))
    period_ns, dt_ns = int(round(1e9 / spec["rate_hz"])), spec["dt_ns"]
    msg = JointState()
    msg.name = list(spec["names"])
    cpu0, wall0 = resource.getrusage(resource.RUSAGE_SELF), time.monotonic()
    t0 = time.monotonic_ns() + period_ns
    sent, late_periods, publish_ns = 0, 0, []
    for k in range(1, spec["periods"]):  # stamp 0 would be refused ("not set")
        target = t0 + k * period_ns
        now = time.monotonic_ns()
        if target > now:
            time.sleep((target - now) * 1e-9)
        start = time.monotonic_ns()
        table[k] = start
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k * dt_ns, 1_000_000_000)
        msg.position = y[k].tolist()
        for pub in pubs:
            pub.publish(msg)
        sent += len(pubs)
        took = time.monotonic_ns() - start
        publish_ns.append(took)
        if took > period_ns:
            late_periods += 1
    table.flush()
    cpu1, wall = resource.getrusage(resource.RUSAGE_SELF), time.monotonic() - wall0
    cpu = (cpu1.ru_utime - cpu0.ru_utime) + (cpu1.ru_stime - cpu0.ru_stime)
    print(json.dumps({"sent": sent,
                      "cpu_fraction_of_one_core": cpu / wall,
                      "periods_over_budget": late_periods,
                      "period_publish_ms_p50": float(np.median(publish_ns)) / 1e6,
                      "period_publish_ms_p99": float(np.percentile(publish_ns, 99)) / 1e6}),
          flush=True)
    node.destroy_node()
    rclpy.shutdown(context=context)
    return 0


# ---- the receiver, in this process ------------------------------------------------------------
class Receiver:
    """Subscribes every plant's estimate: arrival (monotonic ns) per plant and stamp."""

    def __init__(self, plants: int, periods: int, dt_ns: int, depth: int) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.context import Context
        from sensor_msgs.msg import JointState
        from nn_smo_ros.nodes.messages import estimate_qos

        self.context = Context()
        rclpy.init(args=[], context=self.context)
        self.node = rclpy.create_node("fleet_receiver", context=self.context)
        self.executor = make_executor(self.context)
        self.executor.add_node(self.node)
        self.arrival = np.zeros((plants, periods), dtype=np.int64)
        self.last_arrival = time.monotonic()
        self.diagnostics: list = []
        self.subscriptions = [
            self.node.create_subscription(JointState, _topic(i, "estimated_state"),
                                          self._callback(i, dt_ns, periods), estimate_qos(depth))
            for i in range(plants)]
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 50)

    def _callback(self, i: int, dt_ns: int, periods: int):
        row = self.arrival[i]

        def on_estimate(msg) -> None:
            now = time.monotonic_ns()
            st = msg.header.stamp
            k = (st.sec * 1_000_000_000 + st.nanosec + dt_ns // 2) // dt_ns
            if 0 <= k < periods and not row[k]:
                row[k] = now
            self.last_arrival = time.monotonic()
        return on_estimate

    def _on_diagnostics(self, msg) -> None:
        for status in msg.status:
            self.diagnostics.append({kv.key: kv.value for kv in status.values})

    def matched(self) -> int:
        """Return how many estimate topics have their publisher matched."""
        return sum(s.get_publisher_count() >= 1 for s in self.subscriptions)

    def spin_for(self, seconds: float, until=lambda: False) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end and not until():
            self.executor.spin_once(timeout_sec=0.02)

    def close(self) -> None:
        import rclpy
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def periods_per_s(table: np.ndarray) -> float:
    """
    Return the rate the feeder kept (periods per second), from its period-start ``table``.

    ``table``: (periods,) monotonic ns of each period's start (index 0 unused: stamp 0 is
    never sent). From the starts of the first and the last period: a feeder that cannot
    publish N messages in a period slips its schedule.
    """
    span_s = (table[-1] - table[1]) * 1e-9
    return (len(table) - 2) / span_s if span_s > 0 else float("nan")


def latency_ms(arrival: np.ndarray, table: np.ndarray) -> np.ndarray:
    """
    Return the latency (ms) of every estimate that came, from the start of its period.

    ``arrival``: (plants, periods) monotonic ns of each plant's first estimate per stamp
    (0: none); ``table`` as for :func:`periods_per_s`.
    """
    got = arrival[:, 1:] != 0
    return (arrival[:, 1:] - table[None, 1:])[got] / 1e6


def _cpu_fraction(before, after) -> float:
    if before is None or after is None:
        return float("nan")
    return (after[1]["cpu_s"] - before[1]["cpu_s"]) / max(after[0] - before[0], 1e-9)


def measure(plants: int, seconds: float, rate_hz: float, depth: int, work: Path,
            startup_timeout_s: float) -> dict:
    """Run one fleet size; returns its figures (module docstring)."""
    from nn_smo_ros.config import load_config

    cfg = load_config(CONFIG)
    dt_ns = int(round(cfg.dt * 1e9))
    periods = int(seconds * rate_hz) + 1
    y = plant_outputs(CONFIG, periods)
    np.save(work / "y.npy", y)
    table = np.memmap(work / "table.bin", dtype=np.int64, mode="w+", shape=(periods,))
    table.flush()
    spec = {"plants": plants, "periods": periods, "rate_hz": rate_hz, "dt_ns": dt_ns,
            "depth": depth, "names": list(cfg.plant.output_names), "y_path": str(work / "y.npy"),
            "table_path": str(work / "table.bin"), "wait_timeout_s": startup_timeout_s}
    (work / "spec.json").write_text(json.dumps(spec))
    log = work / f"fleet_{plants}.log"
    started = time.monotonic()
    fleet = start_node("fleet_observer_node",
                       ["--params-file", str(CONFIG), "-p", f"fleet.count:={plants}",
                        "-p", "qos.reliability:=reliable", "-p", f"qos.depth:={depth}",
                        "-p", "observer.diagnostics_period:=1.0"], ENV, log)
    receiver = feeder = None
    try:
        receiver = Receiver(plants, periods, dt_ns, depth)
        feeder = subprocess.Popen([sys.executable, str(Path(__file__).resolve()), "feed",
                                   str(work / "spec.json")], env=ENV, stdin=subprocess.PIPE,
                                  stdout=subprocess.PIPE, stderr=open(work / "feeder.log", "w"),
                                  text=True)
        deadline = time.monotonic() + startup_timeout_s
        while receiver.matched() < plants:
            if fleet.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"{receiver.matched()} of {plants} estimate topics matched "
                                   f"(fleet exit {fleet.poll()}); its log:\n"
                                   + log.read_text(errors="replace")[-3000:])
            receiver.spin_for(0.1)
        while True:  # the feeder matched every measurement topic
            line = feeder.stdout.readline()
            if not line:
                raise RuntimeError("the feeder exited before matching: "
                                   + (work / "feeder.log").read_text()[-3000:])
            if json.loads(line).get("matched"):
                break
            raise RuntimeError(f"the feeder: {line}")
        startup_s = time.monotonic() - started
        receiver.spin_for(1.0)  # let reliable matching settle on the writers' side
        fleet_before = (time.monotonic(), read_proc(fleet.pid))
        cpu0, wall0 = resource.getrusage(resource.RUSAGE_SELF), time.monotonic()
        first_diag = len(receiver.diagnostics)
        feeder.stdin.write("go\n")
        feeder.stdin.close()
        while feeder.poll() is None:  # the run: the feeder exits after its last period
            receiver.spin_for(0.05)
        fleet_after = (time.monotonic(), read_proc(fleet.pid))
        cpu1, wall = resource.getrusage(resource.RUSAGE_SELF), time.monotonic() - wall0
        sent_stats = json.loads(feeder.stdout.read().strip().splitlines()[-1])
        receiver.spin_for(3.0, until=lambda: time.monotonic() - receiver.last_arrival > 1.0)
        table = np.array(table)
        send_rate = plants * periods_per_s(table)
        latencies = latency_ms(receiver.arrival, table)
        diag = [d for d in receiver.diagnostics[first_diag:] if "plants" in d]
        sent = sent_stats["sent"]
        received = int(latencies.size)
        return {
            "plants": plants, "rate_hz": rate_hz, "seconds": seconds,
            "startup_s": round(startup_s, 1),
            "offered_msgs_per_s": plants * rate_hz,
            "sent": sent, "send_rate_hz": send_rate,
            "feeder_periods_over_budget": sent_stats["periods_over_budget"],
            "feeder_period_publish_ms_p99": sent_stats["period_publish_ms_p99"],
            "received": received, "delivered_fraction": received / max(sent, 1),
            "estimates_per_s": send_rate * received / max(sent, 1),
            "latency_ms_p50": float(np.median(latencies)) if received else float("nan"),
            "latency_ms_p99": float(np.percentile(latencies, 99)) if received else float("nan"),
            "cpu_fraction": {"fleet_observer_node": _cpu_fraction(fleet_before, fleet_after),
                             "feeder": sent_stats["cpu_fraction_of_one_core"],
                             "receiver": ((cpu1.ru_utime - cpu0.ru_utime)
                                          + (cpu1.ru_stime - cpu0.ru_stime)) / wall},
            # since the node started (its first, slower ticks included)
            **{f"fleet_tick_compute_us_{q}": float(diag[-1][f"tick_compute_us_{q}"]) if diag
               else float("nan") for q in ("median", "p99")},
            "fleet_accepted": int(diag[-1]["accepted"]) if diag else 0,
        }
    finally:
        if feeder is not None and feeder.poll() is None:
            feeder.kill()
            feeder.wait()
        stop_node(fleet)
        if receiver is not None:
            receiver.close()


def plot(rows: list, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4.5))
    n = [r["plants"] for r in rows]
    ax.loglog(n, [r["offered_msgs_per_s"] for r in rows], "k:", label="offered (N × rate)")
    ax.loglog(n, [r["send_rate_hz"] for r in rows], "s-", label="sent by the feeder")
    ax.loglog(n, [r["estimates_per_s"] for r in rows], "o-", label="estimates received")
    ax.set_xlabel("plants N")
    ax.set_ylabel("messages per second")
    save_figure(fig, ax, path, "A fleet over DDS: one fleet_observer_node, loopback")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=list(SIZES))
    parser.add_argument("--seconds", type=float, default=5.0, help="publishing per size")
    parser.add_argument("--rate", type=float, default=100.0, help="Hz per plant")
    parser.add_argument("--depth", type=int, default=100, help="reliable history, every hop")
    parser.add_argument("--startup-timeout", type=float, default=240.0)
    parser.add_argument(
        "--out", type=Path, default=Path("benchmark_output"),
        help="where the JSON and the figure go (docs/benchmarks: the committed ones)")
    args = parser.parse_args()
    rows = []
    print(f"{'N':>5s} {'offered/s':>10s} {'sent/s':>9s} {'est/s':>9s} {'delivered':>9s} "
          f"{'lat p50':>8s} {'p99 ms':>8s} {'fleet cpu':>9s} {'feeder':>7s} {'recv':>6s} "
          f"{'tick p50':>8s} {'p99 µs':>7s} {'start s':>7s}")
    for n in args.sizes:
        with tempfile.TemporaryDirectory(prefix="nn_smo_fleet_dds_") as tmp:
            r = measure(n, args.seconds, args.rate, args.depth, Path(tmp), args.startup_timeout)
        rows.append(r)
        cpu = r["cpu_fraction"]
        print(f"{n:5d} {r['offered_msgs_per_s']:10.0f} {r['send_rate_hz']:9.0f} "
              f"{r['estimates_per_s']:9.0f} {r['delivered_fraction']:9.3f} "
              f"{r['latency_ms_p50']:8.2f} {r['latency_ms_p99']:8.2f} "
              f"{cpu['fleet_observer_node']:9.2f} {cpu['feeder']:7.2f} {cpu['receiver']:6.2f} "
              f"{r['fleet_tick_compute_us_median']:8.0f} {r['fleet_tick_compute_us_p99']:7.0f} "
              f"{r['startup_s']:7.1f}", flush=True)
    saturated = next((r["plants"] for r in rows
                      if r["delivered_fraction"] < DELIVERED
                      or r["send_rate_hz"] < DELIVERED * r["offered_msgs_per_s"]), None)
    print(f"saturates at: {f'{saturated} plants' if saturated else 'none of the sizes run'} "
          f"(below {DELIVERED:.0%} of what was offered sent, or of what was sent estimated)")
    report = {"benchmark": "fleet_observer_node over DDS, loopback, three processes",
              "machine": machine(), "config": str(CONFIG.relative_to(REPO)),
              "executor": os.environ.get("NN_SMO_BENCH_EXECUTOR", "events"),
              "rows": rows, "saturates_at_plants": saturated}
    args.out.mkdir(parents=True, exist_ok=True)
    dump_json(report, args.out / "fleet_dds.json")
    plot(rows, args.out / "fleet_dds.png")
    print(f"written {args.out / 'fleet_dds.json'} and {args.out / 'fleet_dds.png'}")
    return 0


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "feed":
        sys.exit(_feeder_main(sys.argv[2]))
    sys.exit(main())
