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
Every shipped model reproduces its documented held-out accuracy.

Shipped models are ``models/*.pt`` (the learned Riccati gains, run with the configuration
files as they are), ``models/gain_network/*.pt`` (the gain networks, each run as it was
trained: its mode, SMC gains and integrator) and ``models/paper/*.pt`` (the paper's set-up,
run with the files plus the ``paper`` preset's overrides). Each one's documented evaluation
(``<model>_eval.json`` beside it, written when it was trained) is computed again on the
same held-out conditions and must give the same figures (up to floating-point differences
between torch builds).
"""
import json

import pytest

from nn_smo_ros.core.model_file import load_model
from nn_smo_ros.experiment import evaluate, headline

from shipped import REPO, model_id, shipped_models

CASES = [pytest.param(cfg, model, report, id=model_id(model))
         for model, cfg, report in shipped_models() if report.is_file()]


def test_every_shipped_model_is_documented():
    shipped = set((REPO / "models").rglob("*.pt"))
    documented = {case.values[1] for case in CASES}
    assert shipped and shipped == documented, \
        f"shipped without a documented evaluation: {shipped - documented}"


@pytest.mark.parametrize("cfg,model,report", CASES)
def test_shipped_model_reproduces_its_documented_accuracy(cfg, model, report):
    doc = json.loads(report.read_text())
    module, metadata = load_model(model)
    ev = evaluate(cfg, module, metadata, count=doc["metrics"]["trajectories"])
    got, want = headline(ev.metrics), doc["headline"]
    assert got["diverged"] == want["diverged"]  # documented, even when not 0
    # A model at the floor of its RK4 model (system 5: RMSE 3e-14) is at round-off, which
    # differs between torch builds and thread counts: below 1e-12 (state units) figures
    # count as equal. A documented error beyond the divergence bound (100 x the plant's
    # scale, evaluation.diverged_runs' rule) records runs that blew up but stayed finite:
    # their size is round-off grown exponentially (1e24 on one CPU, 1e73 on another), so
    # only the blow-up itself is reproducible.
    bound = 100.0 * max(1.0, float(ev.trajectories.x.abs().max()))
    for key, floor, power in (("rmse_after_transient", 1e-12, 1),
                              ("mse_after_transient", 1e-24, 2), ("rmse_whole", 1e-12, 1)):
        if want[key] > bound ** power:
            assert got[key] > bound ** power, f"{key}: documented blow-up, got {got[key]}"
            continue
        # NaN: all diverged
        assert got[key] == pytest.approx(want[key], rel=1e-3, abs=floor, nan_ok=True), key
    assert got["convergence_time_s"] == pytest.approx(want["convergence_time_s"], abs=0.05)
