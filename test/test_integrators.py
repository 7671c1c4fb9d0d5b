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

"""Euler and RK4: orders of accuracy, and the one-node step training differentiates."""
import copy
import math

import pytest
import torch

from nn_smo_ros.core import (GainNetwork, InputSignal, Observer, ObserverSettings,
                             get_integrator, make_plant, simulate)
from nn_smo_ros.core.integrators import model_step
from nn_smo_ros.core.systems import PLANTS, Plant

A = torch.tensor([[0.0, 1.0], [-4.0, -0.4]], dtype=torch.float64)
X0 = torch.tensor([[1.0, -0.5]], dtype=torch.float64)
T = 2.0


def _final_error(name: str, steps: int) -> float:
    step = get_integrator(name)
    x = X0.clone()
    dt = T / steps
    for _ in range(steps):
        x = step(lambda z: z @ A.T, x, dt)
    exact = X0 @ torch.linalg.matrix_exp(A * T).T
    return float((x - exact).norm())


@pytest.mark.parametrize("name,order", [("euler", 1), ("rk4", 4)])
def test_order_of_accuracy(name, order):
    errors = [_final_error(name, n) for n in (100, 200, 400)]
    observed = [math.log2(errors[i] / errors[i + 1]) for i in range(2)]
    for o in observed:
        assert o == pytest.approx(order, abs=0.15), (name, errors, observed)


def test_unknown_integrator():
    with pytest.raises(ValueError, match=r"unknown integrator 'rk5'.*\['euler', 'rk4'\]"):
        get_integrator("rk5")


def test_simulate_matches_exact_solution_and_is_seeded():
    plant = make_plant("helper_plants:DampedOscillator", params={"w": 2.0, "z": 0.1})
    traj = simulate(plant, X0, InputSignal(), 0.01, 200, "rk4")
    exact = X0 @ torch.linalg.matrix_exp(A * 2.0).T
    assert traj.x.shape == (1, 201, 2) and traj.y.shape == (1, 201, 1)
    assert torch.allclose(traj.x[0, -1], exact[0], atol=1e-8)
    a = simulate(plant, X0, InputSignal(), 0.01, 50, measurement_noise_std=0.1, seed=3)
    b = simulate(plant, X0, InputSignal(), 0.01, 50, measurement_noise_std=0.1, seed=3)
    c = simulate(plant, X0, InputSignal(), 0.01, 50, measurement_noise_std=0.1, seed=4)
    assert torch.equal(a.y, b.y) and not torch.equal(a.y, c.y)
    noise = (a.y[..., 0] - a.x[..., 0]).flatten()
    assert float(noise.std()) == pytest.approx(0.1, rel=0.25)


def test_square_wave_is_the_papers():
    sig = InputSignal(kind="square", p=2, u_max=[3.0], u_min=[1.0], frequency=0.1)
    t = torch.tensor([0.5, 3.0]).numpy()  # sin(0.5 pi * 0.5) > 0, sin(0.5 pi * 3) < 0
    assert sig.sample(t).tolist() == [[3.0, 3.0], [1.0, 1.0]]


def test_substeps_make_the_simulated_truth_finer():
    """Euler at dt/10 is ten times closer to the exact solution than Euler at dt."""
    from helper_plants import DampedOscillator

    plant = DampedOscillator(z=0.0)  # x1 = cos t exactly from (1, 0)
    x0 = torch.tensor([[1.0, 0.0]], dtype=torch.float64)
    errs = []
    for substeps in (1, 10):
        traj = simulate(plant, x0, InputSignal(kind="zero", p=0), 0.01, 200, "euler",
                        substeps=substeps)
        assert traj.t.shape == (201,)
        errs.append(abs(float(traj.x[0, -1, 0]) - math.cos(2.0)))
    assert 8.0 < errs[0] / errs[1] < 12.0, errs


