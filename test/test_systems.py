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

"""The benchmark plants: f against hand-computed values, shapes, dtypes, registry, plugins."""
import math

import pytest
import torch

from nn_smo_ros.core import PLANTS, PlantError, make_plant, resolve_plant_class

# (plant, output, x, u, expected f(x) + B u), each value computed by hand from the paper's
# equations.
S2 = math.sqrt(2.0)
TANK_K = 5e-5 * math.sqrt(2 * 9.81) / 0.0154
CASES = [
    ("rossler", "", [1.0, 2.0, 3.0], None,
     [-2.0 - 3.0, 1.0 + 0.2 * 2.0, 0.2 + 3.0 * (1.0 - 5.7)]),
    ("harmonic_oscillator", "", [2.0, -1.0, 3.0], None, [-1.0, -6.0, 0.0]),
    ("sin_cos_oscillator", "x1", [1.0, 1.0], None, [1.0 + math.sin(1.0), -1.0 + math.cos(1.0)]),
    ("sanfelice", "x1+x2", [1.0, 2.0], None, [2.0 * S2, -1.0 * 4.0 / S2]),
    ("sanfelice_modified", "", [1.0, 1.0], None, [S2, -1.0 / S2]),
    ("reverse_duffing", "", [0.5, 2.0], None, [8.0, -0.5]),
    ("three_tank", "", [0.5, 0.3, 0.1], [1e-4, 2e-4],
     [1e-4 / 0.0154 - 0.5 * TANK_K * math.sqrt(0.2),
      0.5 * TANK_K * math.sqrt(0.2) - 0.5 * TANK_K * math.sqrt(0.2),
      2e-4 / 0.0154 + 0.5 * TANK_K * math.sqrt(0.2) - 0.675 * TANK_K * math.sqrt(0.1)]),
    # flow reverses when the downstream tank is fuller
    ("three_tank", "", [0.1, 0.3, 0.3], [0.0, 0.0],
     [0.5 * TANK_K * math.sqrt(0.2), -0.5 * TANK_K * math.sqrt(0.2),
      -0.675 * TANK_K * math.sqrt(0.3)]),
]


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("name,output,x,u,expected", CASES)
def test_vector_field_matches_hand_computed(name, output, x, u, expected, dtype):
    plant = make_plant(name, output)
    xt = torch.tensor([x], dtype=dtype)
    ut = None if u is None else torch.tensor(u, dtype=dtype)
    got = plant.vector_field(xt, ut)
    assert got.dtype == dtype and got.shape == (1, plant.n)
    tol = 1e-5 if dtype == torch.float32 else 1e-12
    assert torch.allclose(got[0].double(), torch.tensor(expected, dtype=torch.float64),
                          rtol=tol, atol=tol)


@pytest.mark.parametrize("name", sorted(PLANTS))
def test_batched_and_jacobians(name):
    plant = make_plant(name)
    lo, hi = (torch.tensor(v, dtype=torch.float64) for v in plant.x0_range)
    x = lo + (hi - lo) * torch.rand(5, plant.n, dtype=torch.float64,
                                    generator=torch.Generator().manual_seed(0))
    f = plant.drift(x)
    assert f.shape == (5, plant.n) and torch.isfinite(f).all()
    for i in range(5):  # batched rows equal single-row evaluation
        assert torch.allclose(plant.drift(x[i:i + 1])[0], f[i])
    assert plant.output(x).shape == (5, plant.m)
    h_jac = plant.output_jacobian(x)
    assert h_jac.shape == (5, plant.m, plant.n)
    auto = torch.func.vmap(torch.func.jacrev(lambda xi: plant.output(xi[None])[0]))(x)
    assert torch.allclose(h_jac, auto)
    assert plant.state_jacobian(x).shape == (5, plant.n, plant.n)


@pytest.mark.parametrize("name", sorted(PLANTS))
def test_closed_form_jacobian_equals_autograd(name):
    # Perturbed coefficients, so a coefficient left out of the closed form shows; the
    # doubled IC box, and for the tanks levels that meet (the clamp's zero slope).
    cls = PLANTS[name]
    plant = make_plant(name, params={k: v * 1.3 for k, v in cls.default_params.items()})
    lo, hi = (torch.tensor(v, dtype=torch.float64) for v in plant.x0_range)
    x = lo - (hi - lo) / 2 + 2 * (hi - lo) * torch.rand(
        64, plant.n, dtype=torch.float64, generator=torch.Generator().manual_seed(1))
    if name == "three_tank":
        meet = torch.tensor([[0.3, 0.3, 0.3], [0.2, 0.2, 0.0]], dtype=torch.float64)
        x = torch.cat([x.abs(), meet])
    closed = plant.drift_jacobian(x)
    if closed is None:
        pytest.skip(f"'{name}' has no closed-form Jacobian")
    auto = torch.func.vmap(torch.func.jacrev(lambda xi: plant.drift(xi[None])[0]))(x)
    assert closed.shape == auto.shape == (len(x), plant.n, plant.n)
    assert torch.allclose(closed, auto, rtol=1e-12, atol=1e-12)
    # differentiable, as the learned Riccati gain needs it to be
    xr = x.clone().requires_grad_(True)
    plant.state_jacobian(xr).sum().backward()
    assert torch.isfinite(xr.grad).all()


