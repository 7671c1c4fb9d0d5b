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

"""Saturation of the estimate (observer.estimate_lower/upper): the remedy for high-gain peaking."""
from pathlib import Path

import numpy as np
import pytest
import torch

from nn_smo_ros.config import Config, ConfigError, load_config
from nn_smo_ros.core import (InputSignal, Observer, ObserverError, ObserverSettings, make_plant,
                             simulate)
from nn_smo_ros.core.baselines import (ExtendedKalmanFilter, FilterSettings, UnscentedKalmanFilter,
                                       high_gain_settings)
from nn_smo_ros.core.fast_path import fast_observer
from nn_smo_ros.core.model_file import load_model
from nn_smo_ros.core.online import OnlineObserver
from nn_smo_ros.core.saturation import EstimateBounds
from nn_smo_ros.evaluation import make_estimator

REPO = Path(__file__).resolve().parent.parent
DT = 0.01


def _far_start():
    """System 3 from estimates far outside its orbit (|x| < 4.5): a high gain peaks."""
    plant = make_plant("sin_cos_oscillator", "x1")
    x0 = torch.tensor([[1.0, 2.0], [-2.0, 0.5], [0.5, -1.5]], dtype=torch.float64)
    xhat0 = torch.tensor([[-4.0, 4.0], [4.0, -4.0], [-3.5, -4.0]], dtype=torch.float64)
    traj = simulate(plant, x0, InputSignal(), DT, 1000, "rk4", substeps=10)
    return plant, traj, xhat0


def test_bounds_are_checked_with_messages_naming_the_problem():
    with pytest.raises(ValueError, match=r"estimate_lower has 1 entries; the plant has n = 2"):
        EstimateBounds([0.0], [1.0, 1.0], 2, ("x1", "x2"))
    with pytest.raises(ValueError, match=r"below observer.estimate_upper.*x2: 3.0 > 1.0"):
        EstimateBounds([0.0, 3.0], [1.0, 1.0], 2, ("x1", "x2"))
    with pytest.raises(ValueError, match="NaN"):
        EstimateBounds([float("nan"), 0.0], [], 2)
    plant = make_plant("sin_cos_oscillator", "x1")
    with pytest.raises(ObserverError, match="estimate_upper has 3 entries"):
        Observer(plant, ObserverSettings(dt=DT, mode="smc", estimate_upper=[1.0, 1.0, 1.0]))
    assert not EstimateBounds([], [], 2).active
    one_sided = EstimateBounds([-np.inf, 0.0], [], 2)
    assert one_sided.active
    x = np.array([[-1e9, -2.0], [5.0, 3.0]])
    assert one_sided.apply_numpy(x).tolist() == [[-1e9, 0.0], [5.0, 3.0]]
    assert one_sided.at_bound(np.array([-5.0, 0.0]))
    assert not one_sided.at_bound(np.array([-5.0, 1.0]))


def test_the_configuration_refuses_bad_bounds_at_start_up(tmp_path):
    base = REPO / "config/sin_cos_oscillator.yaml"
    for lower, upper, message in (([-1.0], [1.0, 1.0], "estimate_lower has 1 entries"),
                                  ([1.0, 0.0], [0.0, 1.0], r"x1: 1.0 > 0.0")):
        with pytest.raises(ConfigError, match=message) as err:
            load_config(base, overrides={"observer.estimate_lower": lower,
                                         "observer.estimate_upper": upper})
        assert "sin_cos_oscillator.yaml" in str(err.value)
    with pytest.raises(ConfigError, match=r"observer.xhat0 lies outside .*x2 = 7.0"):
        load_config(base, overrides={"observer.xhat0": [0.0, 7.0]})
    # Only finite bounds in a parameter file (a ROS double array); the box must be closed.
    text = base.read_text().replace("estimate_upper: [6.0, 6.0]", "estimate_upper: [.inf, 6.0]")
    (tmp_path / "c.yaml").write_text(text)
    with pytest.raises(ConfigError,
                       match=r"'observer.estimate_upper' = \[inf, 6.0\]: expected finite"):
        load_config(tmp_path / "c.yaml")
    settings = load_config(base).filter_settings()  # mode riccati: the filter's box
    assert settings.estimate_lower == [-6.0, -6.0] and settings.estimate_upper == [6.0, 6.0]