def _without_closed_form(plant):
    """Return the same plant with its Jacobian by autograd: the plain, many-node step."""
    twin = copy.copy(plant)
    twin.__class__ = type(f"Plain{type(plant).__name__}", (type(plant),),
                          {"drift_jacobian": Plant.drift_jacobian})
    assert not twin.has_drift_jacobian
    return twin


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
@pytest.mark.parametrize("name", sorted(n for n, c in PLANTS.items()
                                        if c.drift_jacobian is not Plant.drift_jacobian))
def test_step_as_one_node_has_the_plain_steps_value_and_gradient(name, integrator):
    """The single-node step is the plain step bit for bit, and its gradient is autograd's."""
    plant = make_plant(name)
    gen = torch.Generator().manual_seed(2)
    lo, hi = (torch.tensor(v, dtype=torch.float64) for v in plant.x0_range)
    x = (lo + (hi - lo) * torch.rand(8, plant.n, dtype=torch.float64, generator=gen))
    u = torch.rand(8, plant.p, dtype=torch.float64, generator=gen) if plant.p else None
    cotangent = torch.randn(8, plant.n, dtype=torch.float64, generator=gen)
    grads = []
    for model in (plant, _without_closed_form(plant)):
        xr = x.clone().requires_grad_(True)
        out = model_step(model, integrator, xr, u, 0.05)
        assert (out.grad_fn is not None and "StepWithJacobian" in type(out.grad_fn).__name__) \
            == model.has_drift_jacobian
        grads.append((out.detach(), torch.autograd.grad(out, xr, cotangent)[0]))
    (fused, g_fused), (plain, g_plain) = grads
    assert torch.equal(fused, plain)
    assert torch.allclose(g_fused, g_plain, rtol=1e-11, atol=1e-13)


def test_a_rollouts_gradient_is_the_same_through_the_one_node_steps():
    """Training's gradient: the loss of an RK4 rollout, by gain-network parameter."""
    plant = make_plant("reverse_duffing")
    settings = ObserverSettings(dt=0.01, integrator="rk4", mode="nn_smc")
    torch.manual_seed(0)
    net = GainNetwork(plant.n, plant.m, plant.p, features=("y", "yhat", "xhat"), hidden_width=8,
                      output_init="xavier").double()
    t = torch.arange(200, dtype=torch.float64) * 0.01
    y = torch.sin(t).reshape(1, -1, 1).expand(3, -1, -1)
    xhat0 = torch.tensor([[0.5, -0.5], [1.0, 0.0], [-1.0, 0.3]], dtype=torch.float64)
    grads = []
    for model in (plant, _without_closed_form(plant)):
        net.zero_grad()
        xhat = Observer(model, settings, net).rollout(t, torch.zeros(200, 0), y, xhat0).xhat
        ((model.output(xhat.reshape(-1, plant.n)).reshape(3, -1, 1) - y) ** 2).mean().backward()
        grads.append(torch.cat([p.grad.flatten() for p in net.parameters()]))
    assert grads[0].abs().max() > 0
    assert torch.allclose(grads[0], grads[1], rtol=1e-9, atol=1e-12)


def test_a_coefficient_being_calibrated_still_gets_its_gradient():
    """With a coefficient that requires grad, the step is autograd's own, through it."""
    a = torch.tensor(1.0, dtype=torch.float64, requires_grad=True)
    plant = make_plant("sin_cos_oscillator").with_coefficients({"a": a})
    x = torch.tensor([[0.4, -0.2]], dtype=torch.float64, requires_grad=True)
    model_step(plant, "rk4", x, None, 0.1).sum().backward()
    assert a.grad is not None and float(a.grad) != 0.0 and x.grad is not None


def test_the_one_node_step_refuses_a_second_derivative():
    """Its backward is not itself differentiated: asking for that is an error, not a zero."""
    plant = make_plant("reverse_duffing")
    x = torch.tensor([[0.3, -0.1]], dtype=torch.float64, requires_grad=True)
    (grad,) = torch.autograd.grad(model_step(plant, "rk4", x, None, 0.1).sum(), x,
                                  create_graph=True)
    with pytest.raises(RuntimeError, match="once_differentiable|does not require grad"):
        torch.autograd.grad(grad.sum(), x)
