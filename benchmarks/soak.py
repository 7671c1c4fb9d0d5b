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
Soak: ``observer_node`` fed at 1 kHz for 10 minutes: loss, tick-cost drift, memory (issue 7).

The publisher sends ``sensor_msgs/JointState`` measurements of the configured plant
(simulated from ``simulation.x0``, stamped ``k * dt``: 10x faster than real time at
dt = 0.01 s) to the installed ``observer_node`` with the shipped config; this process
receives every estimate, checks it is finite and of the state's size, and records the
observer's ``/diagnostics`` (per-tick compute median / p99 over its last 2000 ticks) and
its VmRSS from ``/proc/<pid>/status`` every ``--sample-period`` seconds. Same process
layout, QoS and code as ``benchmarks/latency.py`` (``benchmarks/_ros_bench.py``).

    .venv/bin/python benchmarks/soak.py [--duration 600] [--window 60] [--out docs/benchmarks]

Prints one line per window (published, lost, latency p50 / p99, tick cost, RSS) and the
verdicts against issue 7 (no loss; last window's tick cost not above the first's by more
than the noise; RSS growth after the warm-up < 5 MB), and writes ``soak.json.gz`` and
``soak.png`` (tick cost, RSS and latency over time) in ``--out``.
"""
from __future__ import annotations

import os

# Network rule, before anything imports rclpy: DDS on loopback, a domain of our own.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ["ROS_DOMAIN_ID"] = str(1 + os.getpid() % 100)

import argparse  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _ros_bench as rb  # noqa: E402

from nn_smo_ros.results_file import dump_json  # noqa: E402

RSS_LIMIT_MB = 5.0      # issue 7: resident memory growth under 5 MB
DRIFT_LIMIT = 1.25      # tick-cost drift tolerated as noise on a shared 2-core machine


def figure(report: dict, path: Path) -> None:
    """Per-tick cost, RSS and per-window latency over time, as a PNG."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    diag, mem, win = report["series"]["diagnostics"], report["series"]["memory"], report["windows"]
    fig, axes = plt.subplots(3, 1, figsize=(9, 8.5), sharex=True)
    ax = axes[0]
    ax.plot([d["t_s"] for d in diag], [d["tick_us_median"] for d in diag], ".-", ms=3,
            label="median (last 2000 ticks)")
    ax.plot([d["t_s"] for d in diag], [d["tick_us_p99"] for d in diag], ".-", ms=3,
            label="p99 (last 2000 ticks)")
    ax.set_ylabel("observer tick compute (µs)")
    ax.set_ylim(bottom=0)
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(f"observer_node soak: {report['rate_hz']:g} Hz for {report['duration_s']:g} s, "
                 f"{report['config']} ({report['overall']['lost']} of "
                 f"{report['overall']['published']} lost)", fontsize=10)
    ax = axes[1]
    ax.plot([m["t_s"] for m in mem], [m["rss_mb"] for m in mem], ".-", ms=3)
    ax.axvline(report["warmup_s"], color="grey", ls=":", label="end of warm-up")
    g = report["memory"]
    ax.set_ylabel("observer VmRSS (MB)")
    ax.legend(loc="lower right", fontsize=8)
    ax.text(0.01, 0.06, f"growth after warm-up {g['growth_mb']:+.2f} MB "
            f"({g['slope_mb_per_min_first_to_last']:+.3f} MB/min)", transform=ax.transAxes,
            fontsize=8, va="bottom")
    ax = axes[2]
    edges = [win[0]["t_start_s"]] + [w["t_end_s"] for w in win]
    for key, label, alpha in (("p50_ms", "p50", 1.0), ("p99_ms", "p99", 1.0),
                              ("max_ms", "max", 0.5)):
        ax.stairs([w[key] for w in win], edges, baseline=None, label=label, alpha=alpha, lw=1.5)
    ax.set_yscale("log")
    ax.set_ylabel(f"end-to-end latency per {report['window_s']:g} s (ms)")
    ax.set_xlabel("time since the first measurement (s, wall)")
    ax.legend(loc="upper right", fontsize=8)
    for a in axes:
        a.grid(alpha=0.3)
    fig.tight_layout()
    from nn_smo_ros.plotting import write_png  # the package's compact palette PNG
    write_png(fig, path)
    plt.close(fig)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--duration", type=float, default=600.0, help="seconds (default 600)")
    parser.add_argument("--window", type=float, default=60.0,
                        help="seconds per window (default 60)")
    parser.add_argument("--warmup", type=float, default=10.0,
                        help="seconds before the memory and tick-cost references (default 10)")
    parser.add_argument("--rate", type=float, default=1000.0, help="publication rate, Hz")
    parser.add_argument("--depth", type=int, default=1000, help="QoS history depth on every hop")
    parser.add_argument("--sample-period", type=float, default=2.0,
                        help="VmRSS sampling period, s")
    parser.add_argument("--config", type=Path, default=rb.DEFAULT_CONFIG)
    parser.add_argument(
        "--out", type=Path, default=Path("benchmark_output"),
        help="where the JSON and the figures go (docs/benchmarks: the committed ones)")
    parser.add_argument("--logs", type=Path, default=None, help="keep the nodes' logs here")
    args = parser.parse_args()
    if (not 0 < args.window <= args.duration
            or not 0 <= args.warmup < args.duration - args.window / 2):
        parser.error("need 0 < --window <= --duration and a --warmup well inside the run")

    env = rb.bench_environment()
    print(f"soak: observer_node at {args.rate:g} Hz for {args.duration:g} s, windows of "
          f"{args.window:g} s, config {args.config.name}, domain {env['ROS_DOMAIN_ID']}",
          flush=True)
    report = rb.soak(args.config, args.duration, args.window, args.warmup, args.rate, args.depth,
                     args.sample_period, env=env, log_dir=args.logs)

    print(f"{'window (s)':>13s} {'published':>9s} {'lost':>5s} {'p50 ms':>7s} {'p99 ms':>7s} "
          f"{'max ms':>7s} {'tick med µs':>11s} {'tick p99 µs':>11s} {'RSS MB':>7s} {'CPU':>5s}")
    for w in report["windows"]:
        print(f"{w['t_start_s']:6.0f}-{w['t_end_s']:<6.0f} {w['published']:9d} {w['lost']:5d} "
              f"{w['p50_ms']:7.3f} {w['p99_ms']:7.2f} {w['max_ms']:7.1f} "
              f"{w['tick_us_median']:11.0f} "
              f"{w['tick_us_p99']:11.0f} {w['rss_mb_end']:7.1f} "
              f"{100 * w['observer_cpu_fraction']:4.0f}%")
    o, m, d, p = report["overall"], report["memory"], report["tick_drift"], report["publisher"]
    print(f"publisher: {p['achieved_rate_hz']:.1f} Hz achieved (interval p99 "
          f"{p['interval_us_p99']:.0f} µs, {p['resyncs']} resyncs), CPU "
          f"{p['cpu_fraction_of_one_core']:.2f} of a core; receiver CPU "
          f"{report['receiver_cpu_fraction_of_one_core']:.2f} ({report['receiver_executor']})")
    if report["last_diagnostics"]:
        ld = report["last_diagnostics"]
        print(f"observer's last /diagnostics: accepted {ld['accepted']}, rejected "
              f"{ld['rejected_total']}, events {ld['events']}")
    verdicts = {
        "observer stayed up": report["observer_exit_status_at_end"] is None,
        "every estimate finite and of the state's size": o["bad_estimates"] == 0,
        "no message lost": o["lost"] == 0 and o["published"] > 0,
        f"tick cost drift <= {DRIFT_LIMIT}x": d["ratio_final_over_reference"] <= DRIFT_LIMIT,
        f"RSS growth after warm-up < {RSS_LIMIT_MB:g} MB": m["growth_mb"] < RSS_LIMIT_MB,
    }
    report["verdicts"] = verdicts
    print(f"lost {o['lost']} of {o['published']}; latency p50 {o['p50_ms']:.3f} ms, p99 "
          f"{o['p99_ms']:.2f} ms, max {o['max_ms']:.1f} ms; {o['bad_estimates']} bad estimates")
    print(f"tick cost median: {d['reference_tick_us_median']:.0f} µs in the first window after "
          f"warm-up, {d['final_tick_us_median']:.0f} µs in the last "
          f"(x{d['ratio_final_over_reference']:.2f})")
    print(f"VmRSS: {m.get('rss_mb_at_warmup', float('nan')):.1f} MB at t = "
          f"{m.get('t_warmup_sample_s', float('nan')):.0f} s -> "
          f"{m.get('rss_mb_end', float('nan')):.1f}"
          f" MB at the end: {m['growth_mb']:+.2f} MB ({m['slope_mb_per_min_first_to_last']:+.3f} "
          f"MB/min first to last, {m.get('slope_mb_per_min_least_squares', float('nan')):+.3f} "
          f"least squares)")
    for name, ok in verdicts.items():
        print(f"  {'PASS' if ok else 'MISS'}  {name}")
    # Compressed: the full series are a tenth of their indented JSON.
    saved = dump_json(report, args.out / "soak.json.gz")
    figure(report, args.out / "soak.png")
    print(f"written {saved} and {args.out / 'soak.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
