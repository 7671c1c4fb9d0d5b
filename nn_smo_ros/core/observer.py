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

r"""
The observer of Farkane et al.: a learned gain plus an adaptive sliding-mode term.

This module is the one place where the paper's equation lives:

.. math::

    \dot{\hat x} = f(\hat x) + B u + L_k\,(y - \hat y) + \nu_k, \qquad \hat y = h(\hat x),

    s_k = y_k - \hat y_k, \qquad \bar K_k = K_0 + \alpha \lVert s_k \rVert^2,
    \qquad \nu_k = \bar K_k\, G_k \tanh(s_k / \phi), \qquad G_k = H(\hat x_k)^\top,

with :math:`L_k = N([t_k, u_k, y_k]; \theta)` from
:class:`~nn_smo_ros.core.gain_network.GainNetwork` and :math:`H = \partial h / \partial x`.
Two deliberate departures from the paper's text, explained in ``docs/method.md``: the SMC
term is injected along :math:`H^\top` (the paper's :math:`\tanh(s)\in\mathbb{R}^m` cannot
be added to an n-vector; its proof uses :math:`H^\top`) and with a plus sign (the paper's
minus sign pushes :math:`\hat x` away from :math:`x`). :math:`\phi = 1` reproduces the
paper's ``tanh(s)``. The corrections are rates: in a step of length ``dt`` they move
:math:`\hat x` by ``dt`` times their value.

Measurements are held over a step: :math:`\hat x_{k+1}` is computed from :math:`y_k`,
:math:`u_k`:

.. math::

    \hat x_{k+1} = \Phi_{dt}(\hat x_k, u_k) + dt\,(L_k s_k + \nu_k),

where :math:`\Phi_{dt}` is the model's flow over one step by the configured integrator
(Euler: :math:`\hat x_k + dt\,(f(\hat x_k) + B u_k)`, the paper's discretisation).
"""
from __future__ import annotations

from dataclasses import dataclass, field, asdict
from typing import List, Optional

import torch

from .choices import MODES
from .integrators import get_integrator, model_step
from .saturation import estimate_bounds
from .systems import Plant


def gain_depends_on_estimate(gain_network: torch.nn.Module) -> bool:
    """Whether a gain network (eager or TorchScript) reads yhat, s or xhat."""
    features = getattr(gain_network, "features", None)
    return features is None or any(f in ("yhat", "s", "xhat") for f in features)


def adaptive_smc_term(s: torch.Tensor, output_jacobian: torch.Tensor, k0, alpha,
                      boundary_layer) -> torch.Tensor:
    """
    Return the adaptive sliding-mode term ``nu = (k0 + alpha ||s||^2) H^T tanh(s / phi)``.

    Parameters
    ----------
    s : (B, m)
        Sliding surface (output error), output units.
    output_jacobian : (B, m, n)
        ``H = dh/dx`` at the estimate.
    k0, alpha, boundary_layer : floats or 0-d tensors (learned scales)
        ``k0`` in 1/s, ``alpha`` in 1/(s · output²), ``phi`` in output units.

    Returns
    -------
    (B, n), a rate (state units per second).

    """
    k_bar = k0 + alpha * (s * s).sum(-1, keepdim=True)
    direction = torch.tanh(s / boundary_layer)
    return k_bar * (direction.unsqueeze(-2) @ output_jacobian).squeeze(-2)


class ObserverError(ValueError):
    """Observer settings that cannot be used."""


