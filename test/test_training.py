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

"""Training without ground truth: a small budget on system 3 reaches a stated accuracy."""
import dataclasses
from pathlib import Path

import numpy as np
import pytest
import torch

from nn_smo_ros.config import load_config
from nn_smo_ros.core import TrainingData, load_model
from nn_smo_ros.experiment import evaluate, headline, save_trained, simulated_training_data, train

REPO = Path(__file__).resolve().parent.parent
# A gain network in mode nn (the configurations run the learned Riccati gain by default).
SMALL = {"training.design": "gain_network", "observer.mode": "nn", "training.trajectories": 16,
         "training.validation_trajectories": 4,
         "training.adam_steps": 40, "training.lbfgs_steps": 3, "training.horizon": 3.0,
         "evaluation.trajectories": 20, "evaluation.horizon": 20.0, "evaluation.transient": 10.0}


@pytest.mark.slow
def test_system3_small_budget_reaches_the_bound(tmp_path):
    cfg = load_config("config/sin_cos_oscillator.yaml", overrides=SMALL)
    model = train(cfg, progress=False)
    assert model.result.best_loss < model.result.history[0]["val_loss"]  # it learned
    path = save_trained(model, tmp_path / "m.pt")
    module, meta = load_model(path)
    ev = evaluate(cfg, module, meta)
    h = headline(ev.metrics)
    # Held-out ICs (another seed), twice the training horizon; bound stated in README.
    assert h["diverged"] == 0
    assert h["rmse_after_transient"] < 0.05, h
    assert h["settled_fraction"] >= 0.9, h
    assert meta["training"]["best_loss"] == pytest.approx(model.result.best_loss)


def test_training_sees_no_true_state():
    """
    Check that training sees no true state.

    The loss is a function of (t, u, y, xhat0) only: TrainingData has no state field,
    and two plants with equal outputs but different hidden states give the same loss.
    """
    assert {f.name for f in dataclasses.fields(TrainingData)} == {"t", "u", "y", "xhat0"}
    cfg = load_config("config/sin_cos_oscillator.yaml",
                      overrides={**SMALL, "training.adam_steps": 3, "training.lbfgs_steps": 0,
                                 "training.validation_trajectories": 0})
    data, _ = simulated_training_data(cfg)
    a = train(cfg, data=data, progress=False)
    b = train(cfg, data=TrainingData(data.t, data.u, data.y.clone(), data.xhat0), progress=False)
    assert [h["loss"] for h in a.result.history] == [h["loss"] for h in b.result.history]


def test_training_is_reproducible():
    cfg = load_config("config/reverse_duffing.yaml",
                      overrides={**SMALL, "training.adam_steps": 5, "training.lbfgs_steps": 1,
                                 "training.horizon": 2.0})
    a, b = train(cfg, progress=False), train(cfg, progress=False)
    assert a.result.best_loss == b.result.best_loss
    for pa, pb in zip(a.gain_network.parameters(), b.gain_network.parameters()):
        assert torch.equal(pa, pb)


@pytest.mark.slow
def test_plugin_plant_trains_and_evaluates_without_touching_the_core(tmp_path):
    cfg = load_config(None, overrides={
        "plant.name": "helper_plants:DampedOscillator", "plant.params.w": 1.5,
        **SMALL, "training.adam_steps": 20})  # the default features, mode and loss
    model = train(cfg, progress=False)
    module, meta = load_model(save_trained(model, tmp_path / "damped.pt"))
    assert meta["plant"] == {"name": "damped_oscillator", "output": "position",
                             "params": {"w": 1.5, "z": 0.1}}
    ev = evaluate(cfg, module, meta)
    h = headline(ev.metrics)
    initial = np.linalg.norm(ev.trajectories.x[:, 0].numpy() - ev.xhat[:, 0], axis=-1).mean()
    assert h["diverged"] == 0 and h["rmse_after_transient"] < 0.1 * initial, (h, initial)


