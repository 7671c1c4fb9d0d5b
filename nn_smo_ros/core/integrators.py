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
Fixed-step integrators (one batched step), chosen by name.

The paper integrates both the plant and the observer with explicit Euler; RK4 is offered
for accuracy checks. A vector field is a callable ``rhs(x) -> dx/dt`` of shape
``(batch, n) -> (batch, n)``; inputs and measurements are held over the step (zero-order
hold), as they are between samples on a real system.
"""
from __future__ import annotations

from typing import Callable, Dict, Optional

import torch

VectorField = Callable[[torch.Tensor], torch.Tensor]
#: ``jacobian(x) -> d rhs/dx``, ``(batch, n) -> (batch, n, n)``.
Jacobian = Callable[[torch.Tensor], torch.Tensor]


def euler_step(rhs: VectorField, x: torch.Tensor, dt: float) -> torch.Tensor:
    """``x + dt rhs(x)``."""
    return x + dt * rhs(x)


def rk4_step(rhs: VectorField, x: torch.Tensor, dt: float) -> torch.Tensor:
    """Classical fourth-order Runge-Kutta step."""
    return _rk4_stages(rhs, x, dt)[0]


def _rk4_stages(rhs: VectorField, x: torch.Tensor, dt: float):
    """Return the RK4 step and its four stage points ``x, x + dt/2 k1, x + dt/2 k2, x + dt k3``."""
    k1 = rhs(x)
    p1 = x + 0.5 * dt * k1
    k2 = rhs(p1)
    p2 = x + 0.5 * dt * k2
    k3 = rhs(p2)
    p3 = x + dt * k3
    k4 = rhs(p3)
    return x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4), (x, p1, p2, p3)


INTEGRATORS: Dict[str, Callable[[VectorField, torch.Tensor, float], torch.Tensor]] = {
    "euler": euler_step,
    "rk4": rk4_step,
}


def get_integrator(name: str) -> Callable[[VectorField, torch.Tensor, float], torch.Tensor]:
    """Look up an integrator by name ('euler' or 'rk4')."""
    try:
        return INTEGRATORS[name]
    except KeyError:
        raise ValueError(f"unknown integrator '{name}'; "
                         f"choose one of {sorted(INTEGRATORS)}") from None


def _vjp(v: torch.Tensor, jac: torch.Tensor) -> torch.Tensor:
    """Row vectors times Jacobians: ``v^T J`` for ``v`` ``(B, n)``, ``J`` ``(B, n, n)``."""
    return (v.unsqueeze(-2) @ jac).squeeze(-2)


class _StepWithJacobian(torch.autograd.Function):
    """
    An explicit step recorded as one autograd node, its backward from closed-form Jacobians.

    Autograd would record every operation of every stage (about 45 nodes for an RK4 step
    of a two-state plant), and training back-propagates through hundreds of steps: most of
    its time is per-node overhead. This node's forward runs the same operations unrecorded
    (bit-identical values) and its backward is the chain rule through the stages, with the
    Jacobian at the four stage points in one batched call.
    """

    @staticmethod
    def forward(ctx, x, name, rhs, jacobian, dt):  # noqa: D102 (torch's interface)
        if name == "rk4":
            out, points = _rk4_stages(rhs, x, dt)
        else:
            out, points = euler_step(rhs, x, dt), (x,)
        ctx.name, ctx.jacobian, ctx.dt = name, jacobian, dt
        ctx.save_for_backward(torch.cat(points))
        return out

    @staticmethod
    @torch.autograd.function.once_differentiable  # second derivatives would be wrong: refuse
    def backward(ctx, grad):  # noqa: D102 (torch's interface)
        dt = ctx.dt
        (points,) = ctx.saved_tensors
        jac = ctx.jacobian(points).reshape(-1, *grad.shape, grad.shape[-1])
        if ctx.name == "euler":
            return grad + dt * _vjp(grad, jac[0]), None, None, None, None
        # out = x + dt/6 (k1 + 2 k2 + 2 k3 + k4), k_i = f(p_i): back through p3, p2, p1, x.
        g_p3 = _vjp((dt / 6.0) * grad, jac[3])
        g_p2 = _vjp((dt / 3.0) * grad + dt * g_p3, jac[2])
        g_p1 = _vjp((dt / 3.0) * grad + (0.5 * dt) * g_p2, jac[1])
        g_x = _vjp((dt / 6.0) * grad + (0.5 * dt) * g_p1, jac[0])
        return grad + g_p3 + g_p2 + g_p1 + g_x, None, None, None, None


def step_with_jacobian(name: str, rhs: VectorField, jacobian: Jacobian, x: torch.Tensor,
                       dt: float) -> torch.Tensor:
    """
    Take the step ``get_integrator(name)(rhs, x, dt)`` as one autograd node.

    Same values as the plain step, bit for bit; the gradient with respect to ``x`` comes
    from ``jacobian`` (``d rhs/dx``, ``(B, n) -> (B, n, n)``), which must be exact, and
    nothing else captured by ``rhs`` gets one: only use it when ``x`` is the one input
    that needs a gradient. ``x`` ``(B, n)``, ``dt`` in s.
    """
    get_integrator(name)
    return _StepWithJacobian.apply(x, name, rhs, jacobian, dt)


def model_step(plant, name: str, x: torch.Tensor, u: Optional[torch.Tensor],
               dt: float) -> torch.Tensor:
    """
    One step of a plant model's flow ``x' = f(x) + B u`` (``u`` held), by integrator ``name``.

    ``plant`` is a :class:`~nn_smo_ros.core.systems.Plant`; ``x`` ``(B, n)``, ``u``
    ``(B, p)`` or None, ``dt`` in s. When a gradient with respect to ``x`` alone is
    recorded (training through a rollout) and the plant has a closed-form drift Jacobian,
    the step is one autograd node (:func:`step_with_jacobian`); otherwise, and always for
    the values, it is the plain step.
    """
    def rhs(z):
        return plant.vector_field(z, u)
    if (x.requires_grad and torch.is_grad_enabled() and plant.has_drift_jacobian
            and (u is None or not u.requires_grad) and not plant.coefficients_require_grad()):
        return step_with_jacobian(name, rhs, plant.drift_jacobian, x, dt)
    return get_integrator(name)(rhs, x, dt)
