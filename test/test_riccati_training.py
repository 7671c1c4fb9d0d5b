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
Training the learned Riccati gain: calibrate, tune on the calibrated model, guard.

The pieces of :mod:`nn_smo_ros.core.riccati_training` that ``nn_smo_train`` and the
bench share: the state-free EKF start over several recordings, the guard's rule, the
folding of a calibration into one gain, and the three stages on a plant 10 % off.
"""
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from nn_smo_ros.core import make_plant, simulate
from nn_smo_ros.core.baselines import ExtendedKalmanFilter, FilterSettings
from nn_smo_ros.core.riccati import RiccatiGain, RiccatiObserver
from nn_smo_ros.core.riccati_training import (GUARD_MARGIN, NOISY_SHARE, SmcStart,
                                              calibrated_gain, finite_smc_start,
                                              initial_variance_bound, keeps_calibration,
                                              likelihood_objective, likelihood_resolves,
                                              measurements_noisy, objective,
                                              output_noise_share, outside_box_share,
                                              state_free_start, train_design, train_riccati,
                                              validation_nll)
from nn_smo_ros.core.scorecard import tune_kalman_state_free
from nn_smo_ros.core.signals import InputSignal
from nn_smo_ros.core.training import TrainingData, fit_lbfgs_b, innovation_nll, observer_loss

pytestmark = pytest.mark.unit
DT = 0.01


def _data(plant, x0, xhat0, steps=300, seed=0):
    x0 = torch.tensor(x0, dtype=torch.float64)
    traj = simulate(plant, x0, InputSignal(), DT, steps, "rk4", measurement_noise_std=0.01,
                    seed=seed)
    return TrainingData(t=traj.t, u=traj.u, y=traj.y,
                        xhat0=torch.tensor(xhat0, dtype=torch.float64))


def _settings():
    return FilterSettings(dt=DT, integrator="rk4", estimate_lower=[-5.0, -5.0],
                          estimate_upper=[5.0, 5.0])


def test_the_outputs_noise_is_judged_from_their_second_differences():
    """Noise-free outputs measure their curvature alone; 1 % noise measures 1 %."""
    plant = make_plant("reverse_duffing")
    x0 = torch.tensor([[0.5, 0.5], [-0.8, 0.3]], dtype=torch.float64)
    clean = simulate(plant, x0, InputSignal(), DT, 1000, "rk4", measurement_noise_std=0.0).y
    spread = float(clean.max() - clean.min())
    noisy = simulate(plant, x0, InputSignal(), DT, 1000, "rk4",
                     measurement_noise_std=0.01 * spread, seed=3).y
    assert output_noise_share(clean)[0] < 0.03 * NOISY_SHARE
    assert output_noise_share(noisy)[0] == pytest.approx(0.01, rel=0.1)
    xhat0 = torch.zeros(2, 2, dtype=torch.float64)
    t = torch.arange(1001, dtype=torch.float64) * DT
    assert not measurements_noisy(TrainingData(t=t, u=torch.zeros(1001, 1), y=clean,
                                               xhat0=xhat0))
    assert measurements_noisy(TrainingData(t=t, u=torch.zeros(1001, 1), y=noisy, xhat0=xhat0))
    # A constant output has no spread and no noise; too short a run is refused by name.
    assert output_noise_share(torch.ones(1, 10, 1))[0] == 0.0
    with pytest.raises(ValueError, match="at least 3 samples"):
        output_noise_share(clean[:, :2])
    with pytest.raises(ValueError, match="finite measurements; these hold 2 NaN"):
        output_noise_share(torch.where(torch.arange(1001)[None, :, None] == 5, math.nan, clean))


def test_the_likelihood_resolves_a_calibration_by_the_runs_paired_difference():
    datasheet = np.array([-7.0, -7.1, -6.9, -7.0])
    assert likelihood_resolves(datasheet - 0.05, datasheet)  # the same gain on every run
    assert not likelihood_resolves(datasheet + 0.05, datasheet)  # worse
    mixed = datasheet + np.array([-0.3, 0.25, -0.2, 0.2])  # better on average, not clearly
    assert (datasheet - mixed).mean() > 0 and not likelihood_resolves(mixed, datasheet)
    assert likelihood_resolves(mixed, datasheet, z=0.0)
    # By the standard error of the mean gain, not the runs' spread: 16 runs whose gain has
    # mean 1 and standard deviation 1 resolve it (2 SE = 0.5), though 2 std = 2 would not.
    gain = np.array([0.0, 2.0] * 8)
    gain = 1.0 + (gain - gain.mean()) / gain.std(ddof=1)
    assert likelihood_resolves(-gain, np.zeros(16))
    assert not likelihood_resolves(-gain, np.zeros(16), z=4.1)  # 4.1 SE = 1.025
    assert not likelihood_resolves(datasheet * np.nan, datasheet)
    assert likelihood_resolves(datasheet, datasheet * np.nan)  # the datasheet's diverged
    assert likelihood_resolves(datasheet, np.full(4, np.inf))
    # A -inf likelihood is a degenerate filter, evidence for neither.
    assert not likelihood_resolves(np.full(4, -np.inf), datasheet)
    assert not likelihood_resolves(datasheet, np.full(4, -np.inf))
    assert likelihood_resolves(np.array([-7.1]), np.array([-7.0]))  # one run: any gain
    # Resolved, the tuned design need only tie the datasheet's on the objective; a clear
    # gain on the objective is kept whatever the likelihood says.
    assert keeps_calibration(-3.0 + 0.99 * GUARD_MARGIN, -3.0, resolved=True)
    assert not keeps_calibration(-3.0 + 1.01 * GUARD_MARGIN, -3.0, resolved=True)
    assert not keeps_calibration(-3.0 - 0.99 * GUARD_MARGIN, -3.0, resolved=False)
    assert keeps_calibration(-3.0 - 1.01 * GUARD_MARGIN, -3.0, resolved=False)
    assert keeps_calibration(-3.0, math.nan, resolved=False)  # a diverged datasheet model
    assert not keeps_calibration(math.nan, -3.0, resolved=True)


def test_the_guard_keeps_a_calibration_only_for_a_clear_gain():
    assert GUARD_MARGIN == pytest.approx(0.0424, abs=1e-4)  # 5 % in RMSE, decades of MSE
    assert keeps_calibration(-3.0 - 1.01 * GUARD_MARGIN, -3.0)
    assert not keeps_calibration(-3.0 - 0.99 * GUARD_MARGIN, -3.0)
    assert not keeps_calibration(-2.9, -3.0)
    assert not keeps_calibration(math.nan, -3.0)  # a diverged calibration
    assert keeps_calibration(-3.0, math.nan)  # a diverged datasheet model


def test_the_state_free_start_scores_every_recording():
    plant = make_plant("reverse_duffing")
    data = _data(plant, [[0.5, 0.5], [-0.8, 0.3], [0.2, -0.9]],
                 [[-1.0, 1.0], [0.5, -0.5], [1.0, 1.0]])
    grid = dict(q_values=(1e-6, 1e-3, 1.0), r_values=(1e-4, 1e-2), p0_values=(0.1, 10.0))
    both = tune_kalman_state_free(plant, ExtendedKalmanFilter, data.u, data.y, data.xhat0,
                                  DT, "rk4", 20, 0, **grid)
    alone = [tune_kalman_state_free(plant, ExtendedKalmanFilter, data.u, data.y[k:k + 1],
                                    data.xhat0[k:k + 1], DT, "rk4", 20, 0, **grid)
             for k in range(3)]
    # The mean over recordings of each candidate's score, each as if tuned alone.
    np.testing.assert_allclose(both.scores, np.mean([a.scores for a in alone], axis=0),
                               rtol=1e-12)
    assert both.xhat.shape == (3, data.t.shape[0], 2)
    for k, a in enumerate(alone):
        if a.params == both.params:
            np.testing.assert_allclose(both.xhat[k], a.xhat[0], rtol=0, atol=1e-12)
    start = state_free_start(plant, _settings(), data, 20, runs=2, every=1)
    assert set(start) == {"q", "r", "p0"}
    # The unscented recursion starts from the UKF's tuning on the same recordings.
    from nn_smo_ros.core.baselines import UnscentedKalmanFilter
    ukf = tune_kalman_state_free(plant, UnscentedKalmanFilter, data.u, data.y[:2],
                                 data.xhat0[:2], DT, "rk4", 20, 0, every=1)
    assert state_free_start(plant, _settings(), data, 20, runs=2, every=1,
                            recursion="unscented") == ukf.params


def test_the_unscented_recursion_trains_saves_and_runs_online_from_the_configuration(tmp_path):
    """``training.riccati_recursion: unscented``, from nn_smo_train's path to the node's."""
    from nn_smo_ros.config import load_config
    from nn_smo_ros.core.model_file import load_model_file, save_model
    from nn_smo_ros.core.online import OnlineObserver
    from nn_smo_ros.core.riccati import UnscentedRiccatiObserver
    from nn_smo_ros.experiment import configured_observer, train
    config = Path(__file__).resolve().parent.parent / "config/reverse_duffing.yaml"
    cfg = load_config(config).with_overrides({
        "training.design": "riccati", "training.riccati_recursion": "unscented",
        "training.riccati_seeds": 1, "training.calibrate": False,
        "training.trajectories": 2, "training.validation_trajectories": 1,
        "training.horizon": 1.0, "evaluation.transient": 0.5})
    trained = train(cfg, progress=False)
    assert trained.gain_network.recursion == "unscented"
    assert trained.metadata["riccati_gain"]["recursion"] == "unscented"
    path = save_model(trained.gain_network, trained.metadata, tmp_path / "ukf_riccati.pt")
    assert load_model_file(path).metadata["riccati_gain"]["recursion"] == "unscented"
    built = configured_observer(cfg.with_overrides({"observer.mode": "riccati",
                                                    "observer.model": str(path)}))
    assert type(built.observer) is UnscentedRiccatiObserver
    assert "unscented recursion" in built.description
    online = OnlineObserver(built.observer, cfg.xhat0)
    assert online.backend == "numpy", online.fast_path_problem  # sigma points on floats


def test_a_calibration_folds_into_one_gain_that_runs_as_the_tuned_one():
    plant = make_plant("reverse_duffing")
    data = _data(plant.with_coefficients({"a": 1.1, "b": 1.1}), [[0.5, 0.5]], [[-1.0, 1.0]])
    tuned = RiccatiGain(2, 1, q=1e-3, r=1e-4, p0=2.0, k0=0.7, boundary_layer=0.3, alpha=0.01)
    with torch.no_grad():
        tuned.log_q.add_(torch.tensor([0.5, -0.5], dtype=torch.float64))
    calibrated = {"a": 1.08, "b": 1.12}
    folded = calibrated_gain(tuned, {"a": 1.0, "b": 1.0}, calibrated)
    assert folded.values()["coefficients"] == pytest.approx(calibrated, rel=1e-14)
    assert {k: v for k, v in folded.values().items() if k != "coefficients"} \
        == tuned.values()
    with torch.no_grad():
        a = RiccatiObserver(plant.with_coefficients(calibrated), _settings(), tuned).rollout(
            data.t, data.u, data.y, data.xhat0)
        b = RiccatiObserver(plant, _settings(), folded).rollout(data.t, data.u, data.y,
                                                                data.xhat0)
    assert torch.allclose(a.xhat, b.xhat, rtol=0, atol=1e-12)


def test_three_stages_on_a_plant_off_its_datasheet_keep_the_calibration_it_needs():
    """With noisy outputs (σ 0.01) the calibration and its guard are the likelihood's."""
    plant = make_plant("reverse_duffing")
    truth = plant.with_coefficients({"a": 1.2, "b": 1.2})
    x0 = [[0.5, 0.5], [-0.8, 0.3], [0.2, -0.9], [0.9, 0.1], [-0.4, -0.6]]
    xhat0 = [[-1.0, 1.0], [0.5, -0.5], [1.0, 1.0], [0.0, 0.0], [0.5, 0.5]]
    data = _data(truth, x0[:3], xhat0[:3], steps=400, seed=1)
    validation = _data(truth, x0[3:], xhat0[3:], steps=400, seed=2)  # 2 runs: a paired test
    lines = []
    result = train_riccati(plant, _settings(), data, validation,
                           lambda model, recursion: {"q": 1e-3, "r": 1e-4, "p0": 1.0},
                           lambda seed: objective(DT, 2.0, 4.0, seed),
                           SmcStart(0.5, 1.0, 0.01), {"a": 1.0, "b": 1.0}, seeds=1,
                           progress=lines.append, evaluations=10)
    assert [line.split(" seed")[0].strip() for line in lines] == [
        "datasheet model", "calibrate without the SMC term",
        "datasheet model without the SMC term", "tune on the calibrated model"]
    assert measurements_noisy(data) and result.guard["objective"] == "likelihood"
    assert result.guard["noise_share"] == pytest.approx(output_noise_share(data.y).tolist())
    last = result.calibrate.history[-1]
    assert "nll" in last and "mse_ahead" not in last
    assert "mse_ahead" in result.nominal.history[-1]  # the tune stage's objective is unchanged
    # The model is calibrated without the SMC term, from one start; the tune stage takes it.
    assert not result.calibrate.observer.gain_network.smc and len(result.calibrate.tries) == 1
    # The likelihood's guard weighs it against the datasheet model's filter fitted alike.
    datasheet = result.datasheet_likelihood
    assert not datasheet.observer.gain_network.smc and len(datasheet.tries) == 1
    assert "coefficients" not in datasheet.observer.gain_network.values()
    nll = [validation_nll(d.observer, validation) for d in (result.calibrate, datasheet)]
    assert result.guard["calibrated_nll"] == pytest.approx(nll[0].mean(), rel=1e-12)
    assert result.guard["datasheet_nll"] == pytest.approx(nll[1].mean(), rel=1e-12)
    assert result.guard["resolved"] == likelihood_resolves(*nll)
    with torch.no_grad():
        taken = result.calibrate.observer.gain_network.coefficients()
    # Projected off the plant's output symmetry: a b³, all the outputs see, is kept.
    found = {k: float(v) for k, v in taken.items()}
    assert result.coefficients == plant.off_output_symmetries(found)
    assert result.coefficients["a"] * result.coefficients["b"] ** 3 == pytest.approx(
        found["a"] * found["b"] ** 3, rel=1e-9)
    # 20 % off is what the measurements resolve: the calibration is kept, and it moved
    # a b³ toward the truth's (1.2⁴ = 2.07, the datasheet's 1).
    assert result.kept == "tuned", result.record()
    assert keeps_calibration(result.tuned.val_loss, result.nominal.val_loss,
                             resolved=result.guard["resolved"])
    kept = result.gain.values()["coefficients"]
    assert kept == pytest.approx(result.coefficients, rel=1e-12)
    assert abs(math.log(kept["a"] * kept["b"] ** 3 / 1.2 ** 4)) < 0.5 * math.log(1.2 ** 4), kept
    record = result.record()
    assert set(record["stages"]) == {"calibrate", "tuned", "nominal", "datasheet_likelihood"}
    assert record["guard"] == result.guard
    # Told to calibrate nothing, only the datasheet's model is trained.
    alone = train_riccati(plant, _settings(), data, validation,
                          lambda model, recursion: {"q": 1e-3, "r": 1e-4, "p0": 1.0},
                          lambda seed: objective(DT, 2.0, 4.0, seed),
                          SmcStart(0.5, 1.0, 0.01), {}, seeds=1, evaluations=2)
    assert alone.kept == "nominal" and alone.tuned is None
    assert "coefficients" not in alone.gain.values()


