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

"""The observer equation: SMC sign and direction, modes, single step vs rollout."""
import pytest
import torch

from nn_smo_ros.core import (GainNetwork, InputSignal, Observer, ObserverError, ObserverSettings,
                             make_plant, simulate)

DT = 0.01


def _linear_case():
    plant = make_plant("helper_plants:DampedOscillator", params={"w": 1.0, "z": 0.0})
    x0 = torch.tensor([[1.0, 0.5], [-0.8, 0.3]], dtype=torch.float64)
    xhat0 = torch.tensor([[0.0, -0.5], [0.4, -1.0]], dtype=torch.float64)
    traj = simulate(plant, x0, InputSignal(), DT, 3000)
    return plant, traj, xhat0


def _output_error(plant, traj, xhat):
    return (traj.y - plant.output(xhat.reshape(-1, plant.n)).reshape(traj.y.shape)).abs()[..., 0]


def test_smc_alone_shrinks_the_output_error_on_a_linear_plant():
    plant, traj, xhat0 = _linear_case()
    smc = Observer(plant, ObserverSettings(dt=DT, mode="smc", k0=5.0, alpha=0.01))
    open_loop = Observer(plant, ObserverSettings(dt=DT, mode="constant", constant_gain=[0.0, 0.0]))
    err_smc = _output_error(plant, traj, smc.rollout(traj.t, traj.u, traj.y, xhat0).xhat)
    err_open = _output_error(plant, traj, open_loop.rollout(traj.t, traj.u, traj.y, xhat0).xhat)
    late = slice(2500, None)  # slow: SMC acts on the measured state only
    # Undamped plant: without correction the output error never decays.
    assert err_open[:, late].max() > 0.3
    assert err_smc[:, late].max() < 0.05 * err_smc[:, 0].min()


def test_papers_minus_sign_would_push_the_estimate_away():
    """Why the sign is +K H^T tanh(s): with the paper's -K tanh(s) the error grows."""
    plant, traj, xhat0 = _linear_case()
    obs = Observer(plant, ObserverSettings(dt=DT, mode="smc"))
    xhat = xhat0.clone()
    for k in range(400):
        s = obs.sliding_surface(traj.y[:, k], xhat)
        xhat = xhat + DT * (plant.drift(xhat) - obs.smc_term(s, xhat))
    grown = (traj.x[:, 400] - xhat).norm(dim=-1)
    assert (grown > 2.0 * (traj.x[:, 0] - xhat0).norm(dim=-1)).all()


def test_smc_term_value_and_direction():
    plant = make_plant("sin_cos_oscillator", "x1+x2")
    obs = Observer(plant, ObserverSettings(dt=DT, mode="smc", k0=5.0, alpha=0.01,
                                           boundary_layer=0.5))
    s = torch.tensor([[0.3]], dtype=torch.float64)
    nu = obs.smc_term(s, torch.zeros(1, 2, dtype=torch.float64))
    k = 5.0 + 0.01 * 0.09
    expected = k * torch.tanh(torch.tensor(0.6, dtype=torch.float64))
    assert torch.allclose(nu, torch.tensor([[1.0, 1.0]], dtype=torch.float64) * expected)


def test_single_step_equals_rollout():
    plant = make_plant("three_tank")
    net = GainNetwork(3, 1, 2, features=("t", "u", "y", "s")).double()
    sig = InputSignal(kind="square", p=2, u_max=[1e-4], u_min=[0.0], frequency=0.01)
    x0 = torch.tensor([[0.4, 0.2, 0.1]], dtype=torch.float64)
    traj = simulate(plant, x0, sig, 0.1, 20)
    xhat0 = torch.tensor([[0.3, 0.3, 0.3]], dtype=torch.float64)
    for integrator in ("euler", "rk4"):
        obs = Observer(plant, ObserverSettings(dt=0.1, integrator=integrator), net)
        with torch.no_grad():
            ro = obs.rollout(traj.t, traj.u, traj.y, xhat0).xhat
            xhat = xhat0
            for k in range(20):
                xhat = obs.step(xhat, float(traj.t[k]), traj.u[k], traj.y[:, k])
                assert torch.allclose(xhat, ro[:, k + 1], atol=1e-12)
        assert (ro >= 0).all()  # tank levels stay physical


def test_mode_requirements():
    plant = make_plant("reverse_duffing")
    with pytest.raises(ObserverError, match="needs a gain network"):
        Observer(plant, ObserverSettings(mode="nn_smc"))
    with pytest.raises(ObserverError, match="needs constant_gain with n\\*m = 2 entries"):
        Observer(plant, ObserverSettings(mode="constant", constant_gain=[1.0]))
    with pytest.raises(ObserverError, match="unknown observer mode 'ekf'"):
        ObserverSettings(mode="ekf")
    obs = Observer(plant, ObserverSettings(mode="nn", k0=5.0), GainNetwork(2, 1, 0).double())
    assert obs.use_network and not obs.use_smc


def test_divergence_flag():
    obs = Observer(make_plant("reverse_duffing"),
                   ObserverSettings(mode="smc", divergence_bound=10.0))
    flags = obs.diverged(torch.tensor([[1.0, 2.0], [11.0, 0.0], [float("nan"), 0.0]]))
    assert flags.tolist() == [False, True, True]


def test_rk4_model_injects_the_correction_once_per_sample():
    """
    Check that the RK4 model injects the correction once per sample.

    x̂_{k+1} = Φ_rk4(x̂_k) + dt (L s_k + ν_k): the correction is not integrated through
    the RK4 stages, where the held y_k would be compared with ŷ at later times.
    """
    plant = make_plant("sin_cos_oscillator")
    obs = Observer(plant, ObserverSettings(dt=DT, mode="constant_smc", integrator="rk4",
                                           constant_gain=[5.0, 4.0], k0=2.0))
    xhat = torch.tensor([[0.3, -0.2], [1.0, 0.5]], dtype=torch.float64)
    y = torch.tensor([[0.5], [0.2]], dtype=torch.float64)
    expected = obs.predict(xhat, None) + DT * obs.correction(xhat, y, obs.gain(
        torch.zeros(2, 1), torch.zeros(2, 0), y, xhat))
    assert torch.allclose(obs.step(xhat, 0.0, None, y), expected, atol=1e-15)


def test_rk4_model_removes_the_euler_floor_under_a_fine_truth():
    """
    Check that the RK4 model removes the Euler floor under a fine truth.

    System 3 integrated finely (RK4, 10 sub-steps): with the Euler model every
    constant-gain observer keeps an error of ~1e−2 after the transient (x̂2 follows the
    forward difference of x1); with the RK4 model the same gain goes far below it.
    """
    plant = make_plant("sin_cos_oscillator")
    x0 = torch.tensor([[1.0, 0.5], [-0.8, 0.3], [0.2, -1.0]], dtype=torch.float64)
    traj = simulate(plant, x0, InputSignal(), DT, 1000, integrator="rk4", substeps=10)
    after = {}
    for integrator in ("euler", "rk4"):
        obs = Observer(plant, ObserverSettings(dt=DT, mode="constant", integrator=integrator,
                                               constant_gain=[5.0, 4.0]))
        with torch.no_grad():
            xhat = obs.rollout(traj.t, traj.u, traj.y, torch.zeros(3, 2, dtype=torch.float64)).xhat
        after[integrator] = (xhat - traj.x)[:, 500:].square().mean().sqrt().item()
    assert after["euler"] > 4e-3
    assert after["rk4"] < after["euler"] / 10
