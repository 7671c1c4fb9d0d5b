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

"""The installed console scripts: train, evaluate, errors as one clear line."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

BIN = Path(sys.executable).parent
REPO = Path(__file__).resolve().parent.parent
# A gain network (mode nn): the Riccati design's own budget is minutes, these are seconds.
TINY = ["--set", "training.design=gain_network", "--set", "observer.mode=nn",
        "--set", "training.adam_steps=3",
        "--set", "training.lbfgs_steps=1",
        "--set", "training.trajectories=2", "--set", "training.validation_trajectories=1",
        "--set", "training.horizon=1.0", "--set", "evaluation.trajectories=3",
        "--set", "evaluation.horizon=2.0", "--set", "evaluation.transient=1.0"]


def _run(*args, cwd):
    return subprocess.run([str(BIN / args[0]), *args[1:]], cwd=cwd, capture_output=True,
                          text=True, timeout=300)


def test_a_shipped_gain_network_is_evaluated_as_it_was_trained(tmp_path):
    """
    A riccati configuration takes its gain network by name and runs it as trained.

    The harmonic oscillator's gain network was trained in mode nn_smc on the Euler model;
    its configuration runs the learned Riccati gain on RK4. Its documented evaluation is
    reproduced, and the same file, told to run on the configured RK4 model, is refused.
    """
    config = str(Path("config/harmonic_oscillator.yaml").resolve())
    model = "gain_network/harmonic_oscillator_x1.pt"
    doc = json.loads((REPO / "models" / "gain_network" /
                      "harmonic_oscillator_x1_eval.json").read_text())
    r = _run("nn_smo_evaluate", "--config", config, "--model", model, "--json", "out.json",
             "--trajectories", str(doc["metrics"]["trajectories"]), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    got = json.loads((tmp_path / "out.json").read_text())["headline"]
    assert got["rmse_after_transient"] == pytest.approx(
        doc["headline"]["rmse_after_transient"], rel=1e-3)
    r = _run("nn_smo_evaluate", "--config", config, "--model", model, "--set",
             "observer.mode=nn_smc", cwd=tmp_path)
    assert r.returncode == 2 and "integrator: model 'euler', configured 'rk4'" in r.stderr, \
        r.stderr


def test_train_then_evaluate(tmp_path):
    config = str(Path("config/reverse_duffing.yaml").resolve())
    r = _run("nn_smo_train", "--config", config, "--output", "m/duffing.pt", "--quiet", *TINY,
             cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "m/duffing.pt").is_file()
    # Drawn: a blank 7 × 3.6 in axes is 2.0 KB at the figures' 80 dpi, a loss curve about 4.
    assert (tmp_path / "figures/duffing_loss.png").stat().st_size > 2500
    assert "duffing_loss" in r.stdout
    r = _run("nn_smo_evaluate", "--config", config, "--model", "m/duffing.pt",
             "--json", "out.json", *TINY, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "RMSE (after transient)" in r.stdout
    report = json.loads((tmp_path / "out.json").read_text())
    assert report["metrics"]["trajectories"] == 3
    assert (tmp_path / "figures/duffing_trajectory.png").stat().st_size > 5000
    # The same model against another plant is refused, naming the difference.
    r = _run("nn_smo_evaluate", "--config", str(Path("config/rossler.yaml").resolve()),
             "--model", "m/duffing.pt", cwd=tmp_path)
    assert r.returncode == 2
    assert "plant: model 'reverse_duffing', configured 'rossler'" in r.stderr


@pytest.mark.parametrize("args,message", [
    (["nn_smo_train", "--config", "nope.yaml"], "error: cannot find 'nope.yaml'"),
    (["nn_smo_train", "--set", "observer.k0=-2"], "expected >= 0.0"),
    (["nn_smo_evaluate", "--model", "missing.pt"], "error: cannot find 'missing.pt'"),
])
def test_errors_are_one_clear_line(tmp_path, args, message):
    r = _run(*args, cwd=tmp_path)
    assert r.returncode == 2
    assert message in r.stderr and "Traceback" not in r.stderr


def test_entry_points_give_torch_one_thread_unless_the_user_asks(monkeypatch):
    """Two processes with two OpenMP threads each on two cores ran 15x slower."""
    import torch

    from nn_smo_ros.cli.common import run_main
    before = torch.get_num_threads()
    try:
        monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
        torch.set_num_threads(2)
        assert run_main(lambda argv: torch.get_num_threads()) == 1
        assert os.environ["OMP_NUM_THREADS"] == "1"  # for the processes it starts too
        monkeypatch.setenv("OMP_NUM_THREADS", "2")  # the user's choice stands
        torch.set_num_threads(2)
        assert run_main(lambda argv: torch.get_num_threads()) == 2
    finally:
        torch.set_num_threads(before)


def test_train_a_riccati_gain_on_a_plant_off_its_datasheet_then_evaluate_it(tmp_path):
    """
    Check ``training.design=riccati`` (issue 17) end to end, on a plant 10 % off its model.

    System 5, whose coefficients the outputs resolve (system 7's calibration can move along
    an exact symmetry of its outputs and scale x2 with it, as it did here on four runs).

    The file holds the learned Riccati gain with the model calibrated toward the plant
    that made the measurements; ``nn_smo_evaluate`` and the observer's builder run it.
    """
    config = str(Path("config/sanfelice_modified.yaml").resolve())
    truth = ["--set", "simulation.plant_params.a=1.1", "--set", "simulation.plant_params.b=1.1"]
    sizes = ["--set", "training.trajectories=4", "--set", "training.validation_trajectories=2",
             "--set", "training.horizon=3.0", "--set", "training.riccati_seeds=1",
             "--set", "evaluation.trajectories=3", "--set", "evaluation.horizon=3.0",
             "--set", "evaluation.transient=1.5"]
    r = _run("nn_smo_train", "--config", config, "--set", "training.design=riccati", *truth,
             *sizes, "--output", "sanfelice_riccati.pt", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "training the learned Riccati gain (run it with observer.mode: riccati)" in r.stderr
    for stage in ("datasheet model seed 0", "calibrate without the SMC term seed 0",
                  "tune on the calibrated model seed 0"):
        assert stage in r.stderr, r.stderr
    assert (tmp_path / "figures/sanfelice_riccati_loss.png").stat().st_size > 2500  # drawn
    from nn_smo_ros.config import load_config
    from nn_smo_ros.core.model_file import RICCATI_FORMAT, load_model_file
    from nn_smo_ros.core.riccati_training import keeps_calibration
    from nn_smo_ros.experiment import configured_observer
    meta = load_model_file(tmp_path / "sanfelice_riccati.pt").metadata
    assert meta["format"] == RICCATI_FORMAT and meta["plant"]["params"] == {"a": 1.0, "b": 1.0}
    training, stages = meta["training"], meta["training"]["stages"]
    # The guard's choice, by the validation measurements (test_riccati_training checks
    # that calibration finds the plant's coefficients; four 3 s runs are too few here).
    kept = keeps_calibration(stages["tuned"]["val_loss"], stages["nominal"]["val_loss"])
    assert training["kept"] == ("tuned" if kept else "nominal")
    assert ("coefficients" in meta["riccati_gain"]["values"]) == kept
    if kept:
        assert meta["riccati_gain"]["values"]["coefficients"] == pytest.approx(
            training["calibrated_coefficients"], rel=1e-12)
    built = configured_observer(load_config(config).with_overrides({
        "observer.mode": "riccati", "observer.model": str(tmp_path / "sanfelice_riccati.pt")}))
    assert built.observer.gain_network.values() == meta["riccati_gain"]["values"]
    r = _run("nn_smo_evaluate", "--config", config, "--model", "sanfelice_riccati.pt", *truth,
             *sizes, "--json", "out.json", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    report = json.loads((tmp_path / "out.json").read_text())
    assert report["headline"]["diverged"] == 0
    # 2e-3 here (session 18); the datasheet's model leaves about 4e-3 on the full bench.
    assert report["headline"]["rmse_after_transient"] < 0.02, report["headline"]
    # Without validation measurements the guard has nothing to go on: refused, saying so.
    r = _run("nn_smo_train", "--config", config, "--set", "training.design=riccati", *sizes,
             "--set", "training.validation_trajectories=0", "--output", "x.pt", cwd=tmp_path)
    assert r.returncode == 2 and "training.validation_trajectories > 0" in r.stderr, r.stderr
    assert not (tmp_path / "x.pt").exists()