def test_truncated_backpropagation_keeps_the_forward_pass():
    """Truncation detaches the estimate every W steps: same rollout, shorter gradient paths."""
    from nn_smo_ros.core import Observer
    from nn_smo_ros.core.training import TrainingSettings, observer_loss
    from nn_smo_ros.experiment import new_gain_network
    cfg = load_config("config/sin_cos_oscillator.yaml",
                      overrides={**SMALL, "training.horizon": 3.0, "training.trajectories": 3,
                                 "training.validation_trajectories": 0})
    data, _ = simulated_training_data(cfg)
    net = new_gain_network(cfg, data)
    obs = Observer(cfg.plant, cfg.observer_settings(), net)
    grads = []
    for window in (0, 50):
        net.zero_grad()
        terms = observer_loss(obs, data, TrainingSettings(truncate_every=window))
        terms["loss"].backward()
        grads.append((float(terms["loss"].detach()),
                      torch.cat([p.grad.flatten() for p in net.parameters()])))
    assert grads[0][0] == pytest.approx(grads[1][0], rel=1e-12)
    assert torch.isfinite(grads[1][1]).all() and not torch.allclose(grads[0][1], grads[1][1])


def test_prediction_error_sees_the_unmeasured_state_that_the_output_error_does_not():
    """
    Check that the prediction error sees the unmeasured state that the output error does not.

    MSE_a is zero on the true states and grows with an error in the unmeasured x2,
    which leaves the current output error at zero.
    """
    from nn_smo_ros.core import Observer, ObserverSettings, make_plant, simulate
    from nn_smo_ros.core.signals import InputSignal
    from nn_smo_ros.core.training import TrainingData, prediction_error
    plant = make_plant("sin_cos_oscillator", output="x1")
    traj = simulate(plant, torch.tensor([[0.5, -0.3], [-1.0, 0.8]], dtype=torch.float64),
                    InputSignal(), 0.01, 300)  # Euler at dt: the observer's own model
    observer = Observer(plant, ObserverSettings(dt=0.01, mode="smc"))
    data = TrainingData(traj.t, traj.u, traj.y, traj.x[:, 0])
    assert float(prediction_error(observer, traj.x, data, 20)) < 1e-24
    wrong = traj.x.clone()
    wrong[..., 1] += 0.1  # x2 off, y = x1 still exact
    errors = [float(prediction_error(observer, wrong, data, h)) for h in (5, 20, 50)]
    assert errors[0] > 1e-6 and errors[0] < errors[1] < errors[2]
    n_samples = traj.t.shape[0]  # a horizon beyond the data predicts as far as they go
    assert float(prediction_error(observer, wrong, data, 10 * n_samples)) == \
        pytest.approx(float(prediction_error(observer, wrong, data, n_samples - 1)))


def test_ahead_horizon_is_read_in_seconds():
    cfg = load_config(REPO / "config" / "reverse_duffing.yaml",
                      overrides={"training.ahead_horizon": 0.5, "training.ahead_weight": 2.0})
    settings = cfg.training_settings()
    assert (settings.ahead_steps, settings.ahead_weight) == (50, 2.0)
    paper = load_config(REPO / "config" / "reverse_duffing.yaml",
                        overrides={"training.ahead_horizon": 0.0})  # the paper: no MSE_a
    assert paper.training_settings().ahead_steps == 0


