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
A sharded fleet across two hosts: the sensors in one namespace, N shards in the other (issue 20).

The rig of ``benchmarks/two_host.py`` (:class:`two_host.TwoHost`): network namespaces A and
B of this run's own (``nnsmo<pid>a/b``), joined by one veth pair on a private /30 and
nothing else. Every process gets ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``,
``ROS_STATIC_PEERS=<the other side's address>``, a ``ROS_DOMAIN_ID`` of the run's own and
``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``, so DDS stays on the /30 and loopback, and everything
between the hosts crosses the veth. This process never starts rclpy.

* **A, the sensor host**: the feeder of ``benchmarks/fleet_dds.py`` (one ``JointState`` per
  plant per period on ``/plant<i>/measured_output``, reliable QoS, absolute pacing, the
  start of every period, ``time.monotonic_ns()``, written to a table shared with this
  process), and a receiver (fleet_dds's, in a subprocess of this file) that subscribes
  every ``/plant<i>/estimated_state`` and ``/diagnostics``, which come back over the link.
* **B, the estimator host**: ``--shards`` N ``fleet_observer_node`` processes, started as
  ``launch/fleet_shards.launch.py`` would (``nn_smo_ros.launch_support.fleet_shard_specs``:
  node ``fleet_observer_<i>``, ``fleet.shard:=i/N``, ``fleet.count:=<plants>``), with
  fleet_dds's QoS (reliable, ``--depth``) and ``/diagnostics`` every second. Shard i
  observes plants i, i + N, i + 2N, ... (round robin); DDS carries each plant's topics
  to its shard, nothing else distributes them.

The namespaces share the host's monotonic clock, so the estimate latency (arrival at the
receiver in A minus the start of the feeder's period in A) is a round trip: A -> B, the
shard's tick (up to one ``dt``), B -> A. Per fleet size and per shard: messages offered,
sent and estimated per second, the delivered fraction, latency p50/p99, the CPU of every
process (fraction of one core, from ``/proc``, which shows processes of every network
namespace), each shard's tick compute from its ``/diagnostics``, which plants each shard
serves (from the DDS graph: which node publishes each plant's estimate and subscribes its
measurement) and the veth's byte and packet counters. A size saturates as in fleet_dds:
less than 99 % of what was sent comes back as estimates, or the feeder cannot keep its rate.

    sudo .venv/bin/python benchmarks/fleet_two_host.py [--plants 1000] [--shards 2] \
        [--seconds 10] [--rate 100] [--sizes 100 1000] [--out docs/benchmarks]

(or as root; ``--sizes`` runs several fleet sizes, total plants, one after another in the
same namespaces). Prints a table and writes ``fleet_two_host.json`` and
``fleet_two_host.png`` to ``--out``. The namespaces, the veth and every child process
are removed at the end, also on failure, Ctrl-C or SIGTERM; stale namespaces of an
earlier run whose process is gone are removed at the start. Without root it says so
and exits with status 2; ``--check`` only tells whether this machine can run it.
"""
from __future__ import annotations

import argparse
import json
import os
import select
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Dict, List, Optional

# Importing fleet_dds confines DDS to loopback (it drops ROS_STATIC_PEERS); the feeder and
# the receiver run in namespace A with the rig's environment, which they put back.
DDS_VARIABLES = ("ROS_STATIC_PEERS", "ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE",
                 "FASTDDS_BUILTIN_TRANSPORTS", "RMW_IMPLEMENTATION")
_RIG_ENV = {k: os.environ[k] for k in DDS_VARIABLES if k in os.environ}

import numpy as np  # noqa: E402
from _machine import machine, save_figure  # noqa: E402
from _ros_bench import plant_outputs, read_proc  # noqa: E402
from fleet_dds import (DELIVERED, Receiver, _cpu_fraction, _feeder_main,  # noqa: E402
                       _topic, latency_ms, periods_per_s)
from two_host import (BenchError, TwoHost, checked_machine, cleanup_stale,  # noqa: E402
                      executable, run, run_in_rig)

from nn_smo_ros.launch_support import fleet_shard_specs  # noqa: E402
from nn_smo_ros.results_file import dump_json  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
NAME = "fleet_two_host"
HINT = ("needs root for ip netns; run as root "
        "(sudo .venv/bin/python benchmarks/fleet_two_host.py)")
UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"  # rmw's name for an endpoint whose node is not known yet
MIN_BYTES_PER_MESSAGE = 50  # a JointState in an RTPS DATA submessage is larger than this


# ---- the receiver subprocess (namespace A) --------------------------------------------------
class ShardReceiver(Receiver):
    """
    fleet_dds's receiver; it also keeps which node sent each ``/diagnostics`` status.

    ``arrival``: (plants, periods) int64, monotonic ns of the first estimate per plant and
    stamp (0: none); ``diagnostics``: one dict per status, its values plus ``_status``
    (the status name, ``fleet_observer_<i>: ...``) and ``_t_ns`` (arrival, monotonic ns).
    """

    def _on_diagnostics(self, msg) -> None:
        now = time.monotonic_ns()
        for status in msg.status:
            self.diagnostics.append({"_status": status.name, "_t_ns": now,
                                     **{kv.key: kv.value for kv in status.values}})

    def graph(self) -> Dict[str, List[List[str]]]:
        """
        Return, per plant, the nodes publishing its estimate and subscribing its measurement.

        Two lists of ``plants`` lists of node names, from the DDS graph (discovery).
        """
        plants = self.arrival.shape[0]
        return {
            "estimate_publishers": [sorted(e.node_name for e in self.node
                                           .get_publishers_info_by_topic(
                                               _topic(i, "estimated_state")))
                                    for i in range(plants)],
            "measurement_subscribers": [sorted(e.node_name for e in self.node
                                               .get_subscriptions_info_by_topic(
                                                   _topic(i, "measured_output")))
                                        for i in range(plants)]}


def _graph_complete(graph: Dict[str, List[List[str]]]) -> bool:
    return all(names and UNKNOWN_NODE not in names
               for lists in graph.values() for names in lists)


def _receive_main(spec_path: str) -> int:
    """
    Receive every plant's estimates until told to stop; write what arrived.

    Prints ``{"matched": true}`` once every estimate topic is matched and the graph knows
    every plant's shard, then reads commands on stdin: ``mark`` (the run starts: keep the
    ``/diagnostics`` from here on), ``stop`` (drain, write ``arrival_path``, a (plants,
    periods) int64 .npy, and ``receiver_path``, JSON of the graph and the diagnostics).
    """
    spec = json.loads(Path(spec_path).read_text())
    receiver = ShardReceiver(spec["plants"], spec["periods"], spec["dt_ns"], spec["depth"])
    try:
        deadline = time.monotonic() + spec["wait_timeout_s"]
        graph: Dict[str, List[List[str]]] = {}
        while receiver.matched() < spec["plants"] or not _graph_complete(graph):
            if time.monotonic() > deadline:
                print(json.dumps({"error": f"{receiver.matched()} of {spec['plants']} estimate "
                                           f"topics matched after {spec['wait_timeout_s']} s "
                                           f"(graph complete: {_graph_complete(graph)})"}),
                      flush=True)
                return 1
            receiver.spin_for(0.5)
            if receiver.matched() == spec["plants"]:
                graph = receiver.graph()
        print(json.dumps({"matched": True}), flush=True)
        first = 0
        while True:
            receiver.spin_for(0.05)
            if not select.select([sys.stdin], [], [], 0)[0]:
                continue
            command = sys.stdin.readline().strip()
            if command == "mark":
                first = len(receiver.diagnostics)
            elif command in ("stop", ""):  # '': stdin closed
                break
        receiver.spin_for(3.0, until=lambda: time.monotonic() - receiver.last_arrival > 1.0)
        np.save(spec["arrival_path"], receiver.arrival)
        Path(spec["receiver_path"]).write_text(json.dumps(
            {"graph": graph, "diagnostics": receiver.diagnostics[first:]}))
        print(json.dumps({"done": True}), flush=True)
    finally:
        receiver.close()
    return 0


# ---- the run, from the root namespace ----------------------------------------------------------
def _json_lines(path: Path) -> List[dict]:
    rows = []
    for line in path.read_text(errors="replace").splitlines() if path.exists() else []:
        if line.startswith("{"):
            try:
                rows.append(json.loads(line))
            except json.JSONDecodeError:
                pass
    return rows


def _wait_for_line(host: TwoHost, name: str, key: str, timeout: float,
                   alive: List[str]) -> dict:
    """Poll ``name``'s log for a JSON line with ``key`` (BenchError on error, exit, timeout)."""
    deadline = time.monotonic() + timeout
    while True:
        for row in _json_lines(host.logs[name]):
            if key in row:
                return row
            if "error" in row:
                raise BenchError(f"{name}: {row['error']}\n" + "\n".join(
                    f"--- {n} ---\n{host.log_tail(n)}" for n in alive))
        host.check_alive(alive + [name])
        if time.monotonic() > deadline:
            raise BenchError(f"no '{key}' from {name} within {timeout:.0f} s: discovery across "
                             "the veth failed?\n" + "\n".join(
                                 f"--- {n} ---\n{host.log_tail(n)}" for n in alive + [name]))
        time.sleep(0.1)


