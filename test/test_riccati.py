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
The learned Riccati gain (issue 17, design 2): a gain with memory, trained without states.

It is the EKF when its constants are isotropic and its SMC term off; its filtered
estimate has used the measurement at its stamp; its SMC term is the paper's; and the
trainer lowers its state-free objective from a poor start.
"""
import math

import pytest
import torch

from nn_smo_ros.core import make_plant, simulate
from nn_smo_ros.core.baselines import (ExtendedKalmanFilter, FilterSettings,
                                       UnscentedKalmanFilter)
from nn_smo_ros.core.observer import adaptive_smc_term
from nn_smo_ros.core.riccati import (RiccatiGain, RiccatiObserver, UnscentedRiccatiObserver,
                                     riccati_observer)
from nn_smo_ros.core.signals import InputSignal
from nn_smo_ros.core.training import (TrainingData, TrainingSettings, observer_loss,
                                      prediction_errors, train_gain_network)

pytestmark = pytest.mark.unit
DT = 0.01


def _noisy_duffing(steps=300, std=0.01, seed=0):
    plant = make_plant("reverse_duffing")
    x0 = torch.tensor([[0.5, 0.5], [-0.8, 0.3], [0.2, -0.9]], dtype=torch.float64)
    traj = simulate(plant, x0, InputSignal(), DT, steps, "rk4", measurement_noise_std=std,
                    seed=seed)
    xhat0 = torch.tensor([[-1.0, 1.0], [0.5, -0.5], [1.0, 1.0]], dtype=torch.float64)
    return plant, traj, xhat0


def _settings():
    return FilterSettings(dt=DT, integrator="rk4", estimate_lower=[-5.0, -5.0],
                          estimate_upper=[5.0, 5.0])


def test_isotropic_constants_without_smc_are_the_ekf():
    plant, traj, xhat0 = _noisy_duffing()
    settings = _settings()
    settings.q, settings.r, settings.p0 = 1e-3, 1e-4, 3.0
    ekf = ExtendedKalmanFilter(plant, settings).rollout(traj.t, traj.u, traj.y, xhat0)
    with torch.no_grad():
        ours = RiccatiObserver(plant, settings, RiccatiGain(plant.n, plant.m, q=1e-3, r=1e-4,
                                                            p0=3.0)
                               ).rollout(traj.t, traj.u, traj.y, xhat0)
    for a, b in ((ekf.xhat, ours.xhat), (ekf.filtered, ours.filtered),
                 (ekf.innovation_cov, ours.innovation_cov)):
        assert a.shape == b.shape
        assert torch.allclose(a, b, rtol=0, atol=1e-12)
    assert ours.filtered.shape == (3, traj.t.shape[0] - 1, plant.n)


def test_the_filtered_estimate_has_used_the_measurement_at_its_stamp():
    plant, traj, xhat0 = _noisy_duffing(std=0.0)
    with torch.no_grad():
        out = RiccatiObserver(plant, _settings(), RiccatiGain(plant.n, plant.m, q=1e-2,
                                                              r=1e-8, p0=1.0)
                              ).rollout(traj.t, traj.u, traj.y, xhat0)
    y = traj.y[:, :-1]
    before = (y - plant.output(out.xhat[:, :-1].reshape(-1, plant.n)).reshape(y.shape)).abs()
    after = (y - plant.output(out.filtered.reshape(-1, plant.n)).reshape(y.shape)).abs()
    # With R tiny the update nearly interpolates y_k: the filtered output is y_k itself.
    assert float(after.max()) < 1e-4 * float(before.max())
    assert torch.allclose(out.correction, out.filtered - out.xhat[:, :-1], atol=1e-15)


def test_the_unscented_recursion_without_smc_is_the_ukf():
    plant, traj, xhat0 = _noisy_duffing()
    settings = _settings()
    settings.q, settings.r, settings.p0 = 1e-3, 1e-4, 3.0
    ukf = UnscentedKalmanFilter(plant, settings).rollout(traj.t, traj.u, traj.y, xhat0)
    gain = RiccatiGain(plant.n, plant.m, q=1e-3, r=1e-4, p0=3.0, recursion="unscented")
    observer = riccati_observer(plant, settings, gain)
    assert type(observer) is UnscentedRiccatiObserver
    with torch.no_grad():
        ours = observer.rollout(traj.t, traj.u, traj.y, xhat0)
    for a, b in ((ukf.xhat, ours.xhat), (ukf.filtered, ours.filtered),
                 (ukf.innovation_cov, ours.innovation_cov)):
        assert torch.allclose(a, b, rtol=0, atol=1e-12)
    # The Jacobian recursion on the same constants is another filter on this cubic plant.
    with torch.no_grad():
        jacobian = riccati_observer(plant, settings, RiccatiGain(
            plant.n, plant.m, q=1e-3, r=1e-4, p0=3.0)).rollout(traj.t, traj.u, traj.y, xhat0)
    assert float((jacobian.xhat - ours.xhat).abs().max()) > 1e-6
    assert gain.spec()["recursion"] == "unscented" and gain.values()["recursion"] == "unscented"


@pytest.mark.parametrize("recursion, baseline", [("jacobian", ExtendedKalmanFilter),
                                                 ("unscented", UnscentedKalmanFilter)])
def test_the_smc_term_is_the_paper_s_added_to_the_kalman_update(recursion, baseline):
    plant, traj, xhat0 = _noisy_duffing(steps=5)
    gain = RiccatiGain(plant.n, plant.m, q=1e-3, r=1e-3, p0=1.0, k0=5.0, boundary_layer=0.2,
                       alpha=0.01, recursion=recursion)
    ours = riccati_observer(plant, _settings(), gain)
    plain = baseline(plant, FilterSettings(dt=DT, q=1e-3, r=1e-3, p0=1.0, integrator="rk4"))
    cov = plain.initial_covariance(xhat0)
    y = traj.y[:, 0]
    with torch.no_grad():
        x_smc, p_smc, s_smc = ours.update(xhat0, cov, y)
    x_plain, p_plain, s_plain = plain.update(xhat0, cov, y)
    # The innovation through a linear output: the sigma points' mean output is h(x̂) to
    # round-off, and H is the output's Jacobian for both recursions.
    nu = adaptive_smc_term(y - plant.output(xhat0), plant.output_jacobian(xhat0), 5.0, 0.01, 0.2)
    assert torch.allclose(x_smc - x_plain, DT * nu, atol=1e-14)
    assert float((DT * nu).abs().max()) > 1e-3  # the term is not negligible here
    # P is the Kalman one (the learned constants pass through exp(log), hence not equal)
    assert torch.allclose(p_smc, p_plain, rtol=1e-14)
    assert torch.allclose(s_smc, s_plain, rtol=1e-14)
    # The SMC constants and R are learned through the update.
    ours.update(xhat0, cov, y)[0].sum().backward()
    assert float(gain.log_k0.grad.abs()) > 0 and float(gain.log_r.grad.abs().sum()) > 0
    off = RiccatiGain(plant.n, plant.m)
    assert off.k0() is None and "k0" not in off.values()


def test_constants_are_refused_clearly():
    with pytest.raises(ValueError, match="q must be a positive finite number, got -1"):
        RiccatiGain(2, 1, q=-1.0)
    with pytest.raises(ValueError, match=r"recursion 'sigma', expected one of \['jacobian', "
                                         r"'unscented'\]"):
        RiccatiGain(2, 1, recursion="sigma")
    with pytest.raises(ValueError, match=r"gain is for n=3, m=1; plant 'reverse_duffing' has "
                                         r"n=2, m=1"):
        RiccatiObserver(make_plant("reverse_duffing"), _settings(), RiccatiGain(3, 1))


def _objective(late_start):
    return TrainingSettings(adam_steps=6, adam_lr=0.3, lbfgs_steps=0, weight_penalty=0.0,
                            mse_d_weight=0.0, mse_y_weight=0.0, ahead_steps=20,
                            ahead_late_weight=1.0, late_start=late_start, ahead_every=5,
                            log_terms=True, log_every=1)


def test_training_from_measurements_lowers_the_objective_and_the_state_error():
    plant, traj, xhat0 = _noisy_duffing(steps=400, std=0.01)
    data = TrainingData(traj.t, traj.u, traj.y, xhat0)
    # A poor start: the model trusted blindly, the first estimate too.
    observer = RiccatiObserver(plant, _settings(), RiccatiGain(plant.n, plant.m, q=1e-6,
                                                               r=0.1, p0=1e-2, k0=0.5))
    settings = _objective(late_start=2.0)
    settings.adam_steps, settings.adam_lr = 8, 0.5

    def state_rmse():
        with torch.no_grad():
            xhat = observer.rollout(traj.t, traj.u, traj.y, xhat0).xhat
        return float((xhat[:, 200:] - traj.x[:, 200:]).pow(2).mean().sqrt())

    with torch.no_grad():
        start = float(observer_loss(observer, data, settings)["loss"])
    rmse_start = state_rmse()
    result = train_gain_network(observer, data, settings, progress=False)
    assert result.best_loss < start - 5.0  # e^5 on the product of the two windows' errors
    assert state_rmse() < 0.2 * rmse_start  # 0.33 -> 0.02 when written
    assert all(math.isfinite(v) for v in observer.gain_network.values()["q"])


def test_log_terms_add_the_logarithms_of_the_prediction_windows():
    plant, traj, xhat0 = _noisy_duffing(steps=200)
    data = TrainingData(traj.t, traj.u, traj.y, xhat0)
    observer = RiccatiObserver(plant, _settings(), RiccatiGain(plant.n, plant.m))
    settings = _objective(late_start=1.0)
    with torch.no_grad():
        terms = observer_loss(observer, data, settings)
        starts, errors = prediction_errors(observer, observer.rollout(
            traj.t, traj.u, traj.y, xhat0).xhat, data, 20, every=5)
    assert torch.equal(starts, torch.arange(0, 201 - 20, 5))
    late = traj.t[starts] >= 1.0
    assert float(terms["mse_ahead"]) == pytest.approx(float(errors.mean()), rel=1e-12)
    assert float(terms["mse_ahead_late"]) == pytest.approx(float(errors[:, late].mean()),
                                                           rel=1e-12)
    assert float(terms["loss"]) == pytest.approx(
        math.log(float(errors.mean())) + math.log(float(errors[:, late].mean())), rel=1e-9)
    # every=1 holds every=5's starts among its own
    all_starts, all_errors = prediction_errors(observer, observer.rollout(
        traj.t, traj.u, traj.y, xhat0).xhat.detach(), data, 20)
    assert torch.allclose(all_errors[:, ::5], errors, rtol=1e-12)
    with pytest.raises(ValueError, match="ahead_late_weight needs training.ahead_steps > 0"):
        observer_loss(observer, data, TrainingSettings(ahead_late_weight=1.0))


def test_calibration_learns_the_coefficients_of_the_plant_that_made_the_logs():
    """A +10 % plant's measurements pull the model's coefficients towards the truth."""
    truth = make_plant("reverse_duffing", params={"a": 1.1, "b": 1.1})
    x0 = torch.tensor([[0.5, 0.5], [-0.8, 0.3], [0.2, -0.9]], dtype=torch.float64)
    traj = simulate(truth, x0, InputSignal(), DT, 400, "rk4", measurement_noise_std=0.002)
    plant = make_plant("reverse_duffing")
    gain = RiccatiGain(plant.n, plant.m, q=1e-4, r=1e-4, p0=1.0,
                       coefficients={"a": 1.0, "b": 1.0})
    assert gain.values()["coefficients"] == {"a": 1.0, "b": 1.0}
    observer = RiccatiObserver(plant, _settings(), gain)
    settings = _objective(late_start=2.0)
    settings.adam_steps, settings.adam_lr = 10, 0.05
    train_gain_network(observer, TrainingData(traj.t, traj.u, traj.y, x0 * 0.5), settings,
                       progress=False)
    learned = gain.values()["coefficients"]
    assert abs(learned["a"] - 1.1) < 0.5 * 0.1 and abs(learned["b"] - 1.1) < 0.5 * 0.1
    assert plant.params == {"a": 1.0, "b": 1.0}  # the nominal plant is left alone
    assert observer.plant.params["a"] is not plant.params["a"]


def test_a_plant_copy_takes_differentiable_coefficients():
    tanks = make_plant("three_tank")
    s_t = torch.tensor(0.02, dtype=torch.float64, requires_grad=True)
    twin = tanks.with_coefficients({"S_T": s_t})
    x = torch.tensor([[0.4, 0.3, 0.2]], dtype=torch.float64)
    u = torch.tensor([[1e-4, 5e-5]], dtype=torch.float64)
    twin.vector_field(x, u).sum().backward()
    assert s_t.grad is not None and torch.isfinite(s_t.grad)
    assert float(twin.input_matrix(x)[0, 0]) == pytest.approx(1 / 0.02)
    assert tanks.params["S_T"] == 0.0154 and float(tanks.input_matrix(x)[0, 0]) == \
        pytest.approx(1 / 0.0154)
    with pytest.raises(Exception, match=r"has no parameter\(s\) \['k'\]"):
        tanks.with_coefficients({"k": 1.0})
