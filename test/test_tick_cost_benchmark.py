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
``benchmarks/tick_cost.py`` runs, shortened: every shipped model, every path.

How fast each path is on a machine is the benchmark's figure (docs/benchmarks.md), not a
test's.
"""
import json
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
PATHS = {"forward", "forward_fast", "forward_float", "core_step", "core_step_fast",
         "core_step_array", "online", "online_torch", "with_messages", "riccati_step_float",
         "riccati_step_torch", "riccati_online", "riccati_unscented_step_float",
         "riccati_unscented_step_torch", "riccati_unscented_online"}


def test_tick_cost_benchmark_times_every_path_of_every_shipped_model(tmp_path):
    r = subprocess.run([sys.executable, str(REPO / "benchmarks/tick_cost.py"), "--ticks", "50",
                        "--out", str(tmp_path)],
                       capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    report = json.loads((tmp_path / "tick_cost.json").read_text())
    assert report["machine"]["cpus"] >= 1
    assert len(report["models"]) >= 10
    for entry in report["models"]:
        assert set(entry["results"]) == PATHS, entry["model"]
        # Both recursions on floats: every plant has m = 1.
        assert entry["riccati_backend"] == "numpy/numpy", entry["model"]
        for path, stats in entry["results"].items():
            assert stats["ticks"] == 50 and 0 < stats["median_us"] <= stats["p99_us"] \
                <= stats["max_us"], (entry["model"], path)