def udp_counters(host: TwoHost) -> Dict[str, Dict[str, int]]:
    """Each namespace's UDP counters (``/proc/net/snmp``: datagrams in/out, buffer errors)."""
    out = {}
    for side, ns in (("a", host.ns_a), ("b", host.ns_b)):
        snmp = run(["ip", "netns", "exec", ns, "cat", "/proc/net/snmp"])
        lines = [line.split() for line in snmp.splitlines() if line.startswith("Udp:")]
        out[side] = {k: int(v) for k, v in zip(lines[0][1:], lines[1][1:])}
    return out


def _send(host: TwoHost, name: str, command: str, close: bool = False) -> None:
    """Write ``command`` to child ``name``'s stdin (BenchError, with its log, if it is gone)."""
    proc = host.procs[name]
    try:
        proc.stdin.write(f"{command}\n".encode())
        proc.stdin.flush()
        if close:
            proc.stdin.close()
    except BrokenPipeError:
        raise BenchError(f"{name} exited ({proc.poll()}) before '{command}':\n"
                         + host.log_tail(name)) from None


def _figures(arrival: np.ndarray, table: np.ndarray, rate_hz: float, send_rate_per_plant: float,
             periods: int) -> dict:
    """Offered, sent, estimated per second, delivered, latency of a group of plants."""
    plants = arrival.shape[0]
    lat = latency_ms(arrival, table)
    sent = plants * (periods - 1)
    delivered = lat.size / max(sent, 1)
    q = np.percentile(lat, np.arange(101)) if lat.size else np.full(101, np.nan)
    return {"offered_msgs_per_s": plants * rate_hz, "sent": sent,
            "sent_msgs_per_s": plants * send_rate_per_plant,
            "received": int(lat.size), "delivered_fraction": delivered,
            "estimates_per_s": plants * send_rate_per_plant * delivered,
            "estimated_plants": int((arrival[:, 1:] != 0).any(axis=1).sum()),
            "latency_ms_p50": float(q[50]), "latency_ms_p99": float(q[99]),
            "latency_ms_max": float(q[100]),
            "latency_ms_quantiles": [round(float(v), 3) for v in q]}