def test_noise_free_outputs_calibrate_and_guard_on_the_output_predicted_ahead():
    """Without noise the likelihood is degenerate: the three stages keep the ahead objective."""
    plant = make_plant("reverse_duffing")
    truth = plant.with_coefficients({"a": 1.2, "b": 1.2})
    x0 = torch.tensor([[0.5, 0.5], [-0.8, 0.3], [0.9, 0.1]], dtype=torch.float64)
    traj = simulate(truth, x0, InputSignal(), DT, 300, "rk4", measurement_noise_std=0.0)
    zeros = torch.zeros(3, 2, dtype=torch.float64)
    data = TrainingData(t=traj.t, u=traj.u, y=traj.y[:2], xhat0=zeros[:2])
    validation = TrainingData(t=traj.t, u=traj.u, y=traj.y[2:], xhat0=zeros[2:])
    lines = []
    result = train_riccati(plant, _settings(), data, validation,
                           lambda model, recursion: {"q": 1e-3, "r": 1e-4, "p0": 1.0},
                           lambda seed: objective(DT, 1.0, 3.0, seed),
                           SmcStart(0.5, 1.0, 0.01), {"a": 1.0, "b": 1.0}, seeds=1,
                           progress=lines.append, evaluations=3)
    assert not measurements_noisy(data) and result.guard["objective"] == "ahead"
    assert [line.split(" seed")[0].strip() for line in lines] == [
        "datasheet model", "calibrate without the SMC term", "tune on the calibrated model"]
    assert result.datasheet_likelihood is None and "resolved" not in result.guard
    # The calibration's objective is the ahead one (no likelihood term), and so the guard's.
    last = result.calibrate.history[-1]
    assert "nll" not in last and "mse_ahead" in last
    assert result.kept == ("tuned" if keeps_calibration(result.tuned.val_loss,
                                                        result.nominal.val_loss) else "nominal")


