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
A filter run online, one measurement at a time (issue 17: the nodes run the new designs).

The online observer carries a filter's covariance from tick to tick, resets it with the
estimate, and reports both forms, x̂(k|k−1) and x̂(k|k), the same as the batched rollout
to round-off; a preview moves only the mean.
"""
import numpy as np
import pytest
import torch

from nn_smo_ros.core import make_plant, simulate
from nn_smo_ros.core.baselines import (ExtendedKalmanFilter, FilterSettings,
                                       UnscentedKalmanFilter)
from nn_smo_ros.core.fast_filter import FloatFilterStep, FloatUnscentedStep, drift_jacobian
from nn_smo_ros.core.fast_path import NumpyPlant
from nn_smo_ros.core.observer import Observer, ObserverSettings
from nn_smo_ros.core.online import OnlineObserver
from nn_smo_ros.core.riccati import RiccatiGain, RiccatiObserver, riccati_observer
from nn_smo_ros.core.signals import InputSignal
from nn_smo_ros.core.systems import PLANTS

pytestmark = pytest.mark.unit
DT = 0.01


def _duffing(steps=200):
    plant = make_plant("reverse_duffing")
    x0 = torch.tensor([[0.5, 0.5]], dtype=torch.float64)
    traj = simulate(plant, x0, InputSignal(), DT, steps, "rk4", measurement_noise_std=0.01,
                    seed=3)
    return plant, traj, torch.tensor([[-1.0, 1.0]], dtype=torch.float64)


def _riccati(plant, recursion="jacobian"):
    settings = FilterSettings(dt=DT, integrator="rk4", estimate_lower=[-5.0, -5.0],
                              estimate_upper=[5.0, 5.0])
    gain = RiccatiGain(plant.n, plant.m, q=2e-3, r=1e-4, p0=3.0, k0=0.5, boundary_layer=0.3,
                       alpha=0.01, coefficients={"a": 1.0, "b": 1.0}, recursion=recursion)
    with torch.no_grad():
        gain.log_coefficient_scale.copy_(torch.tensor([0.05, -0.03]))
        gain.log_q.add_(torch.tensor([0.0, 1.0]))
    return riccati_observer(plant, settings, gain)


def _is_p0(cov):
    p0 = torch.diag_embed(torch.full((1, 2), 3.0, dtype=torch.float64))
    return torch.allclose(cov, p0, rtol=1e-15, atol=0)  # 3 = exp(log 3) to round-off


def _online_run(online, traj):
    ups = [online.update(float(t), y)
           for t, y in zip(traj.t[:-1].numpy(), traj.y[0, :-1].numpy())]
    return (np.array([u.xhat for u in ups]), np.array([u.filtered for u in ups]),
            ups)


@pytest.mark.parametrize("recursion", ["jacobian", "unscented"])
@pytest.mark.parametrize("fast_path", [True, False])
def test_the_riccati_observer_online_is_its_rollout_tick_by_tick(fast_path, recursion):
    plant, traj, xhat0 = _duffing()
    observer = _riccati(plant, recursion)
    with torch.no_grad():
        batch = observer.rollout(traj.t, traj.u, traj.y, xhat0)
    online = OnlineObserver(observer, xhat0[0].tolist(), fast_path=fast_path)
    # On floats (fast_filter, checked against torch at load) or through torch.
    assert online.backend == ("numpy" if fast_path else "torch")
    assert online.fast_path_problem == ("" if fast_path else "disabled")
    if fast_path:  # the sigma points' float step for the unscented recursion
        assert type(online.filter.fast) is (FloatUnscentedStep if recursion == "unscented"
                                            else FloatFilterStep)
    online.warm_up()  # as the node does: throw-away steps that must leave P at P0
    predicted, filtered, ups = _online_run(online, traj)
    np.testing.assert_allclose(predicted, batch.xhat[0, :-1].numpy(), rtol=0, atol=1e-12)
    np.testing.assert_allclose(filtered, batch.filtered[0].numpy(), rtol=0, atol=1e-12)
    # The filtered estimate has used y_k: its output is nearer y_k than the prediction's.
    y = traj.y[0, :-1].numpy()
    assert np.abs(y - plant.output(torch.from_numpy(filtered)).numpy()).mean() \
        < np.abs(y - np.array([u.yhat for u in ups])).mean()
    # The covariance it carries is the rollout's last one: it shrank from P0.
    assert float(torch.trace(online.filter.cov[0])) < 0.5 * 3.0 * plant.n


def test_a_reset_starts_the_covariance_again_from_p0():
    plant, traj, xhat0 = _duffing(100)
    online = OnlineObserver(_riccati(plant), xhat0[0].tolist())
    first, first_filtered, _ = _online_run(online, traj)
    online.reset()
    assert _is_p0(online.filter.cov)
    again, again_filtered, _ = _online_run(online, traj)
    np.testing.assert_array_equal(first, again)
    np.testing.assert_array_equal(first_filtered, again_filtered)


@pytest.mark.parametrize("recursion", ["jacobian", "unscented"])
@pytest.mark.parametrize("fast_path", [True, False])
def test_a_gap_grows_the_covariance_and_a_preview_leaves_it_alone(fast_path, recursion):
    plant, traj, xhat0 = _duffing(60)
    t, y = traj.t.numpy(), traj.y[0].numpy()
    online = OnlineObserver(_riccati(plant, recursion), xhat0[0].tolist(),
                            fast_path=fast_path)
    for k in range(30):
        online.update(float(t[k]), y[k])
    settled, x30 = online.filter.cov.clone(), torch.from_numpy(online.xhat.copy())
    preview = online.preview(float(t[35]))
    assert preview is not None and preview.steps == 6
    assert torch.equal(online.filter.cov, settled)  # a preview moves the mean only
    update = online.update(float(t[36]), y[36])  # samples 30..35 lost
    assert update.event == "gap_predicted" and update.predicted_steps == 6
    # The gap was bridged as a Kalman filter bridges it: mean and P predicted six times
    # (P grows by Q dt each), then the update with y_36 used that grown P.
    filt = online.filter.filter
    x, cov = x30, settled
    with torch.no_grad():
        for _ in range(6):
            x, cov = filt.predict(x, cov, None)
            x = filt.bounds.apply(x)
        post, nxt, cov, _ = filt.filter_step(x, cov, torch.from_numpy(y[36:37]), None)
    np.testing.assert_allclose(update.xhat, x[0].numpy(), rtol=0, atol=1e-12)
    np.testing.assert_allclose(update.filtered, post[0].numpy(), rtol=0, atol=1e-12)
    assert torch.allclose(online.filter.cov, cov, rtol=0, atol=1e-14)
    grown = settled
    with torch.no_grad():
        for _ in range(6):
            _, grown = filt.predict(x30, grown, None)
    assert float(grown[0, 0, 0]) > float(settled[0, 0, 0])


def _tanks(steps, seed):
    """Three tanks under square-wave pumps: the plant, its run, the observers' start."""
    plant = make_plant("three_tank")
    x0 = torch.tensor([[0.4, 0.3, 0.2]], dtype=torch.float64)
    signal = InputSignal(kind="square", p=2, u_max=[5e-5], u_min=[1e-5], frequency=0.05)
    traj = simulate(plant, x0, signal, 0.1, steps, "rk4", measurement_noise_std=1e-3,
                    seed=seed)
    return plant, traj, torch.tensor([[0.3, 0.3, 0.3]], dtype=torch.float64)


