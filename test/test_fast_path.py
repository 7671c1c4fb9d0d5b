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

"""The NumPy fast path computes the same observer step as the torch observer."""
from pathlib import Path

import numpy as np
import pytest
import torch

from nn_smo_ros.core import (GainNetwork, Observer, ObserverSettings, make_plant, simulate,
                             InputSignal)
from nn_smo_ros.core.fast_path import (FastPathUnavailable, NumpyObserver, ScalarObserver,
                                       fast_observer)
from nn_smo_ros.core.model_file import load_model
from nn_smo_ros.core.online import OnlineObserver
from nn_smo_ros.core.systems import PLANTS
from nn_smo_ros.experiment import configured_observer

from shipped import model_id, shipped_models

REPO = Path(__file__).resolve().parent.parent
CASES = [(name, mode, integ) for name in sorted(PLANTS)
         for mode in ("nn_smc", "nn", "smc", "constant_smc") for integ in ("euler", "rk4")]


def _observer(plant, mode, integrator, features=("t", "u", "y", "yhat", "s", "xhat")):
    settings = ObserverSettings(dt=0.01, mode=mode, integrator=integrator, k0=2.0, alpha=0.1,
                                boundary_layer=0.5,
                                constant_gain=[0.3 * (i + 1) for i in range(plant.n * plant.m)])
    net = None
    if mode.startswith("nn"):
        torch.manual_seed(0)
        net = GainNetwork(plant.n, plant.m, plant.p, features=features,
                          output_activation="tanh", output_scale=3.0).double()
        net.feature_mean.uniform_(-0.5, 0.5)
        net.feature_scale.uniform_(0.5, 2.0)
        net = torch.jit.script(net)
    return Observer(plant, settings, net)


