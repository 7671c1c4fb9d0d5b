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

"""The gain network: shapes, features, output activation, normalisation, gradcheck, structure."""
import math

import pytest
import torch

from nn_smo_ros.core import GainNetwork


def _inputs(b, n, m, p, dtype=torch.float64):
    g = torch.Generator().manual_seed(0)
    return (torch.rand(b, 1, generator=g, dtype=dtype), torch.rand(b, p, generator=g, dtype=dtype),
            torch.rand(b, m, generator=g, dtype=dtype), torch.rand(b, m, generator=g, dtype=dtype),
            torch.rand(b, n, generator=g, dtype=dtype))


def test_shape_and_paper_architecture():
    net = GainNetwork(3, 1, 2)
    assert net.features == ["t", "u", "y"] and net.in_dim == 4
    linears = [layer for layer in net.mlp if isinstance(layer, torch.nn.Linear)]
    assert [(lin.in_features, lin.out_features) for lin in linears] == [(4, 64), (64, 64), (64, 3)]
    assert sum(isinstance(layer, torch.nn.Tanh) for layer in net.mlp) == 2
    assert net(*_inputs(7, 3, 1, 2, torch.float32)).shape == (7, 3, 1)


def test_features_and_autonomous_plants():
    net = GainNetwork(2, 1, 0, features=("s", "y", "u", "t"))
    assert net.features == ["t", "y", "s"]  # canonical order; no u without inputs
    with pytest.raises(ValueError, match="unknown gain-network features \\['v'\\]"):
        GainNetwork(2, 1, 0, features=("t", "v"))


def test_tanh_output_is_bounded():
    net = GainNetwork(2, 1, 0, output_activation="tanh", output_scale=3.0).double()
    with torch.no_grad():
        for layer in net.mlp:
            if isinstance(layer, torch.nn.Linear):
                layer.weight.mul_(50.0)
        out = net(*_inputs(64, 2, 1, 0))
    assert out.abs().max() <= 3.0 and out.abs().max() > 2.5


def test_normalisation_fitted_from_data():
    net = GainNetwork(2, 1, 0, features=("t", "y", "s")).double()
    t = torch.linspace(0, 10, 101, dtype=torch.float64)
    y = 3.0 + 2.0 * torch.randn(4, 101, 1, dtype=torch.float64,
                                generator=torch.Generator().manual_seed(1))
    net.fit_normalisation(t, torch.zeros(101, 0), y, [-1, -1], [1, 1])
    assert net.feature_mean[0] == pytest.approx(5.0)
    assert net.feature_mean[1] == pytest.approx(float(y.mean()))
    assert net.feature_mean[2] == 0.0  # s is zero-mean
    assert net.feature_scale[2] == pytest.approx(float(y.std()), rel=1e-6)


def test_gradcheck():
    net = GainNetwork(2, 1, 1, features=("t", "u", "y", "s", "xhat"), hidden_width=8).double()
    t, u, y, yhat, xhat = (v.requires_grad_() for v in _inputs(3, 2, 1, 1))
    assert torch.autograd.gradcheck(lambda *a: net(*a), (t, u, y, yhat, xhat))
    params = tuple(net.parameters())

    def as_fn_of_params(*ps):
        return torch.func.functional_call(
            net, dict(zip([n for n, _ in net.named_parameters()], ps)),
            (t.detach(), u.detach(), y.detach(), yhat.detach(), xhat.detach()))
    assert torch.autograd.gradcheck(as_fn_of_params,
                                    tuple(p.detach().clone().requires_grad_() for p in params))


def test_weight_penalty_layers():
    net = GainNetwork(2, 1, 0, hidden_width=4)
    linears = [layer for layer in net.mlp if isinstance(layer, torch.nn.Linear)]
    total = sum(float((lin.weight.detach() ** 2).sum()) for lin in linears)
    assert float(net.weight_penalty("all").detach()) == pytest.approx(total)
    assert float(net.weight_penalty("output").detach()) == pytest.approx(
        float((linears[-1].weight.detach() ** 2).sum()))
    with pytest.raises(ValueError):
        net.weight_penalty("biases")


