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
``benchmarks/latency.py`` runs, shortened: the relay and the observer, both measured.

How fast each is on a machine is the benchmark's figure (docs/benchmarks.md), not a
test's. Nothing ran it between sessions, and the relay node broke when the nodes began
declaring only their executable's parameters.
"""
import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent


def test_latency_benchmark_measures_the_relay_and_the_observer(tmp_path):
    r = subprocess.run([sys.executable, str(REPO / "benchmarks/latency.py"), "--duration", "1",
                        "--block", "0.5", "--warmup", "0.5", "--rate", "200", "--runs", "2",
                        "--out", str(tmp_path)],
                       capture_output=True, text=True, timeout=240, cwd=tmp_path)
    assert r.returncode == 0, (r.stdout[-2000:], r.stderr[-3000:])
    report = json.loads((tmp_path / "latency.json").read_text())
    nodes = report["nodes"]
    assert set(nodes) == {"relay", "observer"}, list(nodes)
    for name, figures in nodes.items():
        assert figures["published"] == 200 and figures["received"] >= 1, (name, figures)
    series = json.loads((tmp_path / "latency_runs.json").read_text())
    assert series["of"] == len(series["runs"]) == 2
    assert series["passed"] == sum(run["result"] == "PASS" for run in series["runs"])
    for run in series["runs"]:
        assert run["cpu_ratio_observer_over_relay"] == pytest.approx(
            run["observer"]["node_cpu_fraction_while_fed"]
            / run["relay"]["node_cpu_fraction_while_fed"])
        assert run["observer"]["p99_ms"] >= run["observer"]["p50_ms"] > 0
