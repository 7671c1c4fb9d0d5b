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

"""Euler and RK4 orders of accuracy on a linear system with an exact solution."""
import math

import pytest
import torch

from nn_smo_ros.core import InputSignal, get_integrator, make_plant, simulate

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