def test_output_variants():
    assert make_plant("sin_cos_oscillator", "x1+x2").output(
        torch.tensor([[1.0, 2.0]])).item() == 3.0
    assert make_plant("sanfelice", "x1").output(torch.tensor([[1.0, 2.0]])).item() == 1.0
    with pytest.raises(PlantError, match=r"no output 'x3'.*choose one of \['x1', 'x1\+x2'\]"):
        make_plant("sin_cos_oscillator", "x3")


def test_three_tank_gradient_finite_where_levels_meet():
    plant = make_plant("three_tank")
    x = torch.tensor([[0.3, 0.3, 0.0]], dtype=torch.float64, requires_grad=True)
    plant.drift(x).sum().backward()
    assert torch.isfinite(x.grad).all()
    assert torch.equal(plant.constrain(torch.tensor([[-0.1, 0.2, -1e-3]])),
                       torch.tensor([[0.0, 0.2, 0.0]]))


def test_unknown_plant_lists_registered():
    with pytest.raises(PlantError) as err:
        make_plant("rosler")
    for name in PLANTS:
        assert name in str(err.value)


@pytest.mark.parametrize("name,params,x,expected", [
    ("harmonic_oscillator", {"k": 2.0}, [2.0, -1.0, 3.0], [-1.0, -12.0, 0.0]),
    ("sin_cos_oscillator", {"a": 2.0, "b": 0.5, "c": 3.0}, [1.0, 1.0],
     [1.0 + 2.0 * math.sin(1.0), -0.5 + 3.0 * math.cos(1.0)]),
    ("sanfelice", {"a": 2.0, "b": 3.0}, [1.0, 2.0], [4.0 * S2, -3.0 * 4.0 / S2]),
    ("sanfelice_modified", {"a": 0.5, "b": 2.0}, [1.0, 1.0], [0.5 * S2, -2.0 / S2]),
    ("reverse_duffing", {"a": 1.1, "b": 0.9}, [0.5, 2.0], [8.8, -0.45]),
])
def test_every_benchmark_names_its_coefficients_and_they_act(name, params, x, expected):
    """Check each coefficient scales its term, and that the defaults are the paper's terms."""
    plant = make_plant(name, params=params)
    assert set(params) == set(plant.default_params) and all(
        v == 1.0 for v in plant.default_params.values())
    f = plant.drift(torch.tensor([x], dtype=torch.float64))[0]
    assert f.tolist() == pytest.approx(expected, rel=1e-12)
    assert plant.identity["params"] == params


def test_every_registered_benchmark_has_coefficients():
    assert all(PLANTS[name].default_params for name in (
        "rossler", "harmonic_oscillator", "sin_cos_oscillator", "sanfelice",
        "sanfelice_modified", "three_tank", "reverse_duffing"))


def test_a_model_can_be_wrong_in_every_coefficient_but_the_constants_of_nature():
    tanks = make_plant("three_tank", params={"gamma1": 0.6})
    assert "g" in tanks.params and tanks.constants_of_nature == ("g",)
    assert tanks.calibratable_params() == {k: v for k, v in tanks.params.items() if k != "g"}
    assert tanks.calibratable_params()["gamma1"] == 0.6
    assert make_plant("rossler").calibratable_params() == {"a": 0.2, "b": 0.2, "c": 5.7}


def test_unknown_parameter_lists_known():
    with pytest.raises(PlantError, match=r"no parameter\(s\) \['d'\].*\['a', 'b', 'c'\]"):
        make_plant("rossler", params={"d": 1.0})
    assert make_plant("rossler", params={"a": 0.3}).params["a"] == 0.3


def test_plugin_plants():
    plant = make_plant("helper_plants:DampedOscillator", params={"w": 2.0})
    assert plant.n == 2 and plant.params == {"w": 2.0, "z": 0.1}
    assert torch.allclose(plant.drift(torch.tensor([[1.0, 1.0]])), torch.tensor([[1.0, -4.4]]))
    nonlinear = make_plant("helper_plants:PendulumWithAngleSensor")
    jac = nonlinear.output_jacobian(torch.tensor([[0.5, 0.0]], dtype=torch.float64))
    assert torch.allclose(jac, torch.tensor([[[math.cos(0.5), 0.0]]], dtype=torch.float64))


@pytest.mark.parametrize("path,message", [
    ("helper_plants:Missing", "has no attribute 'Missing'"),
    ("no_such_module_xyz:Plant", "cannot import plugin plant module 'no_such_module_xyz'"),
    ("helper_plants:NotAPlant", "not a subclass of nn_smo_ros.core.Plant"),
    ("helper_plants:NoOutput", "missing drift\\(x\\) or output\\(x\\)"),
])
def test_malformed_plugins_are_refused(path, message):
    with pytest.raises(PlantError, match=message):
        make_plant(path)


