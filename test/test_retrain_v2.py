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
Retraining on the real plant's bags (issue 16, item 4), quick, as real processes.

The perturbed simulator is recorded through ``bag_recorder``, ``nn_smo_train --bag``
retrains, and the retrained model is scored beside the shipped one and the bars.
"""
import json

import numpy as np
import pytest
import torch

from experiments import retrain_v2
from experiments.conditions_v2 import (QUICK, VARIANT_BY_NAME, config_path, make_conditions,
                                       truth_config)
from nn_smo_ros.bag import BagReader
from nn_smo_ros.bag.measurements import read_named_vectors
from nn_smo_ros.config import load_config
from nn_smo_ros.core.model_file import load_model
from nn_smo_ros.experiment import simulate_measurements
from nn_smo_ros.nodes.plant_simulator import SIM_TIME_ORIGIN
from nn_smo_ros.nodes.runner import ros_value

pytestmark = pytest.mark.ros

NAME, VARIANT = "sin_cos_oscillator", "mismatch_plus10"


def test_quick_retrain_records_the_perturbed_plant_trains_and_scores(tmp_path, capsys):
    """
    The whole path on one cell, checked at each step.

    The bags hold the perturbed plant (its recorded output equals the truth's simulated
    from the same state, not the nominal plant's), the model is trained for the nominal
    plant, and the report scores it against both bars.
    """
    out, work = tmp_path / "out", tmp_path / "work"
    assert retrain_v2.main(["--quick", "--configs", NAME, "--variants", VARIANT,
                            "--output", str(out), "--work", str(work)]) == 0
    cell = work / f"{NAME}__{VARIANT}"
    bags = sorted((cell / "bags").glob("run_*/"))
    training = retrain_v2.QUICK_TRAINING
    assert len(bags) == training["training.trajectories"] + \
        training["training.validation_trajectories"]
    # 1. What the first bag holds is the perturbed plant's output, on the simulator's grid.
    cfg = load_config(config_path(NAME))
    variant = VARIANT_BY_NAME[VARIANT]
    recorded = json.loads((bags[0] / "recorded.json").read_text())
    y = read_named_vectors(BagReader([bags[0]]), "/measured_output", ["x1"])
    horizon = training["training.horizon"] + retrain_v2.SLACK_S
    assert y.t[-1] == pytest.approx(SIM_TIME_ORIGIN + horizon, abs=1e-9)
    assert recorded["measurements"] == y.t.size and y.t.size >= 0.7 * (horizon / 0.01 + 1)
    x0 = torch.tensor([recorded["x0"]], dtype=torch.float64)

    def simulated(config):
        traj = simulate_measurements(config.with_overrides({
            "simulation.integrator": "rk4", "simulation.substeps": 10}), x0, horizon, 0)
        k = np.round((y.t - SIM_TIME_ORIGIN) / 0.01).astype(int)
        return traj.y[0, k, 0].numpy()
    truth = simulated(truth_config(cfg, variant))
    nominal = simulated(cfg)
    assert np.abs(y.values[:, 0] - truth).max() < 1e-9
    assert np.abs(y.values[:, 0] - nominal).max() > 1e-3  # the mismatch is in the bag
    # 2. The retrained model is a model of the nominal plant.
    _, metadata = load_model(cell / "retrained.pt")
    assert metadata["plant"]["params"] == pytest.approx(cfg.plant.params)
    assert "bag" in (cell / "train.log").read_text()
    assert list((cell / "figures").glob("*.png"))
    # 3. Scored on the variant's own test sets, beside the shipped model and the bars.
    record = json.loads((cell / "record.json").read_text())
    conditions = make_conditions(NAME, variant, QUICK, cfg=cfg)
    assert record["hashes"] == conditions.hashes() == record["bars_hashes"]
    for who in ("retrained", "shipped"):
        rmse = record[who]["sets"]["in_domain"]["rmse_after_transient"]
        assert np.isfinite(rmse) and rmse > 0
    assert record["retrained"] != record["shipped"]
    report = (out / "v2" / "retrain" / "retrain_v2.md").read_text()
    row = next(line for line in report.splitlines() if line.startswith(f"| {NAME} | {VARIANT}"))
    assert all(v in ("won", "tied", "lost") for v in row.split("|")[7].strip().split(" / "))
    assert "quick run" in report
    # Resumable: a second run reads the saved cell back, records and trains nothing.
    capsys.readouterr()
    assert retrain_v2.main(["--quick", "--configs", NAME, "--variants", VARIANT,
                            "--output", str(out), "--work", str(work)]) == 0
    assert "bag run_" not in capsys.readouterr().out
    assert json.loads((cell / "record.json").read_text()) == record
    # The report of runs split over processes: from the saved cells, naming the missing.
    (out / "v2" / "retrain" / "retrain_v2.md").unlink()
    assert retrain_v2.main(["--quick", "--report-only", "--configs", NAME, "--variants",
                            VARIANT, "mismatch_minus10", "--output", str(out),
                            "--work", str(work)]) == 0
    again = (out / "v2" / "retrain" / "retrain_v2.md").read_text()
    assert row in again and f"Not run yet: {NAME} / mismatch_minus10." in again


def test_a_variant_whose_outputs_differ_in_noise_is_refused():
    """The simulator has one σ for every output: a variant that needs two is refused."""
    cfg = load_config(config_path(NAME))
    conditions = make_conditions(NAME, VARIANT_BY_NAME["mismatch_plus10_noise_1pct"], QUICK,
                                 cfg=cfg)
    args = retrain_v2.simulator_arguments(cfg, conditions, [0.1, 0.2], 2.0, 7)
    pairs = dict(a.split(":=", 1) for a in args if a != "-p")
    assert float(pairs["simulation.measurement_noise_std"]) == pytest.approx(
        conditions.noise_std[0])
    assert {k: float(v) for k, v in pairs.items() if k.startswith("simulation.plant_params.")} \
        == pytest.approx({f"simulation.plant_params.{k}": 1.1 * v
                          for k, v in cfg.plant.params.items()})
    conditions.noise_std = [0.1, 0.2]
    with pytest.raises(ValueError, match="differs between outputs"):
        retrain_v2.simulator_arguments(cfg, conditions, [0.1, 0.2], 2.0, 7)


def test_ros_values_keep_their_types_on_the_command_line():
    """A float keeps a dot (YAML 1.1 reads 5e-05 as a string), a path stays one string."""
    assert ros_value(5e-05) == "5.0e-05" and ros_value(1.1) == "1.1"
    assert ros_value([0.5, -2.0]) == "[0.5, -2.0]"
    assert ros_value("/tmp/a b") == '"/tmp/a b"' and ros_value(10) == "10"