def _saturated(r: dict) -> Optional[str]:
    """Why a run (or a shard) counts as saturated (fleet_dds's DELIVERED rule), or None."""
    if r["sent_msgs_per_s"] < DELIVERED * r["offered_msgs_per_s"]:
        return "the feeder did not keep its rate"
    if r["delivered_fraction"] < DELIVERED:
        return "estimates lost or late beyond the run"
    return None


def measure(host: TwoHost, plants: int, shards: int, args, config: Path, work: Path) -> dict:
    """
    Run one fleet size (module docstring); returns its figures, per shard and in total.

    Latencies in ms, rates in messages per second, CPU as a fraction of one core.
    """
    from nn_smo_ros.config import load_config

    cfg = load_config(config)
    dt_ns = int(round(cfg.dt * 1e9))
    periods = int(args.seconds * args.rate) + 1
    np.save(work / "y.npy", plant_outputs(config, periods))
    table = np.memmap(work / "table.bin", dtype=np.int64, mode="w+", shape=(periods,))
    table.flush()
    spec_path = work / "spec.json"
    spec_path.write_text(json.dumps({
        "plants": plants, "periods": periods, "rate_hz": args.rate, "dt_ns": dt_ns,
        "depth": args.depth, "names": list(cfg.plant.output_names),
        "y_path": str(work / "y.npy"), "table_path": str(work / "table.bin"),
        "arrival_path": str(work / "arrival.npy"), "receiver_path": str(work / "receiver.json"),
        "wait_timeout_s": args.startup_timeout}))
    specs = fleet_shard_specs(str(config), shards, plants)
    started = time.monotonic()
    nodes = []
    for s in specs:  # what launch/fleet_shards.launch.py starts, one process each, in B
        nodes.append(f"{plants}_{s.name}")
        host.start(nodes[-1], "b", executable(s.executable) + [
            "--ros-args", "--params-file", str(s.params_file), "-r", f"__node:={s.name}",
            *[a for k, v in s.parameters.items() for a in ("-p", f"{k}:={v}")],
            "-p", "qos.reliability:=reliable", "-p", f"qos.depth:={args.depth}",
            "-p", "observer.diagnostics_period:=1.0"])
    me = [sys.executable, str(Path(__file__).resolve())]
    recv_name, feed_name = f"{plants}_receiver", f"{plants}_feeder"
    receiver = host.start(recv_name, "a", me + ["receive", str(spec_path)],
                          stdin=subprocess.PIPE)
    _wait_for_line(host, recv_name, "matched", args.startup_timeout, nodes)
    feeder = host.start(feed_name, "a", me + ["feed", str(spec_path)], stdin=subprocess.PIPE)
    _wait_for_line(host, feed_name, "matched", args.startup_timeout, nodes + [recv_name])
    startup_s = time.monotonic() - started
    wanted = {k: host.env("a").get(k) for k in DDS_VARIABLES}
    used_by = {}
    for name in (recv_name, feed_name):  # the network rule: the rig's environment, as given
        used = _wait_for_line(host, name, "dds_environment", 10, nodes)["dds_environment"]
        used_by[name.split("_", 1)[1]] = used
        if used != wanted:
            raise BenchError(f"{name} runs with the DDS environment {used}, not {wanted}")
    time.sleep(1.0)  # as fleet_dds: let reliable matching settle on the writers' side
    watched = {n: host.procs[n].pid for n in nodes + [recv_name]}
    before = {n: (time.monotonic(), read_proc(pid)) for n, pid in watched.items()}
    c0, u0 = host.counters(), udp_counters(host)
    _send(host, recv_name, "mark")
    _send(host, feed_name, "go", close=True)
    while feeder.poll() is None:  # the run: the feeder exits after its last period
        host.check_alive(nodes + [recv_name])
        time.sleep(0.05)
    after = {n: (time.monotonic(), read_proc(pid)) for n, pid in watched.items()}
    c1, u1 = host.counters(), udp_counters(host)
    fed = [r for r in _json_lines(host.logs[feed_name]) if "sent" in r]
    if feeder.returncode != 0 or not fed:
        raise BenchError(f"the feeder failed ({feeder.returncode}):\n{host.log_tail(feed_name)}")
    fed = fed[-1]
    _send(host, recv_name, "stop", close=True)
    try:
        receiver.wait(60)
    except subprocess.TimeoutExpired:
        raise BenchError("the receiver did not finish:\n" + host.log_tail(recv_name)) from None
    if receiver.returncode != 0:
        raise BenchError(f"the receiver failed ({receiver.returncode}):\n"
                         + host.log_tail(recv_name))
    for n in nodes:
        host._stop(host.procs[n], 5.0)
    arrival = np.load(work / "arrival.npy")
    received = json.loads((work / "receiver.json").read_text())
    table = np.array(table)

    # The rate the feeder kept, per plant.
    per_plant_rate = periods_per_s(table)
    total = _figures(arrival, table, args.rate, per_plant_rate, periods)
    graph = received["graph"]
    rows = []
    for i, s in enumerate(specs):
        mine = np.arange(i, plants, shards)
        diag = [d for d in received["diagnostics"]
                if d["_status"].startswith(f"{s.name}:") and "plants" in d]
        last = diag[-1] if diag else {}
        node = f"{plants}_{s.name}"
        row = {"shard": s.parameters["fleet.shard"], "node": s.name,
               "plants": int(mine.size),
               "plants_served": [p for p, names in enumerate(graph["estimate_publishers"])
                                 if s.name in names],
               "plants_subscribed": [p for p, names in
                                     enumerate(graph["measurement_subscribers"])
                                     if s.name in names],
               **_figures(arrival[mine], table, args.rate, per_plant_rate, periods),
               "cpu_fraction": _cpu_fraction(before[node], after[node]),
               "rss_mb": (after[node][1] or {}).get("rss_mb", float("nan")),
               # the node's last report, since it started (its first, slower ticks included)
               **{f"node_tick_us_{q}": float(last.get(f"tick_compute_us_{q}", "nan"))
                  for q in ("median", "p99")},
               "node_plants": int(last.get("plants", 0)),
               "node_accepted": int(last.get("accepted", 0)),
               "node_batch_size_mean": float(last.get("batch_size_mean", "nan")),
               "node_rejected_total": int(last.get("rejected_total", 0)),
               "diagnostics_received": len(diag)}
        row["assignment_ok"] = (row["plants_served"] == row["plants_subscribed"]
                                == mine.tolist() and row["node_plants"] in (0, mine.size))
        row["saturated"] = _saturated(row)
        rows.append(row)
    delta = {k: {f: c1[k][f] - c0[k][f] for f in c0[k]} for k in c0}
    a_to_b, b_to_a = delta["veth_a"]["tx_bytes"], delta["veth_b"]["tx_bytes"]
    link = {"counters_delta": delta, "seconds": float(after[recv_name][0] - before[recv_name][0]),
            "a_to_b_bytes_per_sent_measurement": a_to_b / max(fed["sent"], 1),
            "b_to_a_bytes_per_received_estimate": b_to_a / max(total["received"], 1),
            # datagrams the kernel dropped for full socket buffers, per namespace
            "udp_delta": {side: {k: u1[side][k] - u0[side][k] for k in
                                 ("InDatagrams", "OutDatagrams", "InErrors", "RcvbufErrors",
                                  "SndbufErrors")} for side in u0}}
    link["a_to_b_mbit_per_s"] = a_to_b * 8e-6 / max(link["seconds"], 1e-9)
    link["b_to_a_mbit_per_s"] = b_to_a * 8e-6 / max(link["seconds"], 1e-9)
    # The check that the traffic really crossed the veth (no shared memory between hosts).
    link["traffic_check_passed"] = bool(
        total["received"] > 0
        and link["a_to_b_bytes_per_sent_measurement"] >= MIN_BYTES_PER_MESSAGE
        and link["b_to_a_bytes_per_received_estimate"] >= MIN_BYTES_PER_MESSAGE
        and delta["veth_b"]["rx_bytes"] >= 0.99 * a_to_b
        and delta["veth_a"]["rx_bytes"] >= 0.99 * b_to_a)
    result = {
        "plants": plants, "shards": shards, "rate_hz": args.rate, "seconds": args.seconds,
        "periods": periods, "startup_s": round(startup_s, 1), **total,
        "feeder_periods_over_budget": fed["periods_over_budget"],
        "feeder_period_publish_ms_p50": fed["period_publish_ms_p50"],
        "feeder_period_publish_ms_p99": fed["period_publish_ms_p99"],
        "cpu_fraction": {"feeder": fed["cpu_fraction_of_one_core"],
                         "receiver": _cpu_fraction(before[recv_name], after[recv_name]),
                         **{r["node"]: r["cpu_fraction"] for r in rows}},
        "link": link, "dds_environment_in_a": used_by, "shards_detail": rows}
    result["saturated"] = _saturated(result)
    return result


