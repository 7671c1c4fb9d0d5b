"""The gain network: shapes, features, output activation, normalisation, gradcheck."""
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
    linears = [l for l in net.mlp if isinstance(l, torch.nn.Linear)]
    assert [(l.in_features, l.out_features) for l in linears] == [(4, 64), (64, 64), (64, 3)]
    assert sum(isinstance(l, torch.nn.Tanh) for l in net.mlp) == 2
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
    y = 3.0 + 2.0 * torch.randn(4, 101, 1, dtype=torch.float64, generator=torch.Generator().manual_seed(1))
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
        return torch.func.functional_call(net, dict(zip([n for n, _ in net.named_parameters()], ps)),
                                          (t.detach(), u.detach(), y.detach(), yhat.detach(), xhat.detach()))
    assert torch.autograd.gradcheck(as_fn_of_params, tuple(p.detach().clone().requires_grad_() for p in params))


def test_weight_penalty_layers():
    net = GainNetwork(2, 1, 0, hidden_width=4)
    linears = [l for l in net.mlp if isinstance(l, torch.nn.Linear)]
    total = sum(float((l.weight.detach() ** 2).sum()) for l in linears)
    assert float(net.weight_penalty("all").detach()) == pytest.approx(total)
    assert float(net.weight_penalty("output").detach()) == pytest.approx(float((linears[-1].weight.detach() ** 2).sum()))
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
