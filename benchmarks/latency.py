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
End-to-end latency through ``observer_node``, side by side with a no-op relay (issue 7).

A measurement's publication -> the estimate's arrival at a subscriber, at 1 kHz, for the
observer (the installed ``observer_node`` with the shipped config) and for the relay
(``benchmarks/relay_node.py``: same message types, same QoS, same executor loop, no work)
in the same run and the same process layout:

    publisher process --measured_output--> node process --estimated_state--> receiver process
    (this script's subprocess)             (observer or relay)               (this script)

Both nodes run for the whole benchmark, each in its own namespace; the publisher
alternates between them in blocks of ``--block`` seconds in ABBA order (relay, observer,
observer, relay, ...), after a ``--warmup`` block each that is not counted, so that slow
drifts of the shared machine's load hit both alike. Stamps are ``k * dt`` of the model
(dt = 0.01 s): at 1 kHz wall rate the sensor's time runs 10x faster than real time (the
observer refuses stamps closer than dt/2). Latency = arrival - publication, both
``time.monotonic_ns()`` on this host; loss = published - received. QoS: reliable on every
hop, keep last ``--depth``. Each node gets ``--duration`` seconds of measured traffic.

    .venv/bin/python benchmarks/latency.py [--duration 60] [--block 10] [--runs 5] \
        [--out docs/benchmarks]