# ---- report -----------------------------------------------------------------------------------
HEADER = (f"{'plants':>6s} {'shard':>6s} {'offered/s':>10s} {'sent/s':>9s} {'est/s':>9s} "
          f"{'deliv.':>6s} {'lat p50':>8s} {'p99 ms':>8s} {'cpu':>5s} {'tick p50':>8s} "
          f"{'p99 µs':>8s} {'served':>7s}")


def print_run(r: dict) -> None:
    """Print one size: a line per shard, the total, CPU of A's processes and the link."""
    def line(plants: str, shard: str, x: dict, cpu: float, tick: tuple, served: str) -> str:
        return (f"{plants:>6s} {shard:>6s} {x['offered_msgs_per_s']:10.0f} "
                f"{x['sent_msgs_per_s']:9.0f} {x['estimates_per_s']:9.0f} "
                f"{x['delivered_fraction']:6.3f} {x['latency_ms_p50']:8.2f} "
                f"{x['latency_ms_p99']:8.2f} {cpu:5.2f} {tick[0]:8.0f} {tick[1]:8.0f} "
                f"{served:>7s}")
    for s in r["shards_detail"]:
        print(line(str(r["plants"]), s["shard"], s, s["cpu_fraction"],
                   (s["node_tick_us_median"], s["node_tick_us_p99"]),
                   f"{len(s['plants_served'])}{'' if s['assignment_ok'] else '!'}"))
    print(line(str(r["plants"]), "all", r, sum(r["cpu_fraction"].values()),
               (float("nan"), float("nan")), str(sum(len(s["plants_served"])
                                                     for s in r["shards_detail"]))))
    link, cpu = r["link"], r["cpu_fraction"]
    print(f"{'':6s} A: feeder cpu {cpu['feeder']:.2f}, receiver cpu {cpu['receiver']:.2f}, "
          f"{r['feeder_periods_over_budget']} periods over budget; veth A->B "
          f"{link['a_to_b_mbit_per_s']:.2f} Mbit/s "
          f"({link['a_to_b_bytes_per_sent_measurement']:.0f} B/measurement), B->A "
          f"{link['b_to_a_mbit_per_s']:.2f} Mbit/s "
          f"({link['b_to_a_bytes_per_received_estimate']:.0f} B/estimate), UDP receive "
          f"buffer drops A {link['udp_delta']['a']['RcvbufErrors']}, "
          f"B {link['udp_delta']['b']['RcvbufErrors']}; traffic check "
          f"{'passed' if link['traffic_check_passed'] else 'FAILED'}; start-up "
          f"{r['startup_s']:.1f} s; {r['saturated'] or 'not saturated'}", flush=True)