def test_a_diverged_design_is_never_kept_and_never_written(monkeypatch, tmp_path):
    """A NaN validation objective once won the guard when the datasheet's was NaN too."""
    nan = float("nan")
    assert not keeps_calibration(nan, nan) and not keeps_calibration(nan, -1.0)
    assert not keeps_calibration(float("inf"), -1.0) and keeps_calibration(-1.0, nan)
    # nn_smo_train's adapter refuses to build a file from a design that diverged
    from nn_smo_ros import experiment
    from nn_smo_ros.config import ConfigError, load_config
    from nn_smo_ros.core.riccati_training import Design, RiccatiTraining
    cfg = load_config(Path(__file__).resolve().parent.parent / "config" / "reverse_duffing.yaml"
                      ).with_overrides(
        {"training.design": "riccati"})
    plant = cfg.plant
    data = _data(plant, [[0.5, 0.5]], [[0.0, 0.0]], steps=20, seed=1)
    diverged = Design(observer=None, seed=0, val_loss=nan)
    calls = []
    monkeypatch.setattr(experiment, "train_riccati", lambda *a, **k: calls.append(k) or
                        RiccatiTraining(RiccatiGain(plant.n, plant.m), "nominal", diverged,
                                        None, diverged, {}))
    monkeypatch.setattr(experiment, "state_free_start", lambda *a, **k: {})
    with pytest.raises(ConfigError, match="every learned Riccati design diverged on the "
                                          "validation data.*nothing was written"):
        experiment.train_riccati_gain(cfg, data, data, progress=False)
    # The configuration's calibration objective reaches the core; a wrong one is refused.
    assert calls[0]["calibration_objective"] == cfg.training.calibration_objective == "auto"
    assert (calls[0]["recursion"], calls[0]["calibration_recursion"]) == ("jacobian", "auto")
    with pytest.raises(ValueError, match="calibration_objective 'guess': expected one of"):
        train_riccati(plant, FilterSettings(dt=DT), data, data, lambda m, r: {}, objective, None,
                      {"a": 1.0}, calibration_objective="guess")
    with pytest.raises(ValueError, match="calibration_recursion 'sideways': expected one of"):
        train_riccati(plant, FilterSettings(dt=DT), data, data, lambda m, r: {}, objective, None,
                      {"a": 1.0}, calibration_recursion="sideways")