def test_saturation_cuts_the_peak_of_a_high_gain_observer_and_keeps_its_accuracy():
    plant, traj, xhat0 = _far_start()
    free = Observer(plant, high_gain_settings(plant, 20.0, DT, "rk4"))
    held = Observer(plant, high_gain_settings(plant, 20.0, DT, "rk4", estimate_lower=[-6.0, -6.0],
                                              estimate_upper=[6.0, 6.0]))
    x = traj.x
    xhat_free = free.rollout(traj.t, traj.u, traj.y, xhat0).xhat
    xhat_held = held.rollout(traj.t, traj.u, traj.y, xhat0).xhat
    # Unsaturated, the unmeasured state overshoots by about θ times the output error.
    assert xhat_free.abs().max() > 20.0
    assert xhat_held.abs().max() <= 6.0 + 1e-12
    err_free = (xhat_free - x).abs()
    err_held = (xhat_held - x).abs()
    # The peak error per run and state is cut (the box holds the truth, so a clip never
    # moves a component of x̂ away from it).
    assert (err_held.amax(1) <= err_free.amax(1) + 1e-12).all()
    # Both converge to the same floor: identical to 1e-9 after 5 s.
    assert err_free[:, 500:].max() < 1e-6
    assert torch.allclose(xhat_held[:, 500:], xhat_free[:, 500:], atol=1e-9)


@pytest.mark.parametrize("cls", [ExtendedKalmanFilter, UnscentedKalmanFilter])
def test_the_kalman_baselines_take_the_same_bounds(cls):
    plant, traj, xhat0 = _far_start()
    settings = FilterSettings(dt=DT, q=1e-6, r=1e-6, p0=100.0, integrator="rk4",
                              estimate_lower=[-2.5, -2.5], estimate_upper=[2.5, 2.5])
    unbounded = FilterSettings(dt=DT, q=1e-6, r=1e-6, p0=100.0, integrator="rk4")
    held = cls(plant, settings).rollout(traj.t, traj.u, traj.y, xhat0).xhat
    free = cls(plant, unbounded).rollout(traj.t, traj.u, traj.y, xhat0).xhat
    # xhat[:, 0] is the given initial estimate; every later one is held in the box.
    assert held[:, 1:].abs().max() <= 2.5 + 1e-12
    assert free[:, 1:].abs().max() > 2.5  # the box binds here (the truth itself leaves it)


def test_every_compared_method_gets_the_configured_bounds():
    cfg = load_config(REPO / "config/sin_cos_oscillator.yaml")
    module, _ = load_model(REPO / "models/gain_network/sin_cos_oscillator_x1.pt")
    params = {"nn": {}, "high_gain": {"theta": 7.0}, "luenberger": {"gain": [5.0, 4.0]},
              "smc": {"k0": 2.0, "boundary_layer": 1.0, "alpha": 0.01},
              "ekf": {"q": 1e-5, "r": 1e-4, "p0": 0.1}, "ukf": {"q": 1e-5, "r": 1e-4, "p0": 0.1}}
    for method, p in params.items():
        est = make_estimator(cfg, method, p, module if method == "nn" else None)
        assert est.bounds.lower == (-6.0, -6.0) and est.bounds.upper == (6.0, 6.0), method


def test_the_shipped_gain_network_peaks_without_saturation_and_not_with_it():
    """
    Check that the default plant's shipped gain network peaks without saturation, not with it.

    System 3's gain network (models/gain_network, the high-gain structure, mode nn): from estimates
    far out of its training box the unsaturated estimate peaks past 20; the shipped
    configuration's box holds it at 6 (and so does the plant's declared range, the
    default of a configuration that sets no box), and the NumPy fast path (what the node steps)
    agrees with torch through the clip.
    """
    cfg = load_config(REPO / "config/sin_cos_oscillator.yaml", overrides={"observer.mode": "nn"})
    module, _ = load_model(REPO / "models/gain_network/sin_cos_oscillator_x1.pt")
    plant, traj, xhat0 = _far_start()
    settings = cfg.observer_settings()
    held = Observer(plant, settings, module)
    # [] alone is the plant's declared state range now; no box at all is said so.
    settings_free = cfg.with_overrides({"observer.estimate_lower": [],
                                        "observer.estimate_upper": [],
                                        "observer.estimate_saturation": False}).observer_settings()
    free = Observer(plant, settings_free, module)
    with torch.no_grad():
        xhat_free = free.rollout(traj.t, traj.u, traj.y, xhat0).xhat
        xhat_held = held.rollout(traj.t, traj.u, traj.y, xhat0).xhat
    assert xhat_free.abs().max() > 20.0
    assert xhat_held.abs().max() <= 6.0 + 1e-12
    default = Config({}).filter_settings()  # no parameters at all: the node's default
    assert (default.estimate_lower, default.estimate_upper) == ([-6.0, -6.0], [6.0, 6.0])
    with pytest.raises(ConfigError, match="estimate_saturation is false but"):
        cfg.with_overrides({"observer.estimate_saturation": False})
    assert (xhat_held[:, 700:] - traj.x[:, 700:]).abs().max() < 1e-6  # converged all the same
    # The fast path through the clip: every step the same as torch's rollout.
    fast = fast_observer(held)
    online = OnlineObserver(held, xhat0[0].numpy())
    assert online.backend == "numpy"
    xs = [xhat0[:1].numpy()]
    for k in range(300):
        xs.append(fast.step(xs[-1], float(traj.t[k]), None, traj.y[:1, k].numpy()))
    np.testing.assert_allclose(np.concatenate(xs), xhat_held[0, :301].numpy(), atol=1e-9)