def plot(runs: List[dict], path: Path) -> None:
    """Messages per second against the fleet size; the latency distribution per shard."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(10, 4.2))
    n = [r["plants"] for r in runs]
    ax0.plot(n, [r["offered_msgs_per_s"] for r in runs], "k:", marker=".",
             label="offered (N × rate)")
    ax0.plot(n, [r["sent_msgs_per_s"] for r in runs], "s-", label="sent by the feeder (A)")
    ax0.plot(n, [r["estimates_per_s"] for r in runs], "o-", label="estimates back in A")
    for j, s in enumerate(runs[0]["shards_detail"]):
        ax0.plot(n, [r["shards_detail"][j]["estimates_per_s"] for r in runs], "x--", lw=0.8,
                 label=f"estimates of shard {s['shard']}")
    if len(runs) > 1:
        ax0.set_xscale("log")
        ax0.set_yscale("log")
    ax0.set_xlabel("plants (whole fleet)")
    ax0.set_ylabel("messages per second")
    ax0.set_title(f"{runs[0]['shards']} shards in B, sensors in A", fontsize=10)
    ax0.grid(True, which="both", alpha=0.3)
    ax0.legend(fontsize=7)
    last = runs[-1]
    for s in last["shards_detail"]:
        q = np.asarray(s["latency_ms_quantiles"], dtype=float)
        if np.isfinite(q).any():
            ax1.plot(q, np.arange(101), lw=1.0, label=f"shard {s['shard']}")
    ax1.set_xscale("log")
    ax1.set_xlabel("estimate latency from the feeder's period start (ms)")
    ax1.set_ylabel("percentile")
    save_figure(fig, ax1, path, f"Round trip A -> B -> A, {last['plants']} plants")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--plants", type=int, default=1000, help="plants in the whole fleet")
    parser.add_argument("--shards", type=int, default=2, help="fleet_observer_node processes")
    parser.add_argument("--sizes", type=int, nargs="+", metavar="PLANTS",
                        help="several fleet sizes (whole fleet) in one run, instead of --plants")
    parser.add_argument("--seconds", type=float, default=10.0, help="publishing per size")
    parser.add_argument("--rate", type=float, default=100.0, help="Hz per plant")
    parser.add_argument("--depth", type=int, default=100, help="reliable history, every hop")
    parser.add_argument("--config", default="config/sin_cos_oscillator.yaml")
    parser.add_argument("--startup-timeout", type=float, default=240.0,
                        help="for the shards, the receiver and the feeder to match (s)")
    parser.add_argument(
        "--out", type=Path, default=Path("benchmark_output"),
        help="where the JSON and the figure go (docs/benchmarks: the committed ones)")
    parser.add_argument("--keep-logs", type=Path, help="copy the processes' logs here")
    parser.add_argument("--check", action="store_true",
                        help="only say whether this machine can run the benchmark")
    args = parser.parse_args()
    sizes = args.sizes or [args.plants]
    if args.shards < 1 or min(sizes) < args.shards:
        parser.error(f"every fleet size needs at least one plant per shard ({args.shards})")
    if args.rate <= 0 or args.seconds * args.rate < 2 or args.depth < 1:
        parser.error(f"--rate {args.rate:g} Hz for --seconds {args.seconds:g} gives "
                     f"{args.seconds * args.rate:g} periods and --depth is {args.depth}: "
                     "expected a positive rate, at least 2 periods and a depth of at least 1")
    config = Path(args.config) if Path(args.config).is_absolute() else REPO / args.config
    if not config.exists():
        parser.error(f"config not found: {config}")

    stop = checked_machine(NAME, args.check, HINT)
    if stop is not None:
        return stop

    workdir = Path(tempfile.mkdtemp(prefix=f"{NAME}_"))
    host = TwoHost(workdir, "auto")  # no impairment is ever set on the link
    started, report_machine = time.time(), machine()
    runs: List[dict] = []  # kept as they come: a failure at a larger size keeps the smaller
    rig: Dict[str, object] = {}

    def sizes_run() -> None:
        rig["stale"] = cleanup_stale()
        rig["isolation"] = host.setup()
        print(f"namespaces {host.ns_a} ({host.addr_a}, feeder + receiver) <-> {host.ns_b} "
              f"({host.addr_b}, {args.shards} shards)\n{HEADER}", flush=True)
        for plants in sizes:
            work = workdir / f"size_{plants}"
            work.mkdir()
            runs.append(measure(host, plants, args.shards, args, config, work))
            print_run(runs[-1])

    _, code, teardown = run_in_rig(NAME, host, workdir, sizes_run, args.keep_logs, "*.log")
    if not runs:
        return code

    saturated = next((r["plants"] for r in runs if r["saturated"]), None)
    print(f"saturates at: {f'{saturated} plants' if saturated else 'none of the sizes run'} "
          f"(below {DELIVERED:.0%} of what was offered sent, or of what was sent estimated)")
    report = {
        "benchmark": f"{args.shards} fleet_observer_node shards in namespace B, feeder and "
                     "receiver in namespace A, over one veth",
        "command": f"sudo .venv/bin/python benchmarks/{NAME}.py " + " ".join(sys.argv[1:]),
        "machine": report_machine, "config": args.config,
        "executor": os.environ.get("NN_SMO_BENCH_EXECUTOR", "events"),
        "qos": {"reliability": "reliable", "depth": args.depth},
        "runs": runs, "saturates_at_plants": saturated, "delivered_threshold": DELIVERED,
        "namespaces": [host.ns_a, host.ns_b], "veth": [host.veth_a, host.veth_b],
        "addresses": [f"{host.addr_a}/30", f"{host.addr_b}/30"],
        "ros_domain_id": host.domain_id,
        "dds_environment": {k: host.env("a")[k] for k in
                            ("ROS_AUTOMATIC_DISCOVERY_RANGE", "FASTDDS_BUILTIN_TRANSPORTS",
                             "RMW_IMPLEMENTATION")},
        "static_peers": {"a": host.addr_b, "b": host.addr_a},
        "isolation": rig.get("isolation", {}), "stale_namespaces_removed": rig.get("stale", []),
        "teardown": teardown,
        "load_average_after": list(os.getloadavg()), "wall_seconds": time.time() - started,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    dump_json(report, args.out / f"{NAME}.json")
    plot(runs, args.out / f"{NAME}.png")
    print(f"written {args.out / f'{NAME}.json'} and {args.out / f'{NAME}.png'}")
    if not all(r["link"]["traffic_check_passed"] for r in runs):
        print(f"{NAME}: the traffic check FAILED (link in the JSON)", file=sys.stderr)
        return code or 1
    return code


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] in ("feed", "receive"):
        os.environ.update(_RIG_ENV)  # the rig's DDS environment, before rclpy starts
        print(json.dumps({"dds_environment": {k: os.environ.get(k) for k in DDS_VARIABLES}}),
              flush=True)
        sys.exit((_feeder_main if sys.argv[1] == "feed" else _receive_main)(sys.argv[2]))
    sys.exit(main())