@pytest.mark.parametrize("calibration_recursion", ["jacobian", "unscented"])
def test_the_calibration_goes_through_its_own_recursion_and_the_gain_through_its(
        calibration_recursion):
    """The unscented gain calibrated through the Jacobian, or through itself."""
    from nn_smo_ros.core.riccati import UnscentedRiccatiObserver
    plant = make_plant("reverse_duffing")
    data = _data(plant.with_coefficients({"a": 1.1, "b": 1.1}), [[0.5, 0.5], [-0.8, 0.3]],
                 [[0.0, 0.0], [0.0, 0.0]], steps=60, seed=3)
    asked = []
    result = train_riccati(
        plant, _settings(), data, data,
        lambda model, recursion: asked.append((model is plant, recursion))
        or {"q": 1e-3, "r": 1e-4, "p0": 1.0},
        lambda seed: objective(DT, 0.5, 1.2, seed), SmcStart(0.5, 1.0, 0.01),
        {"a": 1.0, "b": 1.0}, seeds=1, evaluations=1, calibration_objective="likelihood",
        recursion="unscented", calibration_recursion=calibration_recursion)
    through = {"jacobian": RiccatiObserver, "unscented": UnscentedRiccatiObserver}
    assert type(result.calibrate.observer) is through[calibration_recursion]
    assert type(result.datasheet_likelihood.observer) is through[calibration_recursion]
    assert type(result.nominal.observer) is UnscentedRiccatiObserver
    assert type(result.tuned.observer) is UnscentedRiccatiObserver
    assert result.gain.recursion == "unscented"
    assert result.guard["recursion"] == calibration_recursion
    # Each recursion's start is tuned once on the datasheet's model, the tune stage's on its own.
    assert asked == list(dict.fromkeys([(True, "unscented"), (True, calibration_recursion)])) \
        + [(False, "unscented")]
    assert not result.selection and "calibration_selection" not in result.record()


