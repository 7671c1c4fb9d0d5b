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
A small rclpy collector for ``benchmarks/two_host.py``: one per network namespace.

Subscribes to JointState topics (and optionally ``/diagnostics``) and appends one JSON
line per message to ``--out``::

    {"topic": "measured_output", "stamp": <header stamp, ns>, "src": <ns>, "recv": <ns>,
     "arrival": <ns>, "v": [values]}
    {"topic": "/diagnostics", "stamp": ..., "arrival": ..., "level": 0|1|2|3,
     "message": "...", "values": {key: value}}

Times are the host's CLOCK_REALTIME in ns: ``src`` is the DDS source timestamp (taken by
the publisher's middleware when it wrote the sample), ``recv`` the DDS reception timestamp
(taken by this process's middleware when the sample arrived, before any Python runs) and
``arrival`` when this Python callback ran. All network namespaces of one host share that
clock, so times taken in two namespaces can be subtracted.
The file is flushed every 0.2 s (so the caller can watch it) and on SIGINT/SIGTERM.
It runs inside a namespace (``ip netns exec NS python _netns_collector.py ...``) with the
DDS environment the caller set; it never chooses its own.

    --topic NAME:QOS   QOS is best_effort (matches any publisher) or reliable; repeatable
"""
from __future__ import annotations

import argparse
import json
import signal
import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import ExternalShutdownException
from rclpy.signals import SignalHandlerOptions
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState


def _qos(reliability: str, depth: int = 1000) -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth, durability=DurabilityPolicy.VOLATILE,
        reliability=(ReliabilityPolicy.RELIABLE if reliability == "reliable"
                     else ReliabilityPolicy.BEST_EFFORT))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--out", required=True, help="JSON-lines file to append to")
    parser.add_argument("--name", default="two_host_collector", help="node name")
    parser.add_argument("--topic", action="append", default=[], help="NAME:QOS (repeatable)")
    parser.add_argument("--diagnostics", action="store_true", help="also record /diagnostics")
    args = parser.parse_args()
    out = open(args.out, "a", buffering=1 << 16)

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)  # ours flush the file
    node = rclpy.create_node(args.name)

    def on_joint_state(topic: str):
        def callback(msg: JointState, info) -> None:
            arrival = time.time_ns()  # first thing: the arrival time is what is measured
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            out.write(json.dumps({"topic": topic, "stamp": stamp,
                                  "src": info["source_timestamp"],
                                  "recv": info["received_timestamp"], "arrival": arrival,
                                  "v": list(msg.position)}) + "\n")
        return callback

    def on_diagnostics(msg: DiagnosticArray) -> None:
        arrival = time.time_ns()
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        for status in msg.status:
            level = status.level
            level = level[0] if isinstance(level, (bytes, bytearray)) else int(level)
            out.write(json.dumps({"topic": "/diagnostics", "stamp": stamp, "arrival": arrival,
                                  "name": status.name, "level": level,
                                  "message": status.message,
                                  "values": {kv.key: kv.value for kv in status.values}}) + "\n")

    for spec in args.topic:
        topic, _, reliability = spec.partition(":")
        node.create_subscription(JointState, topic, on_joint_state(topic),
                                 _qos(reliability or "best_effort"))
    if args.diagnostics:
        node.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics,
                                 _qos("reliable", 100))
    node.create_timer(0.2, out.flush)

    stop = []
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    try:
        while not stop:
            rclpy.spin_once(node, timeout_sec=0.05)
    except ExternalShutdownException:
        pass
    finally:
        out.flush()
        out.close()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
