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
The sharded fleet across two namespaces (``benchmarks/fleet_two_host.py``), tiny.

10 plants, 2 ``fleet_observer_node`` shards in namespace B, the feeder and the receiver in
namespace A, 3 s at 100 Hz: it needs root and a usable ``ip netns``, and is skipped
otherwise. About 30 s on two cores. Checks that each shard served exactly its round-robin
share of the plants, that nearly everything sent came back as estimates across the veth,
with finite latencies, and that the namespaces are gone afterwards.
"""
import math
import sys
from pathlib import Path

import pytest

from netns_helpers import rig_unavailable, run_rig_benchmark

from nn_smo_ros.results_file import load_json

pytestmark = pytest.mark.ros
REPO = Path(__file__).resolve().parent.parent
SCRIPT = REPO / "benchmarks" / "fleet_two_host.py"
PLANTS, SHARDS = 10, 2


def test_fleet_two_host_tiny(tmp_path):
    reason = rig_unavailable(SCRIPT)
    if reason:
        pytest.skip(reason)
    proc, out = run_rig_benchmark(
        [sys.executable, str(SCRIPT), "--plants", str(PLANTS), "--shards", str(SHARDS),
         "--seconds", "3", "--out", str(tmp_path)],
        timeout=300)
    assert proc.returncode == 0, out

    report = load_json(tmp_path / "fleet_two_host.json")
    assert (tmp_path / "fleet_two_host.png").stat().st_size > 1000
    assert report["namespaces"] == [f"nnsmo{proc.pid}a", f"nnsmo{proc.pid}b"]
    (run,) = report["runs"]
    shards = run["shards_detail"]
    assert [s["shard"] for s in shards] == [f"{i}/{SHARDS}" for i in range(SHARDS)], out
    for i, s in enumerate(shards):
        share = [p for p in range(PLANTS) if p % SHARDS == i]
        # From the DDS graph seen in A: this shard's node, and only it, publishes the
        # estimates and subscribes the measurements of its plants.
        assert s["plants_served"] == share, (s["shard"], out)
        assert s["plants_subscribed"] == share, (s["shard"], out)
        assert s["assignment_ok"], s
        assert s["node_plants"] == len(share), s  # its own /diagnostics, received in A
        assert s["estimated_plants"] == len(share), s
        assert s["delivered_fraction"] >= 0.9, (s["shard"], out)
        assert s["sent"] == len(share) * (run["periods"] - 1), s
        assert math.isfinite(s["latency_ms_p50"]) and math.isfinite(s["latency_ms_p99"]), s
        assert 0 < s["latency_ms_p50"] <= s["latency_ms_p99"], s
        assert s["cpu_fraction"] > 0, s
    every = sorted(p for s in shards for p in s["plants_served"])
    assert every == list(range(PLANTS)), "every plant has exactly one shard"
    assert run["delivered_fraction"] >= 0.9, out
    # The measurements and the estimates crossed the veth (not shared memory), and every
    # process in A ran with the rig's DDS environment (its static peer is B's address).
    assert run["link"]["traffic_check_passed"], run["link"]
    # As each of A's processes printed it, from its own environment.
    used = run["dds_environment_in_a"]
    assert set(used) == {"receiver", "feeder"}, used
    for env in used.values():
        assert env["ROS_STATIC_PEERS"] == report["addresses"][1].split("/")[0], env
        assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST", env
        assert env["ROS_DOMAIN_ID"] == str(report["ros_domain_id"]), env