def test_auto_calibrates_through_both_recursions_and_keeps_the_better_on_validation():
    """The default: the unscented gain calibrated through each, the better kept design kept."""
    from nn_smo_ros.core.riccati import UnscentedRiccatiObserver
    from nn_smo_ros.core.riccati_training import (calibration_recursions, kept_val_loss,
                                                  pick_calibration)
    assert calibration_recursions("unscented", "auto") == ("jacobian", "unscented")
    assert calibration_recursions("jacobian", "auto") == ("jacobian",)
    # Without noise (the calibration fits the output ahead) the Jacobian's alone.
    assert calibration_recursions("unscented", "auto", likelihood=False) == ("jacobian",)
    assert calibration_recursions("unscented", "unscented", likelihood=False) == ("unscented",)
    plant = make_plant("reverse_duffing")
    data = _data(plant.with_coefficients({"a": 1.1, "b": 1.1}), [[0.5, 0.5], [-0.8, 0.3]],
                 [[0.0, 0.0], [0.0, 0.0]], steps=60, seed=3)
    lines = []
    train = lambda through: train_riccati(  # noqa: E731
        plant, _settings(), data, data, lambda model, recursion: {"q": 1e-3, "r": 1e-4,
                                                                  "p0": 1.0},
        lambda seed: objective(DT, 0.5, 1.2, seed), SmcStart(0.5, 1.0, 0.01),
        {"a": 1.0, "b": 1.0}, seeds=1, evaluations=1, calibration_objective="likelihood",
        recursion="unscented", calibration_recursion=through, progress=lines.append)
    result = train("auto")
    alone = {r: train(r) for r in ("jacobian", "unscented")}  # each as forced
    losses = {r: kept_val_loss(t) for r, t in alone.items()}
    picked = pick_calibration({r: (t.kept, losses[r]) for r, t in alone.items()})
    assert result.selection == {"picked": picked, "val_loss": losses,
                                "kept": {r: t.kept for r, t in alone.items()}}
    assert result.guard == alone[picked].guard and result.kept == alone[picked].kept
    assert result.record()["calibration_selection"] == result.selection
    assert type(result.tuned.observer) is UnscentedRiccatiObserver
    assert torch.equal(torch.nn.utils.parameters_to_vector(result.gain.parameters()),
                       torch.nn.utils.parameters_to_vector(alone[picked].gain.parameters()))
    assert any(line.endswith("(jacobian calibration)") for line in lines)
    assert any(line.endswith("(unscented calibration)") for line in lines)


