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
``benchmarks/training.py`` runs, shortened: every design, every batch asked for, a figure.

How fast it is on a machine is the benchmark's figure (docs/benchmarks.md), not a test's.
"""
import json
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def test_training_benchmark_measures_every_design(tmp_path):
    r = subprocess.run([sys.executable, str(REPO / "benchmarks/training.py"), "--steps", "60",
                        "--batches", "1", "3", "--repeats", "1", "--out", str(tmp_path)],
                       capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    report = json.loads((tmp_path / "training.json").read_text())
    rows = report["rollout_throughput"]
    assert sorted({(row["network"], row["batch"]) for row in rows}) == sorted(
        (design, batch) for design in ("gain(t, y)", "gain(y, s, xhat)",
                                       "gain(y, s, xhat), autograd step", "riccati(q, r, p0)")
        for batch in (1, 3))
    assert all(row["forward_traj_steps_per_s"] > 0 and row["train_traj_steps_per_s"] > 0
               for row in rows)
    # Every shipped gain network's recorded wall time.
    assert len(report["shipped_models"]) == len(
        list((REPO / "models" / "gain_network").glob("*.pt")))
    assert all(row["config"] != "?" for row in report["shipped_models"]), report["shipped_models"]
    assert (tmp_path / "training_throughput.png").stat().st_size > 1000