def test_zero_output_init_starts_from_the_open_loop_observer():
    import torch
    from nn_smo_ros.core.gain_network import GainNetwork
    net = GainNetwork(3, 1, 0, ["y", "s", "xhat"], output_init="zero").double()
    z = torch.randn(5, 1, dtype=torch.float64)
    gain = net(torch.zeros(5, 1), torch.zeros(5, 0), z, z, torch.randn(5, 3, dtype=torch.float64))
    assert gain.shape == (5, 3, 1) and torch.count_nonzero(gain) == 0
    assert torch.count_nonzero(net.mlp[0].weight) > 0  # hidden layers stay Xavier
    loss = (net(torch.zeros(5, 1), torch.zeros(5, 0), z, z, torch.ones(5, 3)) - 1).pow(2).sum()
    loss.backward()
    assert net.mlp[-1].weight.grad.abs().sum() > 0  # and it can learn
    with pytest.raises(ValueError, match="output_init must be one of"):
        GainNetwork(3, 1, 0, ["y"], output_init="ones")


@pytest.mark.parametrize("name,output", [("rossler", "x2"), ("sin_cos_oscillator", "x1"),
                                         ("harmonic_oscillator", "x1")])
def test_high_gain_structure_at_rest_is_the_high_gain_baseline(name, output):
    from nn_smo_ros.core import make_plant
    from nn_smo_ros.core.baselines import high_gain_chain, high_gain_settings
    plant = make_plant(name, output)
    net = GainNetwork(plant.n, 1, plant.p, ["y", "s", "xhat"], output_init="zero",
                      structure="high_gain", theta_init=3.0, chain=high_gain_chain(plant)).double()
    g = torch.Generator().manual_seed(1)
    args = (torch.zeros(6, 1, dtype=torch.float64), torch.zeros(6, plant.p, dtype=torch.float64),
            torch.randn(6, 1, generator=g, dtype=torch.float64),
            torch.randn(6, 1, generator=g, dtype=torch.float64),
            torch.randn(6, plant.n, generator=g, dtype=torch.float64))
    expected = torch.tensor(high_gain_settings(plant, 3.0, 0.01).constant_gain,
                            dtype=torch.float64)
    gain = net(*args)
    assert gain.shape == (6, plant.n, 1)
    torch.testing.assert_close(gain[:, :, 0], expected.expand(6, -1), rtol=1e-12, atol=0)
    # A scheduled θ keeps the structure: entry chain[i] is C(n, i+1) θ^(i+1) with one θ per row.
    torch.nn.init.normal_(net.mlp[-1].weight, std=0.3)
    gain = net(*args)[:, :, 0]
    chain = high_gain_chain(plant)
    theta = gain[:, chain[0]] / plant.n
    assert not torch.allclose(theta, theta[0].expand(6))  # it does depend on the features
    for i, state in enumerate(chain):
        torch.testing.assert_close(gain[:, state], math.comb(plant.n, i + 1) * theta ** (i + 1))
    scripted = torch.jit.script(net)
    torch.testing.assert_close(scripted(*args)[:, :, 0], gain, rtol=0, atol=0)


def test_high_gain_theta_is_bounded_by_the_tanh_output():
    net = GainNetwork(2, 1, 0, ["y"], structure="high_gain", theta_init=5.0, chain=[0, 1],
                      output_activation="tanh", output_scale=2.0).double()
    torch.nn.init.normal_(net.mlp[-1].weight, std=100.0)
    y = torch.linspace(-50, 50, 201, dtype=torch.float64)[:, None]
    theta = net(torch.zeros(201, 1), torch.zeros(201, 0), y, y, torch.zeros(201, 2))[:, 0, 0] / 2
    assert theta.min() >= 5.0 * math.exp(-2.0) * (1 - 1e-12)
    assert theta.max() <= 5.0 * math.exp(2.0) * (1 + 1e-12)
    assert theta.max() / theta.min() > 40  # the bounds are reached, not a constant


def test_high_gain_structure_refuses_what_it_cannot_be():
    with pytest.raises(ValueError, match="needs one output; the plant has m = 2"):
        GainNetwork(3, 2, 0, ["y"], structure="high_gain", chain=[0, 1, 2])
    with pytest.raises(ValueError, match=r"chain ordering all 3 states, got \[0, 1\]"):
        GainNetwork(3, 1, 0, ["y"], structure="high_gain", chain=[0, 1])
    with pytest.raises(ValueError, match="structure must be one of"):
        GainNetwork(3, 1, 0, ["y"], structure="diagonal")
    with pytest.raises(ValueError, match="theta_init must be > 0"):
        GainNetwork(2, 1, 0, ["y"], structure="high_gain", chain=[0, 1], theta_init=0.0)
