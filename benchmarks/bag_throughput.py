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
Recording throughput: the highest message rate ``bag_recorder`` keeps without loss.

A publisher in this process sends ``sensor_msgs/JointState`` messages (reliable, keep
last 1000, like the observer's estimates) at a fixed rate for a few seconds to a
``bag_recorder`` process; the bag is then read back and its messages counted against the
ones sent. The rate doubles until messages are lost. DDS stays on loopback in a domain of
this process's own.

    .venv/bin/python benchmarks/bag_throughput.py [--seconds 5] [--out docs/benchmarks]

Prints one line per rate and writes ``bag_throughput.json`` in ``--out``.
"""
from __future__ import annotations

import argparse
import platform
import signal
import sys
import tempfile
import time
from pathlib import Path

from nn_smo_ros.nodes.collector import ros_environment, start_node

ENV = ros_environment()  # before rclpy starts

import rclpy  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from nn_smo_ros.bag import BagReader  # noqa: E402
from nn_smo_ros.results_file import dump_json  # noqa: E402


def run_rate(node, rate: float, seconds: float, folder: Path, log: Path) -> dict:
    bag = folder / f"rate_{int(rate)}"
    topic = f"/bench_{int(rate)}"
    proc = start_node("bag_recorder", ["-p", f'recorder.output:="{bag}"',
                                       "-p", f'recorder.topics:=["{topic}"]'], ENV, log)
    pub = node.create_publisher(JointState, topic, QoSProfile(
        depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    deadline = time.monotonic() + 30
    while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    time.sleep(1.0)  # let discovery settle on the recorder's side too
    msg = JointState(name=["x1", "x2"], position=[0.0, 0.0])
    n = int(rate * seconds)
    start = time.perf_counter()
    for k in range(n):
        target = start + k / rate
        while time.perf_counter() < target:
            pass
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k, 1000)[0], (k % 1000) * 1_000_000
        msg.position = [float(k), 0.0]
        pub.publish(msg)
    sent_for = time.perf_counter() - start
    time.sleep(2.0)  # drain
    proc.send_signal(signal.SIGINT)
    proc.wait(30)
    node.destroy_publisher(pub)
    recorded = BagReader([bag]).topics.get(topic)
    got = recorded.count if recorded else 0
    return {"rate_hz": rate, "sent": n, "recorded": got, "lost": n - got,
            "achieved_send_rate_hz": n / sent_for}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--start-rate", type=float, default=500.0)
    parser.add_argument("--max-rate", type=float, default=32000.0)
    parser.add_argument(
        "--out", type=Path, default=Path("benchmark_output"),
        help="where the JSON and the figures go (docs/benchmarks: the committed ones)")
    args = parser.parse_args()
    rclpy.init()
    node = rclpy.create_node("bag_throughput_bench")
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        rate = args.start_rate
        while rate <= args.max_rate:
            r = run_rate(node, rate, args.seconds, Path(tmp), Path(tmp) / f"rec_{int(rate)}.log")
            results.append(r)
            print(f"{r['rate_hz']:8.0f} msg/s for {args.seconds:g} s: sent {r['sent']}, "
                  f"recorded {r['recorded']}, lost {r['lost']} "
                  f"(publisher reached {r['achieved_send_rate_hz']:.0f} msg/s)", flush=True)
            if r["lost"] > 0 or r["achieved_send_rate_hz"] < 0.95 * rate:
                break
            rate *= 2
    node.destroy_node()
    rclpy.shutdown()
    lossless = [r["rate_hz"] for r in results if r["lost"] == 0]
    summary = {"benchmark": "bag_recorder throughput",
               "message": "sensor_msgs/JointState, 2 values",
               "qos": "reliable, keep last 1000", "seconds_per_rate": args.seconds,
               "max_lossless_rate_hz": max(lossless) if lossless else 0.0,
               "results": results, "machine": platform.platform(),
               "cpus": __import__("os").cpu_count(), "python": sys.version.split()[0]}
    print(f"highest rate without loss: {summary['max_lossless_rate_hz']:.0f} msg/s")
    args.out.mkdir(parents=True, exist_ok=True)
    dump_json(summary, args.out / "bag_throughput.json")
    print(f"written {args.out / 'bag_throughput.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