@pytest.mark.parametrize("name,mode,integrator", CASES)
def test_batched_step_and_prediction_agree_with_torch(name, mode, integrator):
    plant = make_plant(name)
    observer = _observer(plant, mode, integrator)
    fast = NumpyObserver(observer)
    assert fast.plant.native_drift  # every shipped plant is written with ops
    rng = np.random.default_rng(1)
    lo, hi = (np.asarray(v) for v in plant.xhat0_range)
    xhat = rng.uniform(lo, hi, size=(7, plant.n))
    y = plant.output(torch.from_numpy(rng.uniform(lo, hi, size=(7, plant.n)))).numpy()
    u = rng.uniform(0, 1e-4, size=(7, plant.p))
    with torch.inference_mode():
        ref = observer.step(torch.from_numpy(xhat), 1.5, torch.from_numpy(u), torch.from_numpy(y))
        ref_pred = observer.predict(torch.from_numpy(xhat), torch.from_numpy(u))
    np.testing.assert_allclose(fast.step(xhat, 1.5, u, y), ref.numpy(), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(fast.predict(xhat, u), ref_pred.numpy(), rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(fast.diverged(xhat), observer.diverged(torch.from_numpy(xhat)))


@pytest.mark.parametrize("name,mode,integrator", CASES)
def test_one_plant_float_step_agrees_with_torch(name, mode, integrator):
    """
    The float step of a batch of one: the same numbers as torch, row by row.

    With the plant's constraints and a saturation box that some rows hit, and a run-time
    change of the SMC gains (the settings are read at every step).
    """
    plant = make_plant(name)
    observer = _observer(plant, mode, integrator)
    lo, hi = (np.asarray(v) for v in plant.xhat0_range)
    observer.settings.estimate_lower = list(lo + 0.3 * (hi - lo))
    observer.settings.estimate_upper = list(hi - 0.3 * (hi - lo))
    observer = Observer(plant, observer.settings, observer.gain_network)
    fast = fast_observer(observer)
    assert isinstance(fast, ScalarObserver)
    rng = np.random.default_rng(2)
    xhat = rng.uniform(lo, hi, size=(9, plant.n))
    y = plant.output(torch.from_numpy(rng.uniform(lo, hi, size=(9, plant.n)))).numpy()
    u = rng.uniform(0, 1e-4, size=(9, plant.p))
    for k0 in (2.0, 7.5):
        observer.settings.k0 = k0
        with torch.inference_mode():
            ref = observer.step(torch.from_numpy(xhat), 1.5, torch.from_numpy(u),
                                torch.from_numpy(y)).numpy()
            ref_pred = observer.predict(torch.from_numpy(xhat), torch.from_numpy(u)).numpy()
        for i in range(9):
            one = fast.step(xhat[i:i + 1], 1.5, u[i:i + 1], y[i:i + 1])
            assert one.shape == (1, plant.n)
            np.testing.assert_allclose(one[0], ref[i], rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(fast.predict(xhat[i:i + 1], u[i:i + 1])[0], ref_pred[i],
                                       rtol=1e-12, atol=1e-12)
        # A batch goes through the array step, with the same numbers.
        np.testing.assert_allclose(fast.step(xhat, 1.5, u, y), ref, rtol=1e-12, atol=1e-12)
    bound = observer.settings.divergence_bound
    for row in ([0.0] * plant.n, [np.nan] + [0.0] * (plant.n - 1), [2 * bound] * plant.n,
                [np.inf] * plant.n, [bound] * plant.n, [-1.01 * bound] + [0.0] * (plant.n - 1)):
        one = np.array([row], dtype=np.float64)
        np.testing.assert_array_equal(fast.diverged(one),
                                      observer.diverged(torch.from_numpy(one)).numpy())
    assert observer.bounds.active and (ref == np.asarray(observer.bounds.upper)).any()


def test_the_float_step_takes_its_time_per_row_and_a_given_output_estimate():
    """A fleet row's own time (a (1,) array) and ``yhat`` given by the caller are used."""
    plant = make_plant("rossler", "x2")
    observer = _observer(plant, "nn_smc", "rk4")
    fast = fast_observer(observer)
    xhat, y = np.array([[0.2, -0.4, 0.1]]), np.array([[0.3]])
    yhat = plant.output(torch.from_numpy(xhat)).numpy()
    with torch.inference_mode():
        ref = observer.step(torch.from_numpy(xhat), 2.5, None, torch.from_numpy(y)).numpy()
    np.testing.assert_allclose(fast.step(xhat, np.array([2.5]), None, y, yhat), ref,
                               rtol=1e-12, atol=1e-12)
    assert not np.allclose(fast.step(xhat, np.array([0.5]), None, y), ref)  # t is a feature


@pytest.mark.parametrize("model,cfg", [pytest.param(m, c, id=model_id(m))
                                       for m, c, _ in shipped_models()])
def test_shipped_model_runs_closed_loop_like_torchscript(model, cfg):
    """
    Over a whole simulated run the fast path and the torch step stay within 1e-6.

    The torch step is the TorchScript module for a gain network, and the torch filter with
    the file's constants for a learned Riccati gain.
    """
    plant = cfg.plant
    # As the node builds it: a gain network's Observer, or a learned Riccati gain's filter.
    observer = configured_observer(cfg).observer
    dt = cfg["simulation.dt"]
    # The offline run's horizon (simulation.horizon is the simulator node's: 0 = until stopped).
    steps = min(2000, int(round(cfg["evaluation.horizon"] / dt)))
    signal = cfg.input_signal() if plant.p else InputSignal()
    traj = simulate(plant, torch.tensor([cfg.x0], dtype=torch.float64), signal, dt, steps)
    fast = OnlineObserver(observer, cfg.xhat0)
    slow = OnlineObserver(observer, cfg.xhat0, fast_path=False)
    assert (fast.backend, slow.backend) == ("numpy", "torch"), fast.fast_path_problem
    worst, compared = 0.0, 0
    bound = 100.0 * max(1.0, float(traj.x.abs().max()))
    for k in range(steps):
        if plant.p:
            fast.set_input(traj.u[k].numpy())
            slow.set_input(traj.u[k].numpy())
        a = fast.update(float(traj.t[k]), traj.y[0, k].numpy())
        b = slow.update(float(traj.t[k]), traj.y[0, k].numpy())
        if np.abs(b.xhat).max() > bound:
            # Two shipped models blow up (documented): once the error dynamics are unstable,
            # any two float implementations part ways, so the comparison stops there.
            break
        assert a.event == b.event, (k, a.event, b.event)
        worst = max(worst, float(np.max(np.abs(a.xhat - b.xhat))))
        compared += 1
    assert compared >= 100 and worst < 1e-6, (compared, worst)


def test_plugin_plant_without_ops_and_nonlinear_output_fall_back_to_torch():
    import helper_plants
    for cls in (helper_plants.DampedOscillator, helper_plants.PendulumWithAngleSensor):
        plant = cls()
        observer = _observer(plant, "nn_smc", "rk4", features=("y", "s"))
        fast = fast_observer(observer)
        assert not fast.plant.native_drift and not isinstance(fast, ScalarObserver)
        assert fast.verify() < 1e-12


def test_unknown_network_structure_is_refused_and_the_node_path_uses_torch():
    plant = make_plant("reverse_duffing")

    class OddGain(torch.nn.Module):
        def forward(self, t, u, y, yhat, xhat):
            return torch.ones(y.shape[0], 2, 1, dtype=y.dtype)

    observer = Observer(plant, ObserverSettings(dt=0.01, mode="nn"), torch.jit.script(OddGain()))
    with pytest.raises(FastPathUnavailable, match="not the package's MLP"):
        fast_observer(observer)
    online = OnlineObserver(observer, [0.0, 0.0])
    assert online.backend == "torch" and "MLP" in online.fast_path_problem
    assert np.isfinite(online.update(0.0, [0.5]).xhat).all()


def test_a_disagreeing_fast_path_is_refused():
    plant = make_plant("reverse_duffing")
    observer = _observer(plant, "nn_smc", "euler")
    fast = NumpyObserver(observer)
    fast.gain_network.layers[0][1][0] += 1.0  # a corrupted copy of one bias
    assert fast.verify() > 1e-6
    scalar = ScalarObserver(observer)
    scalar._C = [tuple(2.0 * c for c in row) for row in scalar._C]  # the float step's alone
    assert NumpyObserver.verify(scalar) < 1e-12 and scalar.verify() > 1e-6


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_high_gain_structured_network_agrees_with_torch(integrator, tmp_path):
    from nn_smo_ros.core.baselines import high_gain_chain
    from nn_smo_ros.core.model_file import build_metadata, gain_network_from_model, save_model
    plant = make_plant("rossler", "x2")
    torch.manual_seed(3)
    net = GainNetwork(plant.n, 1, plant.p, ["y", "s", "xhat"], structure="high_gain",
                      theta_init=2.0, chain=high_gain_chain(plant), output_activation="tanh",
                      output_scale=2.0).double()
    meta = build_metadata(plant, net, 0.01, integrator, {}, {})
    module, loaded_meta = load_model(save_model(net, meta, tmp_path / "hg.pt"))  # the node's
    rebuilt = gain_network_from_model(module, loaded_meta)  # what fine-tuning starts from
    assert rebuilt.spec() == net.spec() and rebuilt.spec()["chain"] == [1, 0, 2]
    args = (torch.zeros(4, 1, dtype=torch.float64), torch.zeros(4, 0, dtype=torch.float64),
            torch.randn(4, 1, dtype=torch.float64), torch.randn(4, 1, dtype=torch.float64),
            torch.randn(4, 3, dtype=torch.float64))
    with torch.no_grad():
        assert torch.equal(rebuilt(*args), net(*args)) and torch.equal(module(*args), net(*args))
    observer = Observer(plant, ObserverSettings(dt=0.01, mode="nn", integrator=integrator), module)
    fast = NumpyObserver(observer)
    assert fast.gain_network.high_gain
    assert fast.verify() < 1e-12
    assert ScalarObserver(observer).verify() < 1e-12
