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

"""The state-free scores: prediction errors against hand computations, whiteness, ranking."""
import math

import numpy as np
import pytest
import torch

from helper_plants import DampedOscillator
from nn_smo_ros.core import make_plant, simulate
from nn_smo_ros.core.baselines import ExtendedKalmanFilter, FilterSettings
from nn_smo_ros.core.scorecard import (nis, output_prediction_errors, prediction_rmse,
                                       state_free_score, whiteness)
from nn_smo_ros.core.signals import InputSignal

DT = 0.01


@pytest.fixture(scope="module")
def run():
    plant = DampedOscillator()
    x0 = torch.tensor([[1.0, 0.0], [-0.5, 0.8]], dtype=torch.float64)
    return plant, simulate(plant, x0, InputSignal(p=0), DT, 400, "euler")


def test_the_true_state_predicts_the_output_exactly_with_the_simulators_model(run):
    plant, traj = run
    u = torch.zeros(traj.t.numel(), 0, dtype=torch.float64)
    for k in (0, 1, 25):
        e = output_prediction_errors(plant, u, traj.y, traj.x, k, DT, "euler")
        assert e.shape == (2, traj.t.numel() - k, 1) and e.abs().max() < 1e-12


def test_a_wrong_unmeasured_state_shows_k_steps_ahead_as_the_model_says(run):
    """Check ``e_k = -C A_d^k δ`` on the linear plant, for a velocity error ``δ``."""
    plant, traj = run
    u = torch.zeros(traj.t.numel(), 0, dtype=torch.float64)
    delta = torch.tensor([0.0, 0.3], dtype=torch.float64)
    xhat = traj.x + delta
    w, z = plant.params["w"], plant.params["z"]
    a_d = np.eye(2) + DT * np.array([[0.0, 1.0], [-w * w, -2 * z * w]])
    for k in (0, 1, 10):
        e = output_prediction_errors(plant, u, traj.y, xhat, k, DT, "euler")
        expected = -(np.linalg.matrix_power(a_d, k) @ delta.numpy())[0]
        assert e[..., 0].numpy() == pytest.approx(np.full((2, e.shape[1]), expected), abs=1e-12)
    # One step ahead hardly sees it (0.003); ten steps do (0.03): the reason for k > 1.
    assert abs(output_prediction_errors(plant, u, traj.y, xhat, 1, DT)[0, 0, 0]) < 0.004
    assert prediction_rmse(output_prediction_errors(plant, u, traj.y, xhat, 10, DT)) == \
        pytest.approx(np.full(2, abs((np.linalg.matrix_power(a_d, 10) @ delta.numpy())[0])))


def test_a_diverged_run_scores_infinite(run):
    plant, traj = run
    u = torch.zeros(traj.t.numel(), 0, dtype=torch.float64)
    xhat = traj.x.clone()
    xhat[1, 50:] = math.nan
    errors = output_prediction_errors(plant, u, traj.y, xhat, 5, DT)
    assert prediction_rmse(errors)[0] < 1e-12 and prediction_rmse(errors)[1] == math.inf
    assert state_free_score(plant, u, traj.y, xhat, 5, DT) == math.inf
    assert state_free_score(plant, u, traj.y, traj.x, 5, DT, bad=np.array([False, True])) == \
        math.inf
    with pytest.raises(ValueError, match="cannot give a 500-step prediction"):
        output_prediction_errors(plant, u, traj.y, traj.x, 500, DT)


def test_whiteness_tells_white_noise_from_a_slow_error():
    gen = torch.Generator().manual_seed(3)
    white = torch.randn(4, 2000, 1, generator=gen, dtype=torch.float64)
    w = whiteness(white, max_lag=20)
    assert w["band"] == pytest.approx(1.96 / math.sqrt(2000))
    assert w["outside_fraction"] < 0.15 and w["max_abs_rho"] < 0.1
    t = torch.arange(2000, dtype=torch.float64) * DT
    slow = white * 0.1 + torch.sin(t)[None, :, None]  # model error left in the innovations
    s = whiteness(slow, max_lag=20)
    assert s["outside_fraction"] == 1.0 and s["max_abs_rho"] > 0.9


def test_the_state_free_score_ranks_filters_as_their_true_error_does():
    """Check that, without the true state, the score orders EKF tunings as the state error."""
    plant = make_plant("sin_cos_oscillator")
    x0 = torch.tensor([[1.0, 1.0], [0.5, -0.5], [-0.8, 0.3]], dtype=torch.float64)
    traj = simulate(plant, x0, InputSignal(p=0), DT, 1500, "rk4", 0.0, 0.02, 11, substeps=4)
    u = torch.zeros(traj.t.numel(), 0, dtype=torch.float64)
    xhat0 = torch.zeros(3, 2, dtype=torch.float64)
    start = 500  # after a 5 s transient
    scores, errors = [], []
    for q in (1e-6, 1e-3, 1.0, 1e3):
        settings = FilterSettings(dt=DT, q=q, r=0.02 ** 2, p0=1.0, integrator="rk4")
        xhat = ExtendedKalmanFilter(plant, settings).rollout(traj.t, u, traj.y, xhat0).xhat
        scores.append(state_free_score(plant, u, traj.y, xhat, 20, DT, "rk4", start))
        errors.append(float((xhat - traj.x)[:, start:].pow(2).mean().sqrt()))
    assert np.argsort(scores).tolist() == np.argsort(errors).tolist(), (scores, errors)


def test_the_nis_of_a_kalman_filter_tells_a_fitting_r_from_a_wrong_one(run):
    """A consistent EKF's NIS averages m = 1; an R 100 times too small puts it far above."""
    plant, traj = run
    gen = torch.Generator().manual_seed(5)
    sigma = 0.02
    y = traj.y + sigma * torch.randn(traj.y.shape, generator=gen, dtype=torch.float64)
    u = torch.zeros(traj.t.numel(), 0, dtype=torch.float64)
    means = {}
    for r in (sigma ** 2, sigma ** 2 / 100):
        settings = FilterSettings(dt=DT, q=1e-12, r=r, p0=1.0, integrator="euler")
        rollout = ExtendedKalmanFilter(plant, settings).rollout(traj.t, u, y, traj.x[:, 0])
        assert rollout.innovation_cov.shape == (2, traj.t.numel() - 1, 1, 1)
        e = output_prediction_errors(plant, u, y, rollout.xhat, 0, DT, "euler")
        means[r] = nis(e, rollout.innovation_cov, start=100)
    fitting, small = means[sigma ** 2], means[sigma ** 2 / 100]
    assert fitting["band_low"] < fitting["mean"] < fitting["band_high"], fitting
    assert small["mean"] > 20 * small["band_high"], small