def test_log_output_error_counts_decades_above_its_floor():
    """
    Check that the log output error counts decades above its floor.

    MSE_log: log10(1 + |y − ŷ|² / ε²), averaged; a hundred times smaller output error
    takes four decades off each sample far above the floor, and it is off by default.
    """
    from nn_smo_ros.core import Observer, ObserverSettings, make_plant, simulate
    from nn_smo_ros.core.signals import InputSignal
    from nn_smo_ros.core.training import TrainingData, TrainingSettings, observer_loss
    plant = make_plant("sin_cos_oscillator", output="x1")
    traj = simulate(plant, torch.tensor([[0.5, -0.3]], dtype=torch.float64), InputSignal(),
                    0.01, 50)
    observer = Observer(plant, ObserverSettings(dt=0.01, mode="smc", k0=0.0))  # open loop
    assert "mse_log" not in observer_loss(observer, TrainingData(
        traj.t, traj.u, traj.y, traj.x[:, 0]), TrainingSettings())
    values = []
    for offset in (1e-1, 1e-3):
        data = TrainingData(traj.t, traj.u, traj.y, traj.x[:, 0] + torch.tensor([offset, 0.0]))
        settings = TrainingSettings(log_output_weight=2.0, log_output_floor=1e-10)
        terms = observer_loss(observer, data, settings)
        yhat = plant.output(observer.rollout(data.t, data.u, data.y, data.xhat0).xhat[0])
        expected = torch.log10(1 + ((traj.y[0] - yhat) ** 2).sum(-1) / 1e-20).mean()
        assert float(terms["mse_log"]) == pytest.approx(float(expected), rel=1e-12)
        without = observer_loss(observer, data, TrainingSettings())["loss"]
        assert float(terms["loss"]) == pytest.approx(float(without) + 2.0 * float(expected))
        values.append(float(terms["mse_log"]))
    assert values[0] - values[1] == pytest.approx(4.0, abs=0.1)
    cfg = load_config(REPO / "config" / "reverse_duffing.yaml",
                      overrides={"training.log_output_weight": 1e-3})
    assert cfg.training_settings().log_output_weight == 1e-3
    assert cfg.training_settings().log_output_floor == 1e-8


def test_late_output_error_is_the_mean_squared_innovation_after_its_start():
    """
    Check that the late output error is the mean squared innovation after its start.

    MSE_late: the mean of |y_k − ŷ_k|² over t_k ≥ late_start, where ŷ_k comes from the
    estimate that has seen y up to k − 1; off by default; a start past the horizon is refused.
    """
    from nn_smo_ros.core import Observer, ObserverSettings, make_plant, simulate
    from nn_smo_ros.core.signals import InputSignal
    from nn_smo_ros.core.training import TrainingData, TrainingSettings, observer_loss
    from nn_smo_ros.config import ConfigError
    plant = make_plant("sin_cos_oscillator", output="x1")
    traj = simulate(plant, torch.tensor([[0.5, -0.3], [0.1, 0.2]], dtype=torch.float64),
                    InputSignal(), 0.01, 100)
    observer = Observer(plant, ObserverSettings(dt=0.01, mode="constant", k0=0.0,
                                                constant_gain=[3.0, 2.0]))
    data = TrainingData(traj.t, traj.u, traj.y, traj.x[:, 0] + torch.tensor([0.3, -0.2]))
    assert "mse_late" not in observer_loss(observer, data, TrainingSettings())
    settings = TrainingSettings(late_output_weight=5.0, late_start=0.6)
    terms = observer_loss(observer, data, settings)
    xhat = observer.rollout(data.t, data.u, data.y, data.xhat0).xhat
    innovation = traj.y - plant.output(xhat.reshape(-1, 2)).reshape(2, -1, 1)
    late = traj.t >= 0.6 - 1e-12
    assert int(late.sum()) == len(traj.t) - 60
    expected = (innovation[:, late] ** 2).sum(-1).mean()
    assert float(terms["mse_late"]) == pytest.approx(float(expected), rel=1e-12)
    assert float(terms["mse_late"]) < float(terms["mse_y"])  # the transient is left out
    without = observer_loss(observer, data, TrainingSettings())["loss"]
    assert float(terms["loss"]) == pytest.approx(float(without) + 5.0 * float(expected))
    with pytest.raises(ValueError, match="leaves no sample"):
        observer_loss(observer, data, TrainingSettings(late_output_weight=1.0, late_start=5.0))
    with pytest.raises(ConfigError, match="late_start = 12.0 s must be below training.horizon"):
        load_config(REPO / "config" / "reverse_duffing.yaml",
                    overrides={"training.late_output_weight": 1.0, "training.late_start": 12.0})