@dataclass
class ObserverSettings:
    """
    Settings of the observer.

    Attributes
    ----------
    dt : float, s
        Integration step (the sampling period of the measurements).
    k0, alpha : float
        Adaptive SMC gain ``K = k0 + alpha ||s||^2`` (paper: 5 and 0.01), in 1/s.
    boundary_layer : float
        ``phi`` in ``tanh(s / phi)``; 1 is the paper's ``tanh(s)``.
    integrator : 'euler' or 'rk4'
        How the model's flow ``Phi_dt`` is integrated; the correction is injected once
        per sample either way.
    mode : one of :data:`MODES`
    constant_gain : (n*m) floats, row-major, for the 'constant*' modes
    divergence_bound : float
        An estimate with any ``|xhat_i|`` above this (or not finite) counts as diverged.
    estimate_lower, estimate_upper : n floats each (state units), or [] for no bound
        Saturation of the estimate after every step (:mod:`.saturation`: the remedy for
        high-gain peaking); ``±inf`` leaves a side open.

    """

    dt: float = 0.01
    k0: float = 5.0
    alpha: float = 0.01
    boundary_layer: float = 1.0
    integrator: str = "euler"
    mode: str = "nn_smc"
    constant_gain: List[float] = field(default_factory=list)
    divergence_bound: float = 1e6
    estimate_lower: List[float] = field(default_factory=list)
    estimate_upper: List[float] = field(default_factory=list)

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ObserverError(f"unknown observer mode '{self.mode}'; "
                                f"choose one of {sorted(MODES)}")
        get_integrator(self.integrator)
        if not self.dt > 0:
            raise ObserverError(f"observer dt must be > 0 s, got {self.dt}")
        if self.k0 < 0 or self.alpha < 0:
            raise ObserverError(f"k0 and alpha must be >= 0, got k0={self.k0}, alpha={self.alpha}")
        if not self.boundary_layer > 0:
            raise ObserverError(f"boundary_layer must be > 0, got {self.boundary_layer}")

    def to_dict(self) -> dict:
        """Plain-dict form (for metadata)."""
        return asdict(self)

    def take_smc_constants(self, other: "ObserverSettings") -> None:
        """
        Take ``other``'s SMC constants (k0, alpha, boundary layer), in place.

        What a node may change at run time: in place, because the online step and its
        fast path read these settings at every step.
        """
        self.k0, self.alpha, self.boundary_layer = other.k0, other.alpha, other.boundary_layer