def _noise_free_rossler(steps=300):
    """Run 2 of the Rössler +10 % cell's training set: y = x2 without noise."""
    truth = make_plant("rossler").with_coefficients({"a": 0.22, "b": 0.22, "c": 6.27})
    x0 = torch.tensor([[3.1108, 1.7187, 0.8477]], dtype=torch.float64)
    traj = simulate(truth, x0, InputSignal(), DT, steps, "rk4", measurement_noise_std=0.0)
    return TrainingData(t=traj.t, u=traj.u, y=traj.y,
                        xhat0=torch.tensor([[0.4543, -3.1048, 3.9409]], dtype=torch.float64))


def test_an_smc_start_that_diverges_next_to_a_deadbeat_kalman_gain_is_lowered():
    """The config's k0 = 5 beside R = 1e-8 sent every SMC design of that cell to NaN."""
    plant, data = make_plant("rossler"), _noise_free_rossler()
    settings = FilterSettings(dt=DT, integrator="rk4")
    trained = objective(DT, 10.0, float(data.t[-1]), 0)
    start = {"q": 1e-5, "r": 1e-8, "p0": 3.0}

    def observer(k0):
        return RiccatiObserver(plant, settings, RiccatiGain(3, 1, q=1e-5, r=1e-8, p0=3.0,
                                                            k0=k0, boundary_layer=1.0,
                                                            alpha=0.01))

    strong = observer(5.0)
    with torch.no_grad():
        assert not math.isfinite(float(observer_loss(strong, data, trained)["loss"]))
    assert finite_smc_start(strong, data, trained) == 1
    assert strong.gain_network.values()["k0"] == pytest.approx(0.5, rel=1e-12)
    with torch.no_grad():
        assert math.isfinite(float(observer_loss(strong, data, trained)["loss"]))
    mild = observer(0.5)
    assert finite_smc_start(mild, data, trained) == 0
    assert mild.gain_network.values()["k0"] == pytest.approx(0.5, rel=1e-12)
    # Through the design the bench and nn_smo_train share: the term stays on, is
    # trained from the lowered start, and the try says so.
    design = train_design(plant, settings, data, data, start, SmcStart(5.0, 1.0, 0.01), None,
                          1, lambda seed: trained, evaluations=2)
    assert design.tries[0]["smc_start_lowered"] == 1
    assert design.observer.gain_network.smc and math.isfinite(design.val_loss)
    # Without the SMC term nothing is lowered.
    plain = RiccatiObserver(plant, settings, RiccatiGain(3, 1, q=1e-5, r=1e-8, p0=3.0))
    assert finite_smc_start(plain, data, trained) == 0


def test_a_seed_that_moves_an_unmeasured_state_out_of_the_declared_box_is_never_kept():
    """
    Check that a design whose estimates leave the plant's box is implausible.

    The harmonic oscillator's output sees only k·x3: the +10 % cell's calibration sent k to
    866 and fitted the outputs better with x3 a 866th of its range [1, 4].
    """
    truth = make_plant("harmonic_oscillator").with_coefficients({"k": 1.1})
    x0 = torch.tensor([[1.5, -0.5, 2.5], [-1.0, 1.0, 1.5], [0.5, 1.5, 3.5]],
                      dtype=torch.float64)
    traj = simulate(truth, x0, InputSignal(), DT, 800, "rk4", measurement_noise_std=0.0)
    data = TrainingData(t=traj.t, u=traj.u, y=traj.y,
                        xhat0=torch.tensor([[1.0, 1.0, 2.0]] * 3, dtype=torch.float64))
    settings = FilterSettings(dt=DT, integrator="rk4")

    def model(k):
        return make_plant("harmonic_oscillator").with_coefficients({"k": k})

    def share(k):
        gain = RiccatiGain(3, 1, q=1e-4, r=1e-6, p0=3.0)
        return outside_box_share(RiccatiObserver(model(k), settings, gain), data)

    assert share(866.0) > 0.99  # x3 near 1.1 · 2.5 / 866, below the box's 1 - 0.3
    for k in (0.9, 1.0, 1.1):  # within the mismatch, x3's scale stays in the widened box
        assert share(k) == 0.0
    # A plant that declares no box is never judged by one.
    gain = RiccatiGain(3, 1, q=1e-4, r=1e-6, p0=3.0)
    rossler = RiccatiObserver(make_plant("rossler"), settings, gain)
    assert outside_box_share(rossler, _noise_free_rossler()) == 0.0
    # Through the design the bench and nn_smo_train share: it fits the outputs, and is
    # still scored as implausible, so the tune stage and the guard pass it over.
    design = train_design(model(866.0), settings, data, data,
                          {"q": 1e-4, "r": 1e-6, "p0": 3.0}, None, None, 1,
                          lambda seed: objective(DT, 10.0, float(data.t[-1]), seed),
                          evaluations=1)
    assert math.isfinite(design.tries[0]["val_loss"]) and design.tries[0]["outside_box"] == 1.0
    assert design.val_loss == math.inf
    assert not keeps_calibration(design.val_loss, -36.3)
    # A calibration that is implausible is not tuned: the datasheet's design is kept.
    result = train_riccati(model(866.0), settings, data, data,
                           lambda m, r: {"q": 1e-4, "r": 1e-6, "p0": 3.0},
                           lambda seed: objective(DT, 10.0, float(data.t[-1]), seed), None,
                           {"k": 866.0}, seeds=1, evaluations=1)
    assert result.calibrate.val_loss == math.inf and result.calibrate.tries[0]["outside_box"] > 0.5
    assert result.tuned is None and result.kept == "nominal"
    # Noise-free outputs: the calibration was the output predicted ahead's, alone.
    assert result.guard["objective"] == "ahead" and result.datasheet_likelihood is None