Prints p50 / p99 / p99.9 / max (ms) and loss per node, the p99 ratio observer/relay and
PASS/MISS against issue 7's target (p99 within 1.3x of the relay's and nothing lost) and
the CPU ratio against issue 20's (at most 1.5x), and writes ``latency.json`` in ``--out``
(the last run); with ``--runs`` N > 1 also ``latency_runs.json``, every run's figures and
how many of the N meet each target.
"""
from __future__ import annotations

import os

# Network rule, before anything imports rclpy: DDS on loopback, a domain of our own.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ["ROS_DOMAIN_ID"] = str(1 + os.getpid() % 100)

import argparse  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _ros_bench as rb  # noqa: E402

from nn_smo_ros.results_file import dump_json  # noqa: E402

TARGET_RATIO = 1.3  # issue 7: observer p99 within 1.3x of the relay's
CPU_TARGET_RATIO = 1.5  # issue 20: the observer's CPU at most 1.5x the relay's


def schedule(duration_s: float, block_s: float, warmup_s: float, rate_hz: float) -> list:
    """Warm-up (relay, observer), then ABBA rounds of blocks; target 0 = relay, 1 = observer."""
    blocks = [{"target": 0, "n": int(warmup_s * rate_hz), "kind": "warmup"},
              {"target": 1, "n": int(warmup_s * rate_hz), "kind": "warmup"}]
    rounds = max(1, math.ceil(duration_s / block_s - 1e-9))
    per_block = [block_s] * rounds
    per_block[-1] = duration_s - block_s * (rounds - 1)
    for i, seconds in enumerate(per_block):
        order = (0, 1) if i % 2 == 0 else (1, 0)
        for target in order:
            blocks.append({"target": target, "n": int(round(seconds * rate_hz)),
                           "kind": "measure"})
    return [b for b in blocks if b["n"] > 0]


def one_run(args, env) -> dict:
    """Run the benchmark once (the module docstring); print its table, return its report."""
    labels = ["relay", "observer"]
    blocks = schedule(args.duration, args.block, args.warmup, args.rate)
    info = rb.machine()
    print(f"latency: {args.duration:g} s per node at {args.rate:g} Hz in {args.block:g} s ABBA "
          f"blocks, config {args.config.name}, domain {env['ROS_DOMAIN_ID']}, load "
          f"{info['load_average_at_start'][0]:.2f}", flush=True)
    r = rb.run(args.config, labels, blocks, rate_hz=args.rate, depth=args.depth, env=env,
               log_dir=args.logs)

    load_end = list(os.getloadavg())
    info["load_average_at_end"] = load_end
    report = {"benchmark": "end-to-end latency measured_output -> estimated_state, "
                           "observer_node vs no-op relay",
              "layout": "publisher subprocess -> node process -> receiver (benchmark process); "
                        "separate processes so publishing and receiving share no GIL",
              "interleaving": f"both nodes up throughout; ABBA blocks of {args.block:g} s "
                              f"after {args.warmup:g} s warm-up each (not counted)",
              "config": args.config.name, "rate_hz": args.rate,
              "duration_s_per_node": args.duration,
              "qos": f"reliable, keep last {args.depth}, volatile (all hops)",
              "clock": "time.monotonic_ns (CLOCK_MONOTONIC, same host)",
              "machine": info, "nodes": {}, "blocks": []}
    for i, label in enumerate(labels):
        fig = rb.target_figures(r, i)
        warm = rb.target_figures(r, i, kinds=("warmup",))
        rec = r.received[label]
        mine = [b for b in r.blocks if b["target"] == i and b["kind"] == "measure"]
        warm_blocks = [b for b in r.blocks if b["target"] == i and b["kind"] == "warmup"]
        active_s = sum(b["n"] for b in mine + warm_blocks) / args.rate
        s = r.samples[label]
        fig.update({
            "warmup_published": warm["published"], "warmup_lost": warm["lost"],
            "duplicates": rec.duplicates, "bad_estimates": rec.bad,
            "unsolicited": rec.unsolicited, "out_of_range": rec.out_of_range,
            "achieved_rate_hz_min": min(b["achieved_rate_hz"] for b in mine),
            "publish_interval_us_p99_max": max(b["interval_us_p99"] for b in mine),
            "publisher_resyncs": sum(b["resyncs"] for b in mine),
            "node_cpu_fraction_while_fed": ((s[-1]["cpu_s"] - s[0]["cpu_s"]) / active_s
                                            if len(s) > 1 else float("nan")),
            "node_rss_mb_end": s[-1]["rss_mb"] if s else float("nan"),
            "exit_status_at_end": r.exits[label],
            "startup": rb.startup_line(r.logs.get(label, "")),
        })
        report["nodes"][label] = fig
    for b in r.blocks:
        t_range = (int(r.pub_ns[b["target"], b["k0"]]),
                   int(r.pub_ns[b["target"], b["k0"] + b["n"] - 1]) + 1)
        f = rb.target_figures(r, b["target"], kinds=(b["kind"],), t_range_ns=t_range)
        report["blocks"].append({"node": labels[b["target"]], "kind": b["kind"], "n": b["n"],
                                 "achieved_rate_hz": b["achieved_rate_hz"],
                                 "lost": f["lost"], "p50_ms": f["p50_ms"], "p99_ms": f["p99_ms"],
                                 "max_ms": f["max_ms"]})
    diag = rb.diagnostics_series(r, 0)
    if diag:
        report["observer_diagnostics_last"] = diag[-1]
    report["publisher_cpu_fraction_of_one_core"] = r.publisher["cpu_fraction_of_one_core"]
    report["receiver_cpu_fraction_of_one_core"] = r.receiver_cpu_fraction
    obs, rel = report["nodes"]["observer"], report["nodes"]["relay"]
    ratio = obs["p99_ms"] / rel["p99_ms"]
    passed = ratio <= TARGET_RATIO and obs["lost"] == 0 and obs["published"] > 0
    report["p99_ratio_observer_over_relay"] = ratio
    report["cpu_ratio_observer_over_relay"] = (obs["node_cpu_fraction_while_fed"]
                                               / rel["node_cpu_fraction_while_fed"])
    report["target"] = f"observer p99 <= {TARGET_RATIO} x relay p99 and no message lost"
    report["result"] = "PASS" if passed else "MISS"

    print(f"{'node':9s} {'published':>9s} {'received':>9s} {'lost':>5s} {'p50 ms':>7s} "
          f"{'p99 ms':>7s} {'p99.9 ms':>8s} {'max ms':>7s} {'rate Hz':>8s} {'node CPU':>8s}")
    for label in labels:
        f = report["nodes"][label]
        print(f"{label:9s} {f['published']:9d} {f['received']:9d} {f['lost']:5d} "
              f"{f['p50_ms']:7.3f} {f['p99_ms']:7.3f} {f['p999_ms']:8.3f} {f['max_ms']:7.2f} "
              f"{f['achieved_rate_hz_min']:8.1f} {100 * f['node_cpu_fraction_while_fed']:7.0f}%")
    print("per block (p99 ms): " + ", ".join(
        f"{b['node'][0]}{b['p99_ms']:.2f}" for b in report["blocks"] if b["kind"] == "measure"))
    if "observer_diagnostics_last" in report:
        d = report["observer_diagnostics_last"]
        print("observer /diagnostics (last 2000 ticks): "
              f"compute median {d['tick_us_median']:.0f} µs, "
              f"p99 {d['tick_us_p99']:.0f} µs, events {d['events']}")
    print(f"benchmark's own CPU (fraction of one core): publisher "
          f"{report['publisher_cpu_fraction_of_one_core']:.2f}, receiver "
          f"{report['receiver_cpu_fraction_of_one_core']:.2f}")
    for label in labels:
        f = report["nodes"][label]
        if (f["bad_estimates"] or f["duplicates"] or f["unsolicited"] or f["out_of_range"]
                or f["exit_status_at_end"] is not None):
            print(f"WARNING {label}: {f['bad_estimates']} bad estimates, {f['duplicates']} "
                  f"duplicates, {f['unsolicited'] + f['out_of_range']} estimates for stamps "
                  f"never sent, exit status {f['exit_status_at_end']}")
    print(f"p99 observer / relay = {ratio:.2f} (target <= {TARGET_RATIO}), observer lost "
          f"{obs['lost']}: {report['result']}; CPU observer / relay = "
          f"{report['cpu_ratio_observer_over_relay']:.2f} (target <= {CPU_TARGET_RATIO})")
    return report


def run_summary(report: dict) -> dict:
    """Return one run's verdicts and each node's p50, p99, loss and CPU (latency_runs.json)."""
    out = {k: report[k] for k in ("result", "p99_ratio_observer_over_relay",
                                  "cpu_ratio_observer_over_relay")}
    for label in ("relay", "observer"):
        node = report["nodes"][label]
        out[label] = {k: node[k] for k in ("p50_ms", "p99_ms", "lost",
                                           "node_cpu_fraction_while_fed")}
    out["load_average_at_start"] = report["machine"]["load_average_at_start"]
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0,
                        help="measured seconds per node (default 60)")
    parser.add_argument("--block", type=float, default=10.0,
                        help="seconds per alternating block (default 10)")
    parser.add_argument("--warmup", type=float, default=2.0,
                        help="uncounted seconds per node before the first block (default 2)")
    parser.add_argument("--rate", type=float, default=1000.0, help="publication rate, Hz")
    parser.add_argument("--depth", type=int, default=1000, help="QoS history depth on every hop")
    parser.add_argument("--config", type=Path, default=rb.DEFAULT_CONFIG)
    parser.add_argument(
        "--out", type=Path, default=Path("benchmark_output"),
        help="where the JSON and the figures go (docs/benchmarks: the committed ones)")
    parser.add_argument("--logs", type=Path, default=None, help="keep the nodes' logs here")
    parser.add_argument("--runs", type=int, default=1,
                        help="runs in a row (issue 20: 5); with more than one, latency_runs.json "
                             "holds each run's figures and the counts that pass")
    args = parser.parse_args()
    if args.duration <= 0 or args.block <= 0 or args.rate <= 0 or args.runs < 1:
        parser.error("--duration, --block and --rate must be > 0, --runs at least 1")

    env = rb.bench_environment()
    reports = []
    for run in range(args.runs):
        if args.runs > 1:
            print(f"--- run {run + 1} of {args.runs}", flush=True)
        reports.append(one_run(args, env))
    args.out.mkdir(parents=True, exist_ok=True)
    dump_json(reports[-1], args.out / "latency.json")
    print(f"written {args.out / 'latency.json'}")
    if args.runs > 1:
        passed = sum(r["result"] == "PASS" for r in reports)
        cpu_ok = sum(r["cpu_ratio_observer_over_relay"] <= CPU_TARGET_RATIO for r in reports)
        series = {"runs": [run_summary(r) for r in reports], "passed": passed,
                  "cpu_within_target": cpu_ok, "of": len(reports),
                  "machine": reports[0]["machine"]}
        dump_json(series, args.out / "latency_runs.json")
        print(f"{passed} of {len(reports)} runs PASS the p99 target, {cpu_ok} of {len(reports)} "
              f"keep the observer's CPU within {CPU_TARGET_RATIO}x the relay's; written "
              f"{args.out / 'latency_runs.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