def _online_with_inputs(online, traj):
    ups = []
    for k in range(len(traj.t) - 1):
        online.set_input(traj.u[k].numpy(), float(traj.t[k]))
        ups.append(online.update(float(traj.t[k]), traj.y[0, k].numpy()))
    return ups


def test_the_classical_filters_run_online_too_with_inputs():
    plant, traj, xhat0 = _tanks(300, 1)
    for cls in (ExtendedKalmanFilter, UnscentedKalmanFilter):
        filt = cls(plant, FilterSettings(dt=0.1, q=1e-6, r=1e-6, p0=1e-2, integrator="rk4"))
        with torch.no_grad():
            batch = filt.rollout(traj.t, traj.u, traj.y, xhat0)
        online = OnlineObserver(filt, xhat0[0].tolist())
        assert online.backend == "numpy" and online.fast_path_problem == ""  # both on floats
        ups = _online_with_inputs(online, traj)
        np.testing.assert_allclose(np.array([u.xhat for u in ups]), batch.xhat[0, :-1].numpy(),
                                   rtol=0, atol=1e-12, err_msg=cls.__name__)
        np.testing.assert_allclose(np.array([u.filtered for u in ups]),
                                   batch.filtered[0].numpy(), rtol=0, atol=1e-12,
                                   err_msg=cls.__name__)


def test_a_diverged_filter_is_reset_with_its_covariance():
    plant, traj, xhat0 = _duffing(20)
    online = OnlineObserver(_riccati(plant), xhat0[0].tolist())
    for k in range(10):
        online.update(float(traj.t[k]), traj.y[0, k].numpy())
    assert not _is_p0(online.filter.cov)
    online.filter.filter.settings.divergence_bound = 1e-9  # every estimate now "diverged"
    update = online.update(float(traj.t[10]), traj.y[0, 10].numpy())
    assert update.event == "diverged_reset"
    np.testing.assert_array_equal(online.xhat, xhat0.numpy())
    assert _is_p0(online.filter.cov)


