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
The benchmarks without a test of their own run, shortened: each writes its figures.

How fast each is on a machine is the benchmark's figure (docs/benchmarks.md), not a
test's. Two of these had broken unseen between sessions: the fleet benchmark stamped its
first plant 0, which the measurement check refuses, and the peaking benchmark set a
saturation box on a rung whose configuration turned saturation off.
"""
import json
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def _run(script, *args, timeout=300, cwd):
    r = subprocess.run([sys.executable, str(REPO / "benchmarks" / script), *args],
                       capture_output=True, text=True, timeout=timeout, cwd=cwd)
    assert r.returncode == 0, (r.stdout[-2000:], r.stderr[-3000:])
    return r.stdout


def test_fleet_benchmark_times_both_ways_and_reads_the_nodes_memory(tmp_path):
    _run("fleet.py", "--ticks", "5", "--sizes", "1", "3", "--memory-plants", "3",
         "--out", str(tmp_path), cwd=tmp_path)
    report = json.loads((tmp_path / "fleet.json").read_text())
    assert [row["plants"] for row in report["rows"]] == [1, 3]
    for row in report["rows"]:
        for key in ("fleet", "separate", "fleet_with_messages", "separate_with_messages"):
            stats = row[key]
            assert stats["ticks"] == 5 and 0 < stats["median_us"] <= stats["p99_us"], (row, key)
    memory = report["resident_memory_mb"]
    assert report["memory_plants"] == 3
    assert memory["observer_node"] > 10 and memory["fleet_observer_node"] > 10, memory
    assert (tmp_path / "fleet.png").stat().st_size > 1000


def test_bag_throughput_benchmark_counts_what_the_recorder_kept(tmp_path):
    out = _run("bag_throughput.py", "--seconds", "1", "--start-rate", "200", "--max-rate", "400",
               "--out", str(tmp_path), cwd=tmp_path)
    report = json.loads((tmp_path / "bag_throughput.json").read_text())
    assert [r["rate_hz"] for r in report["results"]] == [200.0, 400.0], out
    for r in report["results"]:
        assert r["sent"] == int(r["rate_hz"]) and r["recorded"] + r["lost"] == r["sent"], r
        assert r["recorded"] > 0, r


def test_peaking_benchmark_scores_every_method_with_and_without_the_box(tmp_path):
    _run("peaking.py", "--systems", "sin_cos_oscillator", "--trajectories", "2",
         "--out", str(tmp_path), cwd=tmp_path)
    report = json.loads((tmp_path / "peaking.json").read_text())
    (system,) = report["systems"]
    rows = system["rows"]
    assert {(r["method"], r["saturated"]) for r in rows} == {
        (m, s) for m in ("ours", "high_gain, rk4 model", "ekf, rk4 model", "ukf, rk4 model")
        for s in (False, True)}
    lower, upper = system["observer.estimate_lower"], system["observer.estimate_upper"]
    for r in rows:
        for name in ("in_domain", "out_of_domain"):
            assert r[name]["diverged"] == 0, r
            if r["saturated"]:  # the box holds every estimate
                assert r[name]["max_abs_estimate"] <= max(map(abs, lower + upper)) + 1e-9, r
    assert (tmp_path / "peaking.png").stat().st_size > 1000


def test_fleet_dds_benchmark_counts_what_goes_through_the_fleet_node(tmp_path):
    out = _run("fleet_dds.py", "--sizes", "2", "4", "--seconds", "1", "--rate", "50",
               "--out", str(tmp_path), cwd=tmp_path, timeout=240)
    report = json.loads((tmp_path / "fleet_dds.json").read_text())
    rows = report["rows"]
    assert [r["plants"] for r in rows] == [2, 4], out
    for r in rows:
        assert r["sent"] == r["plants"] * 50, r  # 51 periods, the first (stamp 0) not sent
        assert 0 < r["received"] <= r["sent"] and 0 < r["delivered_fraction"] <= 1, r
        assert r["latency_ms_p50"] > 0 and r["fleet_accepted"] >= 1, r
        assert r["cpu_fraction"]["fleet_observer_node"] > 0, r
    assert "saturates at:" in out
    assert (tmp_path / "fleet_dds.png").stat().st_size > 1000
