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
The classical baselines.

EKF and UKF against the exact Kalman filter on a linear plant, the high-gain
structure's eigenvalues, and convergence on a benchmark plant.
"""
import numpy as np
import pytest
import torch

from helper_plants import DampedOscillator
from nn_smo_ros.core import Observer, make_plant, simulate
from nn_smo_ros.core.baselines import (ExtendedKalmanFilter, FilterSettings,
                                       UnscentedKalmanFilter, derivative_chain,
                                       high_gain_settings, high_gain_vector)
from nn_smo_ros.core.signals import InputSignal

DT = 0.01


def _kalman_reference(a_d, c, q_d, r, p0, x0, ys):
    """Textbook discrete Kalman filter (numpy): the one-step predictions x(k | k-1)."""
    x, p = x0.copy(), p0.copy()
    out = [x.copy()]
    for y in ys[:-1]:
        s = c @ p @ c.T + r
        k = p @ c.T @ np.linalg.inv(s)
        x = x + k @ (y - c @ x)
        p = (np.eye(len(x)) - k @ c) @ p
        x = a_d @ x
        p = a_d @ p @ a_d.T + q_d
        out.append(x.copy())
    return np.stack(out)


@pytest.fixture(scope="module")
def linear_run():
    plant = DampedOscillator()
    x0 = torch.tensor([[1.0, -0.5]], dtype=torch.float64)
    traj = simulate(plant, x0, InputSignal(kind="zero", p=0), DT, 500, "euler", 0.0, 0.05, seed=3)
    return plant, traj


@pytest.mark.parametrize("cls", [ExtendedKalmanFilter, UnscentedKalmanFilter])
def test_filters_equal_the_kalman_filter_on_a_linear_plant(linear_run, cls):
    plant, traj = linear_run
    settings = FilterSettings(dt=DT, q=0.02, r=0.05 ** 2, p0=0.5)
    xhat0 = torch.tensor([[0.0, 0.0]], dtype=torch.float64)
    got = cls(plant, settings).rollout(traj.t, traj.u, traj.y, xhat0).xhat[0].numpy()
    w, z = plant.params["w"], plant.params["z"]
    a = np.array([[0.0, 1.0], [-w * w, -2 * z * w]])
    reference = _kalman_reference(np.eye(2) + DT * a, np.array([[1.0, 0.0]]),
                                  settings.q * DT * np.eye(2), np.array([[settings.r]]),
                                  settings.p0 * np.eye(2), np.zeros(2), traj.y[0].numpy())
    # The UKF is exact for a linear model: both agree with the textbook filter.
    np.testing.assert_allclose(got, reference, atol=1e-9)
    assert np.abs(got[-100:] - traj.x[0, -100:].numpy()).max() < 0.1


def test_high_gain_places_the_poles_at_minus_theta():
    theta = 4.0
    for n in (2, 3):
        gain = np.array(high_gain_vector(n, theta))[:, None]
        a = np.diag(np.ones(n - 1), 1)  # chain of integrators
        c = np.zeros((1, n))
        c[0, 0] = 1.0
        eig = np.linalg.eigvals(a - gain @ c)
        np.testing.assert_allclose(eig, -theta, atol=1e-3 * theta)
    # Rössler measured at x2: x2' = x1 + a x2, x1' = -x2 - x3, so the chain is x2, x1, x3.
    plant = make_plant("rossler")
    assert derivative_chain(plant, 1) == [1, 0, 2]
    settings = high_gain_settings(plant, 2.0, DT)
    assert settings.mode == "constant" and settings.constant_gain == [12.0, 6.0, 8.0]
    assert derivative_chain(make_plant("harmonic_oscillator"), 0) == [0, 1, 2]


@pytest.mark.parametrize("method", ["ekf", "ukf", "high_gain"])
def test_baselines_converge_on_system3(method):
    plant = make_plant("sin_cos_oscillator", "x1")
    x0 = torch.tensor([[1.0, 1.0], [-0.5, 0.8]], dtype=torch.float64)
    traj = simulate(plant, x0, InputSignal(kind="zero", p=0), DT, 1500, "euler", 0.0, 0.0, seed=0)
    xhat0 = torch.tensor([[1.0, 2.0], [0.5, -1.0]], dtype=torch.float64)
    if method == "high_gain":
        est = Observer(plant, high_gain_settings(plant, 5.0, DT))
    else:
        cls = ExtendedKalmanFilter if method == "ekf" else UnscentedKalmanFilter
        est = cls(plant, FilterSettings(dt=DT, q=1e-2, r=1e-4, p0=1.0))
    with torch.no_grad():
        xhat = est.rollout(traj.t, traj.u, traj.y, xhat0).xhat
    err = (xhat - traj.x).norm(dim=-1)
    assert err[:, 0].min() > 0.5
    assert err[:, 1000:].max() < 1e-2, err[:, 1000:].max()


def test_a_diverging_filter_is_flagged_not_nan():
    plant = make_plant("reverse_duffing")
    x0 = torch.tensor([[0.9, -0.9]], dtype=torch.float64)
    traj = simulate(plant, x0, InputSignal(kind="zero", p=0), 0.05, 400, "euler", 0.0, 0.0, seed=0)
    # A far-off start through the cubic term's Jacobian, with a filter that trusts the model.
    ekf = ExtendedKalmanFilter(plant, FilterSettings(dt=0.05, q=1e-8, r=1e-8, p0=100.0,
                                                     divergence_bound=1e3))
    xhat = ekf.rollout(traj.t, traj.u, traj.y, torch.tensor([[-40.0, 40.0]],
                                                            dtype=torch.float64)).xhat
    assert not torch.isnan(xhat).any()
    finite = torch.isfinite(xhat).all(-1)[0]
    assert not finite.all()  # it does diverge ...
    first = int((~finite).nonzero()[0])
    assert first >= 1 and not finite[first:].any()  # ... and stays flagged (inf) from then on


def test_one_blown_up_ukf_run_does_not_stop_the_batch():
    """
    Check that one blown-up UKF run does not stop the batch.

    The reproduction's Rössler run: one condition's covariance blew up and the batched
    factorisation failed for all. Now that row is flagged and the others go on.
    """
    plant = make_plant("reverse_duffing")
    x0 = torch.tensor([[0.9, -0.9], [0.5, 0.5]], dtype=torch.float64)
    traj = simulate(plant, x0, InputSignal(kind="zero", p=0), 0.05, 200, "euler", 0.0, 0.0, seed=0)
    ukf = UnscentedKalmanFilter(plant, FilterSettings(dt=0.05, q=1e-8, r=1e-8, p0=1e3,
                                                      divergence_bound=1e3))
    xhat = ukf.rollout(traj.t, traj.u, traj.y, torch.tensor([[-60.0, 60.0], [0.4, 0.6]],
                                                            dtype=torch.float64)).xhat
    assert not torch.isfinite(xhat[0]).all()                      # the far-off one diverged
    assert torch.isfinite(xhat[1]).all()                          # the other one went on
    assert float((xhat[1, -1] - traj.x[1, -1]).norm()) < 0.05     # ... and converged
    points = ukf._sigma_points(torch.zeros(2, 2, dtype=torch.float64),
                               torch.stack([torch.full((2, 2), float("nan"), dtype=torch.float64),
                                            torch.eye(2, dtype=torch.float64)]))
    assert torch.isfinite(points).all()


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_ekf_and_ukf_agree_with_filterpy_step_by_step(integrator):
    """
    Check both filters against filterpy, an independent implementation, to 1e-9 per step.

    On the reverse Duffing oscillator (system 7, y = x1: nonlinear in the state, so the
    Jacobians and the sigma points matter), from a wrong initial estimate, for 300 noisy
    samples. filterpy's EKF predicts its mean by ``predict_x`` (given the same
    integrator) and its covariance with ``F = I + dt ∂f/∂x`` at the posterior, as ours;
    its UKF draws its sigma points again from the prior after each prediction, as ours.
    """
    kalman = pytest.importorskip("filterpy.kalman", reason="filterpy is a test dependency "
                                 "(scripts/setup.sh installs it)")
    plant = make_plant("reverse_duffing")
    dt, steps = 0.01, 300
    traj = simulate(plant, torch.tensor([[0.5, 0.5]], dtype=torch.float64), InputSignal(p=0),
                    dt, steps, "rk4", 0.0, 0.05, 7)
    xhat0 = torch.tensor([[-1.0, 1.0]], dtype=torch.float64)
    settings = FilterSettings(dt=dt, q=0.02, r=0.05 ** 2, p0=0.5, integrator=integrator)
    u = torch.zeros(steps + 1, 0, dtype=torch.float64)

    def f(x):  # one step of the mean, as the filters' model (numpy (n,) -> (n,))
        step = ExtendedKalmanFilter(plant, settings)._predict_mean
        return step(torch.from_numpy(np.asarray(x, dtype=np.float64))[None], None)[0].numpy()

    def jac_f(x):
        j = plant.state_jacobian(torch.from_numpy(np.asarray(x, dtype=np.float64))[None])[0]
        return np.eye(2) + dt * j.numpy()

    def h(x):
        return plant.output(torch.from_numpy(np.asarray(x, dtype=np.float64))[None])[0].numpy()

    def jac_h(x):
        return plant.output_jacobian(torch.from_numpy(np.asarray(x, dtype=np.float64))[None])[
            0].numpy()

    class EKF(kalman.ExtendedKalmanFilter):
        def predict_x(self, u=0):
            self.x = f(self.x[:, 0])[:, None]

    ekf = EKF(dim_x=2, dim_z=1)
    ukf = kalman.UnscentedKalmanFilter(
        dim_x=2, dim_z=1, dt=dt, hx=h, fx=lambda x, _dt: f(x),
        points=kalman.MerweScaledSigmaPoints(2, alpha=settings.alpha, beta=settings.beta,
                                             kappa=settings.kappa))
    for flt in (ekf, ukf):
        flt.P = settings.p0 * np.eye(2)
        flt.Q = settings.q * dt * np.eye(2)
        flt.R = settings.r * np.eye(1)
    ekf.x = xhat0.numpy().T.copy()
    ukf.x = xhat0.numpy()[0].copy()
    ukf.sigmas_f = ukf.points_fn.sigma_points(ukf.x, ukf.P)
    ours = {name: cls(plant, settings).rollout(traj.t, u, traj.y, xhat0).xhat[0].numpy()
            for name, cls in (("ekf", ExtendedKalmanFilter), ("ukf", UnscentedKalmanFilter))}
    theirs = {"ekf": [ekf.x[:, 0].copy()], "ukf": [ukf.x.copy()]}
    for k in range(steps):
        z = traj.y[0, k].numpy()
        ekf.update(z[:, None], jac_h, lambda x: h(x[:, 0])[:, None])
        ekf.F = jac_f(ekf.x[:, 0])
        ekf.predict()
        theirs["ekf"].append(ekf.x[:, 0].copy())
        ukf.update(z)
        ukf.predict()
        theirs["ukf"].append(ukf.x.copy())
    for name in ("ekf", "ukf"):
        np.testing.assert_allclose(ours[name], np.array(theirs[name]), rtol=0, atol=1e-9,
                                   err_msg=name)
    # The estimate converged: the comparison covers the transient and the settled filter.
    assert np.abs(ours["ekf"][-1] - traj.x[0, -1].numpy()).max() < 0.2


@pytest.mark.parametrize("cls", [ExtendedKalmanFilter, UnscentedKalmanFilter])
def test_a_batch_of_tunings_runs_as_each_tuning_alone(cls):
    """Check per-run q, r, p0 ((B,) tensors): every candidate of a tuning in one rollout."""
    plant = make_plant("sin_cos_oscillator")
    traj = simulate(plant, torch.tensor([[1.0, 1.0]], dtype=torch.float64), InputSignal(p=0),
                    0.01, 200, "rk4", 0.0, 0.02, 5)
    u = torch.zeros(201, 0, dtype=torch.float64)
    grid = [(1e-4, 1e-3, 1.0), (1e-1, 1e-4, 0.1), (10.0, 1e-2, 3.0)]
    q, r, p0 = (torch.tensor(v, dtype=torch.float64) for v in zip(*grid))
    xhat0 = torch.zeros(3, 2, dtype=torch.float64)
    batched = cls(plant, FilterSettings(dt=0.01, q=q, r=r, p0=p0)).rollout(
        traj.t, u, traj.y.expand(3, -1, -1), xhat0).xhat
    for i, (qi, ri, pi) in enumerate(grid):
        alone = cls(plant, FilterSettings(dt=0.01, q=qi, r=ri, p0=pi)).rollout(
            traj.t, u, traj.y, xhat0[:1]).xhat[0]
        assert torch.allclose(batched[i], alone, rtol=0, atol=1e-12), (cls.__name__, i)
    assert not torch.allclose(batched[0], batched[2])