def test_the_gain_network_observers_report_no_filtered_estimate():
    plant = make_plant("reverse_duffing")
    observer = Observer(plant, ObserverSettings(dt=DT, mode="constant",
                                                constant_gain=[1.0, 1.0]))
    online = OnlineObserver(observer, [0.0, 0.0])
    update = online.update(0.0, np.zeros(1))
    assert update.filtered is None and online.filter is None and online.backend == "numpy"


def test_a_trained_calibrating_gain_runs_online_on_a_plant_with_inputs():
    """The node's case: a gain that required grad, calibrating the tanks' coefficients."""
    plant, traj, xhat0 = _tanks(200, 2)
    gain = RiccatiGain(3, 1, q=1e-6, r=1e-6, p0=1e-2, k0=0.1, boundary_layer=0.01,
                       alpha=0.0, coefficients={"gamma1": 0.5, "S_T": 0.0154})
    with torch.no_grad():
        gain.log_coefficient_scale.copy_(torch.tensor([0.05, -0.02], dtype=torch.float64))
    observer = RiccatiObserver(plant, FilterSettings(dt=0.1, integrator="rk4"), gain)
    assert gain.log_q.requires_grad
    with torch.no_grad():
        batch = observer.rollout(traj.t, traj.u, traj.y, xhat0)
    online = OnlineObserver(observer, xhat0[0].tolist())
    assert not any(p.requires_grad for p in gain.parameters())  # frozen: nothing to learn
    ups = _online_with_inputs(online, traj)
    np.testing.assert_allclose(np.array([u.filtered for u in ups]), batch.filtered[0].numpy(),
                               rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", sorted(PLANTS))
def test_the_dual_number_jacobian_is_the_plant_s_own(name):
    """The float step differentiates the drift itself: no second copy of any Jacobian."""
    plant = PLANTS[name]()
    if not NumpyPlant(plant).native_drift:
        pytest.skip(f"{name}'s drift does not take ops")
    rng = np.random.default_rng(0)
    lo, hi = (np.asarray(v, dtype=np.float64) for v in plant.x0_range)
    for x in rng.uniform(lo, hi, size=(20, plant.n)):
        ref = plant.state_jacobian(torch.from_numpy(x[None]))[0].numpy()
        np.testing.assert_allclose(drift_jacobian(plant.drift, x.tolist()), ref, rtol=1e-12,
                                   atol=1e-12, err_msg=name)


def test_a_drift_that_branches_on_its_state_gets_the_active_branch_s_jacobian():
    """A plug-in plant may write ``if x > 0``: dual numbers compare by their value."""
    def drift(x, ops):
        x1, x2 = x
        return (x1 * x2 if x1 > 0.5 else -x2, x2 * x2 if x2 <= x1 else 3.0 * x1)

    assert drift_jacobian(drift, [1.0, 2.0]) == [[2.0, 1.0], [3.0, 0.0]]
    assert drift_jacobian(drift, [0.0, -1.0]) == [[0.0, -1.0], [0.0, -2.0]]


def test_a_float_filter_step_that_disagrees_is_refused_naming_the_difference(monkeypatch):
    plant, _, _ = _duffing(2)
    monkeypatch.setattr(FloatFilterStep, "update",
                        lambda self, x, y: self.model.limit([v + 1e-3 for v in x]))
    online = OnlineObserver(_riccati(plant), [0.0, 0.0])
    assert online.backend == "torch"
    assert "the float filter step differs from the torch filter by" in online.fast_path_problem


@pytest.mark.parametrize("name", ["rossler", "sanfelice", "three_tank"])
def test_the_float_sigma_points_predict_as_the_torch_ukf_even_from_an_indefinite_p(name):
    plant = make_plant(name)
    filt = UnscentedKalmanFilter(plant, FilterSettings(dt=0.05, q=1e-3, r=1e-2, p0=0.5,
                                                       integrator="rk4"))
    step = FloatUnscentedStep(filt)
    lo, hi = (np.asarray(v) for v in plant.xhat0_range)
    x = (0.3 * lo + 0.7 * hi).tolist()
    bu = step.model.input_one(np.full(plant.p, 0.5))[1]
    root = np.random.default_rng(1).normal(size=(plant.n, plant.n))
    for cov in (root @ root.T + 0.1 * np.eye(plant.n),           # positive definite
                np.diag([1.0] * (plant.n - 1) + [-1e-3])):     # not: the repair's path
        step.cov = cov.tolist()
        mine = step.predict(x, bu)
        with torch.no_grad():
            mean, ref = filt.predict(torch.tensor([x], dtype=torch.float64),
                                     torch.from_numpy(cov[None]),
                                     torch.full((1, plant.p), 0.5, dtype=torch.float64)
                                     if plant.p else None)
        np.testing.assert_allclose(mine, filt.bounds.apply(mean)[0].numpy(), rtol=1e-12,
                                   atol=1e-14)
        np.testing.assert_allclose(step.cov, ref[0].numpy(), rtol=1e-10, atol=1e-14)
