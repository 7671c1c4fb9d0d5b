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

"""The comparison protocol: shared test sets, tuning on validation only, the report."""
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from experiments.comparison import compare
from experiments.reproduction import variant_by_key, variant_config
from nn_smo_ros.config import load_config
from nn_smo_ros.evaluation import (METHODS, candidates, make_estimator, make_test_sets,
                                   run_method, score)
from nn_smo_ros.results_file import load_json

REPO = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent
CFG = load_config(REPO / "config" / "sin_cos_oscillator.yaml")


def test_test_sets_are_where_the_protocol_says():
    sets = make_test_sets(CFG, 12, seed=5, horizon=1.0, validation_count=4)
    assert set(sets) == {"in_domain", "out_of_domain", "named", "validation"}
    lo, hi = (torch.tensor(v, dtype=torch.float64) for v in CFG.ic_box("x0"))
    inside = lambda x: ((x >= lo) & (x <= hi)).all(-1)  # noqa: E731
    assert inside(sets["in_domain"].x0).all() and inside(sets["validation"].x0).all()
    centre, half = (lo + hi) / 2, (hi - lo) / 2
    out = sets["out_of_domain"].x0
    assert (~inside(out)).all() and ((out - centre).abs() <= 2 * half + 1e-12).all()
    assert sets["named"].x0.tolist() == [CFG.x0] and sets["named"].xhat0.tolist() == [CFG.xhat0]
    # Rössler's named condition is the paper's test condition, not its training one.
    rossler = load_config(REPO / "config" / "rossler.yaml")
    named = make_test_sets(rossler, 2, seed=5, horizon=0.1)["named"]
    assert named.x0.tolist() == [[-4.0, 5.0, 4.0]] and named.xhat0.tolist() == [rossler.xhat0]
    # Validation and test conditions differ (tuning never sees a test condition).
    assert not any(torch.allclose(v, t)
                   for v in sets["validation"].x0 for t in sets["in_domain"].x0)


def test_tuning_keeps_the_best_validation_candidate_and_scores_on_the_same_data():
    sets = make_test_sets(CFG, 3, seed=5, horizon=6.0, validation_count=3)
    results = compare(CFG, None, sets, methods=["high_gain", "smc"], budget=4)
    assert set(results) == {"high_gain", "smc"}  # nn methods need a model: left out
    for method, result in results.items():
        scores = [score(run_method(CFG, make_estimator(CFG, method, p), sets["validation"])[1])
                  for p in candidates(CFG, method, 4)]
        assert result.candidates_tried == 4
        assert result.validation_score == min(scores)
        assert result.params == candidates(CFG, method, 4)[int(np.argmin(scores))]
        assert set(result.metrics) == {"in_domain", "out_of_domain", "named"}
        assert result.errors["in_domain"].shape == (3, 601)


def test_quick_report_has_every_method(tmp_path):
    r = subprocess.run([sys.executable, "-m", "experiments.compare", "--config",
                        str(REPO / "config/sin_cos_oscillator.yaml"), "--quick",
                        # 8 s runs: the transient (5 s) and a window after it, a quarter of
                        # the compute of the configured 20 s
                        "--horizon", "8", "--output", str(tmp_path)],
                       cwd=REPO, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    report = (tmp_path / "sin_cos_oscillator.md").read_text()
    for method in METHODS:
        assert f"| {method} |" in report
    assert "Quick mode" in report
    data = load_json(tmp_path / "sin_cos_oscillator.json.gz")
    assert set(data["methods"]) == set(METHODS) and data["quick"] is True
    # The paper's method is the configuration's gain network (its own model is the learned
    # Riccati gain), run as trained: scored, not failed into "every run diverged".
    assert "comparing the gain network gain_network/sin_cos_oscillator_x1.pt" in r.stderr
    for method in ("nn_smc", "nn"):
        assert data["methods"][method]["metrics"]["in_domain"]["diverged"] == 0, method
    for set_name in ("in_domain", "out_of_domain", "named"):
        assert (tmp_path / f"sin_cos_oscillator_errors_{set_name}.png").stat().st_size > 5000
    assert (tmp_path / "sin_cos_oscillator_trajectory_named.png").stat().st_size > 5000


def test_conditions_from_which_the_plant_escapes_are_drawn_again(monkeypatch):
    """
    Check that conditions from which the plant escapes are drawn again.

    The Rössler plant escapes to infinity from some initial states with x3 < 0: such a
    condition tests no observer, so a set replaces it by a new draw from the same region;
    a set without one is its first draw exactly.
    """
    from nn_smo_ros.evaluation import plant_bounded_set, plant_escaped
    cfg = variant_config(variant_by_key("rossler"), "fine_truth")
    escaping = torch.tensor([[5.52, -7.87, -0.15]], dtype=torch.float64)
    good = torch.tensor([[1.0, 1.0, 1.0]], dtype=torch.float64)
    calls = []

    def draw(count, seed):
        calls.append((count, seed))
        first = not calls[:-1]
        x0 = torch.cat([escaping, good]) if first else good.repeat(count, 1) + 0.1 * len(calls)
        return x0, torch.zeros_like(x0)

    # Escapes within 2 s (beyond 1e6 at t = 1.97 s).
    ts = plant_bounded_set(cfg, "out_of_domain", draw, 2, 7, 3.0, noise_seed=3)
    assert calls == [(2, 7), (1, 1007)]
    assert not plant_escaped(cfg, ts.trajectories).any()
    assert torch.equal(ts.x0[1], good[0]) and torch.allclose(ts.x0[0], good[0] + 0.2)
    untouched = plant_bounded_set(cfg, "in_domain", lambda c, sd: (good, good), 1, 0, 3.0, 3)
    assert torch.equal(untouched.x0, good)
    monkeypatch.setattr("nn_smo_ros.evaluation.MAX_REDRAWS", 2)
    with pytest.raises(ValueError, match="test set 'out_of_domain': the plant 'rossler' escapes "
                                         "from 1 of 1 initial conditions even after 2 redraws"):
        plant_bounded_set(cfg, "out_of_domain",
                          lambda c, sd: (escaping.repeat(c, 1), escaping.repeat(c, 1)),
                          1, 0, 3.0, 3)


def test_a_redraw_refuses_metrics_that_moved_and_takes_round_off():
    from experiments.comparison import REDRAW_RTOL, _differences
    inf, nan = float("inf"), float("nan")
    saved = {"rmse": [1e-2, 2.1e-11], "settling": inf, "nan": nan, "n": 50}
    assert _differences(saved, {"rmse": [1e-2 * (1 + REDRAW_RTOL / 2), 2.1e-11 + 3e-17],
                                "settling": inf, "nan": nan, "n": 50}) == []
    moved = _differences(saved, {"rmse": [1.1e-2, 2.1e-11], "settling": 12.0, "nan": nan,
                                 "n": 49})
    assert moved == [".n: saved 50, now 49", ".rmse[0]: saved 0.01, now 0.011",
                     ".settling: saved inf, now 12"]  # a run that never settled now does
    assert _differences({"a": 1.0}, {"b": 1.0}) == [".a (missing)", ".b (missing)"]