class Observer:
    """
    The observer for one plant: single steps (the node) and batched rollouts (training).

    Parameters
    ----------
    plant : Plant
    settings : ObserverSettings
    gain_network : GainNetwork or TorchScript module with the same forward, or None
        Required by the 'nn*' modes.

    """

    def __init__(self, plant: Plant, settings: ObserverSettings,
                 gain_network: Optional[torch.nn.Module] = None) -> None:
        self.plant = plant
        self.settings = settings
        self.use_network, self.use_constant, self.use_smc = MODES[settings.mode]
        if self.use_network and gain_network is None:
            raise ObserverError(f"observer mode '{settings.mode}' needs a gain network")
        self.gain_network = gain_network if self.use_network else None
        self.constant_gain: Optional[torch.Tensor] = None
        if self.use_constant:
            if len(settings.constant_gain) != plant.n * plant.m:
                raise ObserverError(
                    f"observer mode '{settings.mode}' needs constant_gain with n*m = "
                    f"{plant.n * plant.m} entries (row-major n x m), "
                    f"got {len(settings.constant_gain)}")
            self.constant_gain = torch.tensor(settings.constant_gain, dtype=torch.float64
                                              ).reshape(plant.n, plant.m)
        try:
            self.bounds = estimate_bounds(settings, plant.n, plant.state_names)
        except ValueError as err:
            raise ObserverError(str(err)) from None

    # ---- the equation ------------------------------------------------------------
    def sliding_surface(self, y: torch.Tensor, xhat: torch.Tensor) -> torch.Tensor:
        """Output error ``s = y - h(xhat)``, ``(B, m)``."""
        return y - self.plant.output(xhat)

    def smc_term(self, s: torch.Tensor, xhat: torch.Tensor) -> torch.Tensor:
        """Adaptive SMC term ``nu = (K0 + alpha||s||^2) H(xhat)^T tanh(s/phi)``, ``(B, n)``."""
        st = self.settings
        return adaptive_smc_term(s, self.plant.output_jacobian(xhat), st.k0, st.alpha,
                                 st.boundary_layer)

    def correction(self, xhat: torch.Tensor, y: torch.Tensor, gain: Optional[torch.Tensor],
                   yhat: Optional[torch.Tensor] = None) -> Optional[torch.Tensor]:
        """
        Return the observer's correction rate ``L s + nu`` ``(B, n)``, or None when it has none.

        ``yhat = h(xhat)`` may be passed when the caller has it already.
        """
        if gain is None and not self.use_smc:
            return None
        s = self.sliding_surface(y, xhat) if yhat is None else y - yhat
        corr = None
        if gain is not None:
            corr = (gain @ s.unsqueeze(-1)).squeeze(-1)
        if self.use_smc:
            nu = self.smc_term(s, xhat)
            corr = nu if corr is None else corr + nu
        return corr

    def gain(self, t: torch.Tensor, u: torch.Tensor, y: torch.Tensor, xhat: torch.Tensor,
             yhat: Optional[torch.Tensor] = None) -> Optional[torch.Tensor]:
        """
        Return the gain ``L`` ``(B, n, m)`` at ``t`` ``(B, 1)``; None in the SMC-only mode.

        A ``constant_gain`` of shape ``(B, n, m)`` (set after construction) gives every run
        of the batch its own gain: all the candidates of a tuning in one rollout.
        """
        if self.gain_network is not None:
            return self.gain_network(t, u, y, self.plant.output(xhat) if yhat is None else yhat,
                                     xhat)
        if self.constant_gain is not None:
            gain = self.constant_gain.to(xhat)
            return gain if gain.dim() == 3 else gain.expand(xhat.shape[0], -1, -1)
        return None

    def step(self, xhat: torch.Tensor, t: float, u: Optional[torch.Tensor],
             y: torch.Tensor, yhat: Optional[torch.Tensor] = None) -> torch.Tensor:
        """
        One observer step from ``t`` to ``t + dt``.

        Parameters
        ----------
        xhat : (B, n)
            Estimate at ``t``.
        t : float, s
            Time at the start of the step.
        u : (B, p) or (p,), or None
            Input held over the step, or None for an autonomous plant.
        y : (B, m)
            Measurement at ``t``.
        yhat : (B, m), optional
            ``h(xhat)``, if the caller has computed it already.

        Returns
        -------
        (B, n) estimate at ``t + dt``, with the plant's constraints and the estimate's
        saturation applied.

        """
        b = xhat.shape[0]
        u_b = self._batched_input(u, b, xhat)
        if yhat is None:
            yhat = self.plant.output(xhat)  # once: the gain's features and s share it
        gain = self.gain(torch.full((b, 1), float(t), dtype=xhat.dtype), u_b, y, xhat, yhat)
        return self._advance(xhat, u_b, y, gain, yhat=yhat)

    def _advance(self, xhat, u_b, y, gain, with_open_loop: bool = False, yhat=None):
        """
        Take one step: the model's flow over ``dt``, plus the correction injected once per sample.

        The flow is integrated by the integrator; the correction is ``dt`` times its rate at
        ``(x̂_k, y_k)``. Optionally also return the open-loop step ``f_d(xhat) + B u``, which it
        shares.

        Why not integrate the correction through the integrator's stages: ``y_k`` is held
        over the step, so the later stages would compare it with ``ŷ`` at later times, a
        bias of about ``dt/2 · ẋ`` whatever the gain (1.3e−2 on system 3 for every
        constant-gain observer, against 2e−5 this way; ``docs/method.md``). With Euler the
        two readings are the same step.
        """
        u_arg = u_b if self.plant.p else None
        free = self._open_loop(xhat, u_arg)
        corr = self.correction(xhat, y, gain, yhat)
        nxt = self.limit(free if corr is None else free + self.settings.dt * corr)
        return (nxt, free) if with_open_loop else nxt

    def limit(self, xhat: torch.Tensor) -> torch.Tensor:
        """Apply the plant's hard constraints, then the estimate's saturation, ``(B, n)``."""
        return self.bounds.apply(self.plant.constrain(xhat))

    def _open_loop(self, xhat: torch.Tensor, u_arg: Optional[torch.Tensor]) -> torch.Tensor:
        return model_step(self.plant, self.settings.integrator, xhat, u_arg, self.settings.dt)

    def predict(self, xhat: torch.Tensor, u: Optional[torch.Tensor]) -> torch.Tensor:
        """Open-loop step ``f_d(xhat) + B u`` (no measurement: prediction only), ``(B, n)``."""
        u_b = self._batched_input(u, xhat.shape[0], xhat)
        return self.limit(self._open_loop(xhat, u_b if self.plant.p else None))

    open_loop = predict  # the name the filters share (training's k-step predictions)

    def _batched_input(self, u, b, like):
        if self.plant.p == 0 or u is None:
            return like.new_zeros((b, self.plant.p))
        return u.to(like).expand(b, self.plant.p) if u.ndim == 1 else u.to(like)

    def diverged(self, xhat: torch.Tensor) -> torch.Tensor:
        """Per-row flag ``(B,)``: not finite or beyond the divergence bound."""
        return (~torch.isfinite(xhat).all(-1)
                | (xhat.abs() > self.settings.divergence_bound).any(-1))

    # ---- batched rollout (training, evaluation) ------------------------------------
    def rollout(self, t: torch.Tensor, u: torch.Tensor, y: torch.Tensor, xhat0: torch.Tensor,
                truncate_every: int = 0) -> "Rollout":
        """
        Run the observer over recorded measurements.

        Parameters
        ----------
        t : (N,)
            Times, s (uniform step ``settings.dt``).
        u : (N, p) or (B, N, p)
            Inputs shared by the batch, or one input record per trajectory (``p`` may be 0).
        y : (B, N, m)
            Measurements.
        xhat0 : (B, n)
            Initial estimates.
        truncate_every : int
            Detach the estimate every so many steps (truncated back-propagation through
            time); 0 keeps the whole graph.

        Returns
        -------
        Rollout with ``xhat`` (B, N, n) (``xhat[:, 0] = xhat0``) and ``correction``
        (B, N-1, n), the part of each step not explained by the open-loop model.

        """
        b, n_steps = y.shape[0], y.shape[1]
        u_b = u.to(xhat0)
        u_b = u_b.unsqueeze(0).expand(b, -1, -1) if u_b.dim() == 2 else u_b
        gains = None
        if self.gain_network is not None and not gain_depends_on_estimate(self.gain_network):
            # Gains depend only on (t, u, y): one batched call for the whole horizon.
            flat = b * n_steps
            tt = t.to(xhat0).reshape(1, n_steps, 1).expand(b, -1, -1).reshape(flat, 1)
            dummy_y = y.reshape(flat, -1)
            gains = self.gain_network(tt, u_b.reshape(flat, -1), dummy_y, dummy_y,
                                      xhat0.new_zeros((flat, self.plant.n)))
            # One unbind, not an index per step: each index's backward would add a
            # full-size zero gradient of ``gains`` (quadratic in the horizon).
            gains = gains.reshape(b, n_steps, self.plant.n, self.plant.m).unbind(1)
        xs = [xhat0]
        corrections = []
        xhat = xhat0
        for k in range(n_steps - 1):
            if truncate_every and k and k % truncate_every == 0:
                xhat = xhat.detach()
            u_k = u_b[:, k]
            yhat = self.plant.output(xhat)
            if gains is not None:
                gain = gains[k]
            else:
                gain = self.gain(t[k].to(xhat0).expand(b, 1), u_k, y[:, k], xhat, yhat)
            nxt, free = self._advance(xhat, u_k, y[:, k], gain, with_open_loop=True, yhat=yhat)
            corrections.append(nxt - free)
            xs.append(nxt)
            xhat = nxt
        return Rollout(xhat=torch.stack(xs, dim=1), correction=torch.stack(corrections, dim=1))


@dataclass
class Rollout:
    """
    Result of a rollout: ``xhat`` (B, N, n), ``correction`` (B, N-1, n).

    The Kalman filters (and the learned Riccati observer) add ``innovation_cov``
    (B, N-1, m, m), the covariance ``S_k`` each update predicted for its innovation (for
    the NIS), and ``filtered`` (B, N-1, n), the updated estimates ``x̂(k | k)`` that have
    used ``y_k``; the paper's observer has neither (its correction enters the next step).
    """

    xhat: torch.Tensor
    correction: torch.Tensor
    innovation_cov: Optional[torch.Tensor] = None
    filtered: Optional[torch.Tensor] = None