def test_l_bfgs_b_follows_a_narrow_valley_of_the_coefficients():
    """
    Check that :func:`fit_lbfgs_b` calibrates along system 4's valley.

    Scaling a and b together moves the objective little, one against the other a lot.
    Adam's equal steps in each coordinate crossed that valley, and torch's L-BFGS stalled:
    on the +10 % cell the calibration without the SMC term ended at its start.
    """
    plant = make_plant("sanfelice")
    truth = plant.with_coefficients({"a": 1.1, "b": 1.1})
    x0 = torch.tensor([[1.0, -1.0], [-0.5, 1.5]], dtype=torch.float64)
    traj = simulate(truth, x0, InputSignal(), DT, 300, "rk4", measurement_noise_std=0.0)
    data = TrainingData(t=traj.t, u=traj.u, y=traj.y,
                        xhat0=torch.zeros(2, 2, dtype=torch.float64))
    gain = RiccatiGain(2, 1, q=1e-6, r=1e-8, p0=3.0, coefficients={"a": 1.0, "b": 1.0})
    observer = RiccatiObserver(plant, FilterSettings(dt=DT, integrator="rk4"), gain)
    result = fit_lbfgs_b(observer, data, objective(DT, 2.0, 3.0, 0), 15)
    start = result.history[0]["loss"]
    assert result.best_loss < start - 2.0, (start, result.best_loss)
    found = gain.values()["coefficients"]
    assert abs(math.log(found["a"] / found["b"])) < 0.05, found  # on the valley's floor
    assert min(found.values()) > 1.05, found  # and along it, most of the way to the truth
    # The kept parameters are the best rollout's, and each rollout is in the history.
    assert all(h["phase"] == "lbfgs_b" for h in result.history)
    assert result.best_loss == min(h["loss"] for h in result.history if math.isfinite(h["loss"]))
    with torch.no_grad():
        assert float(observer_loss(observer, data, objective(DT, 2.0, 3.0, 0))["loss"]) \
            == pytest.approx(result.best_loss, abs=1e-9)


def test_the_learned_initial_covariance_stays_within_ten_widths_of_the_box():
    """
    Check that no seed learns an initial variance far beyond the plant's box.

    Unbounded, the harmonic oscillator's −10 % design learned 5.9e11 on x3 (box [1, 4])
    beside an R of 1e-17, and its first updates threw x3 to thousands on 2 of 100 runs.
    """
    plant = make_plant("harmonic_oscillator")
    np.testing.assert_allclose(initial_variance_bound(plant), [60.0 ** 2, 100.0 ** 2, 30.0 ** 2])
    # Without a box, the initial conditions' and estimates' ranges: Rössler's are [-5, 5]²×[0, 5].
    np.testing.assert_allclose(initial_variance_bound(make_plant("rossler")),
                               [100.0 ** 2, 100.0 ** 2, 50.0 ** 2])
    truth = plant.with_coefficients({"k": 0.9})
    x0 = torch.tensor([[1.5, -0.5, 2.5], [-1.0, 1.0, 1.5]], dtype=torch.float64)
    traj = simulate(truth, x0, InputSignal(), DT, 300, "rk4", measurement_noise_std=0.0)
    data = TrainingData(t=traj.t, u=traj.u, y=traj.y,
                        xhat0=torch.tensor([[1.0, 1.0, 2.0]] * 2, dtype=torch.float64))
    settings = FilterSettings(dt=DT, integrator="rk4")
    start = {"q": 1e-9, "r": 1e-8, "p0": 1e12}  # every variance far above its bound
    design = train_design(plant, settings, data, data, start, None, None, 1,
                          lambda seed: objective(DT, 1.0, float(data.t[-1]), seed),
                          evaluations=3)
    p0 = np.array(design.tries[0]["values"]["p0"])
    assert np.all(p0 <= initial_variance_bound(plant) * (1 + 1e-9)), p0
    assert math.isfinite(design.val_loss)
    # fit_lbfgs_b clips the start into the bounds, and refuses a bound it cannot apply.
    gain = RiccatiGain(3, 1, q=1e-9, r=1e-8, p0=1e12)
    observer = RiccatiObserver(plant, settings, gain)
    result = fit_lbfgs_b(observer, data, objective(DT, 1.0, float(data.t[-1]), 0), 1,
                         {"log_p0": (-np.inf, math.log(4.0))})
    assert np.all(gain.p0().detach().numpy() <= 4.0 * (1 + 1e-9))
    clipped = RiccatiObserver(plant, settings, RiccatiGain(3, 1, q=1e-9, r=1e-8, p0=4.0))
    with torch.no_grad():
        first = observer_loss(clipped, data, objective(DT, 1.0, float(data.t[-1]), 0))["loss"]
    assert result.history[0]["loss"] == pytest.approx(float(first), abs=1e-9)
    with pytest.raises(ValueError, match=r"bounds for \['log_P0'\]: not learned"):
        fit_lbfgs_b(observer, data, objective(DT, 1.0, float(data.t[-1]), 0), 1,
                    {"log_P0": (0.0, 1.0)})