def test_registry_resolves_classes():
    assert resolve_plant_class("three_tank").name == "three_tank"


@pytest.mark.parametrize("name, scaled, state", [
    # x2' = -k x3 x1: only k x3 is seen; k -> λk with x3 -> x3 / λ
    ("harmonic_oscillator", lambda p, lam: {"k": p["k"] * lam}, lambda x, lam: x * torch.tensor(
        [1.0, 1.0, 1.0 / lam], dtype=torch.float64)),
    # x1' = a x2³, x2' = -b x1: x2 -> λ x2 with (a, b) -> (a / λ³, λ b)
    ("reverse_duffing", lambda p, lam: {"a": p["a"] / lam ** 3, "b": p["b"] * lam},
     lambda x, lam: x * torch.tensor([1.0, lam], dtype=torch.float64)),
])
def test_output_symmetries_that_no_observer_can_see_through(name, scaled, state):
    """
    Check the exact symmetries of two plants' output maps (docs/findings.md, issue 17).

    Another set of coefficients, with the unmeasured state rescaled, gives the same output
    for all time: from measurements alone the coefficients are known only up to the
    symmetry, and the unmeasured state only up to its scale.
    """
    from nn_smo_ros.core import InputSignal, simulate
    plant = make_plant(name)
    x0 = torch.tensor([list(plant.x0_range[0]), list(plant.x0_range[1])], dtype=torch.float64)
    base = simulate(plant, x0, InputSignal(), 0.01, 500, "rk4")
    (symmetry,) = plant.output_symmetries  # what the plant declares is this one
    for lam in (0.8, 1.1):
        moved = scaled(plant.params, lam)
        twin = plant.with_coefficients(moved)
        other = simulate(twin, state(x0, lam), InputSignal(), 0.01, 500, "rk4")
        assert torch.allclose(other.y, base.y, rtol=0, atol=1e-10), (name, lam)
        assert not torch.allclose(other.x, base.x, atol=1e-3)  # the states differ
        for k, v in moved.items():  # along the declared direction, in logarithms
            assert math.log(v / plant.params[k]) == pytest.approx(
                symmetry.get(k, 0.0) * math.log(lam), abs=1e-12)
        # A calibration projected off it lands where the datasheet's coefficients do.
        assert plant.off_output_symmetries(moved) == pytest.approx(plant.params, rel=1e-12)


def test_a_calibration_keeps_what_the_outputs_see_and_drops_the_rest():
    duffing = make_plant("reverse_duffing")
    projected = duffing.off_output_symmetries({"a": 0.062, "b": 2.869})  # a +10 % noisy cell
    assert projected["a"] * projected["b"] ** 3 == pytest.approx(0.062 * 2.869 ** 3)
    # Of the coefficients with that a b³, the nearest to the datasheet's in logarithms,
    # which is where the projection of the truth (1.1, 1.1) lands too.
    assert projected == pytest.approx(duffing.off_output_symmetries({"a": 1.1, "b": 1.1}),
                                      rel=1e-3)
    assert projected == pytest.approx({"a": 1.0389, "b": 1.1212}, abs=1e-4)
    assert make_plant("harmonic_oscillator").off_output_symmetries({"k": 866.0}) == {"k": 1.0}
    # A plant without a declared symmetry keeps its calibration as found.
    assert make_plant("sanfelice").off_output_symmetries({"a": 1.1, "b": 0.9}) \
        == pytest.approx({"a": 1.1, "b": 0.9}, rel=1e-12)


@pytest.mark.parametrize("name", [n for n in sorted(PLANTS) if PLANTS[n].state_range])
def test_a_declared_box_holds_the_orbits_from_the_initial_box(name):
    """
    A plant's ``state_range`` holds every state reached from ``x0_range``, within ±10 %.

    It is a saturation box by default, and the Riccati trainer refuses a calibration whose
    estimates leave it: a box that clipped a true orbit would refuse an honest one. Runs
    from the corners and centre of the initial box, on coefficients scaled by 0.9 and 1.1.
    """
    import itertools

    from nn_smo_ros.core import InputSignal, simulate
    plant = make_plant(name)
    low, high = plant.x0_range
    corners = [list(c) for c in itertools.product(*zip(low, high))]
    x0 = torch.tensor(corners + [[(a + b) / 2 for a, b in zip(low, high)]],
                      dtype=torch.float64)
    box_low, box_high = (torch.tensor(b, dtype=torch.float64) for b in plant.state_range)
    for scale in (0.9, 1.1):
        model = plant.with_coefficients({k: v * scale for k, v in plant.params.items()})
        x = simulate(model, x0, InputSignal(), 0.01, 2000, "rk4").x
        assert bool(((x >= box_low) & (x <= box_high)).all()), (name, scale)