def test_the_calibration_fits_the_innovations_likelihood_under_the_filters_own_covariance():
    """
    Check stage 1's objective: ``mean(log det S_k + s_kᵀ S_k⁻¹ s_k)``, step by step.

    With 1 % output noise the output predicted ahead from a noisy estimate favours damped
    coefficients (modified Sanfelice −10 %: a 0.385 for 0.9); the likelihood does not.
    """
    plant = make_plant("reverse_duffing")
    data = _data(plant, [[0.5, 0.5], [-0.8, 0.3]], [[-1.0, 1.0], [0.5, -0.5]], steps=120)
    gain = RiccatiGain(2, 1, q=1e-4, r=1e-3, p0=1.0, coefficients={"a": 1.0, "b": 1.0})
    observer = RiccatiObserver(plant, _settings(), gain)
    settings = likelihood_objective(0)
    assert settings.innovation_nll_weight == 1.0 and settings.ahead_steps == 0
    with torch.no_grad():
        terms = observer_loss(observer, data, settings)
        out = observer.rollout(data.t, data.u, data.y, data.xhat0)
    expected = []
    for b in range(2):
        for k in range(data.t.shape[0] - 1):
            s = data.y[b, k] - plant.output(out.xhat[b, k:k + 1])[0]
            cov = out.innovation_cov[b, k]
            expected.append(float(torch.logdet(cov) + s @ torch.linalg.solve(cov, s)))
    assert float(terms["nll"]) == pytest.approx(np.mean(expected), rel=1e-12)
    assert float(terms["loss"]) == pytest.approx(np.mean(expected), rel=1e-12)  # alone
    # Each run's mean, for the likelihood's guard: the same sums, per run.
    runs = validation_nll(observer, data)
    steps = data.t.shape[0] - 1
    assert runs.shape == (2,) and runs == pytest.approx(
        [np.mean(expected[:steps]), np.mean(expected[steps:])], rel=1e-12)
    # Its gradient reaches the coefficients and the noise constants.
    loss = observer_loss(observer, data, settings)["loss"]
    loss.backward()
    assert all(torch.isfinite(p.grad).all() and p.grad.abs().sum() > 0
               for p in (gain.log_coefficient_scale, gain.log_r, gain.log_q))
    # An observer without innovation covariances (not a filter) is refused by name.
    with pytest.raises(ValueError, match="needs a filter"):
        innovation_nll(type("Plain", (), {"innovation_cov": None})(), data.y.reshape(-1, 1))


def test_a_kept_calibration_comes_before_the_datasheet_design_then_the_lower_objective():
    from nn_smo_ros.core.riccati_training import pick_calibration
    nan, inf = float("nan"), float("inf")
    # Both kept: the lower objective; the first on a tie.
    assert pick_calibration({"jacobian": ("tuned", -5.15), "unscented": ("tuned", -5.17)}) \
        == "unscented"
    assert pick_calibration({"jacobian": ("tuned", -5.0), "unscented": ("tuned", -5.0)}) \
        == "jacobian"
    # A calibration its guard kept on the likelihood (tying the shared datasheet design on
    # the objective, a little worse) beats the other recursion's datasheet design.
    assert pick_calibration({"jacobian": ("nominal", -3.08), "unscented": ("tuned", -3.07)}) \
        == "unscented"
    # Neither kept: the shared datasheet design, the first; NaN counts as infinite.
    assert pick_calibration({"jacobian": ("nominal", -3.08), "unscented": ("nominal", -3.08)}) \
        == "jacobian"
    assert pick_calibration({"jacobian": ("tuned", nan), "unscented": ("tuned", -1.0)}) \
        == "unscented"
    assert pick_calibration({"jacobian": ("tuned", inf), "unscented": ("tuned", nan)}) \
        == "jacobian"
