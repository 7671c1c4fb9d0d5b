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
Classical observers to compare the learned one with: EKF, UKF, high-gain.

Each works on the same plant definition as the learned observer (:class:`~.systems.Plant`)
and has the same batched ``rollout(t, u, y, xhat0)`` as :meth:`.observer.Observer.rollout`,
so every method sees the same samples. The constant-gain Luenberger-type observer and
the plain sliding-mode observer are modes of :class:`~.observer.Observer` (``constant``,
``smc``); :func:`high_gain_settings` gives the constant mode a high-gain structure.

Information set: like the learned observer, whose ``xhat[k]`` uses ``y`` up to ``k - 1``,
the filters report at index ``k`` their prediction ``x̂(k | k-1)`` (before ``y_k``), so no
method sees a sample earlier than another.

Discretisation: the filters predict with the plant's vector field and the observer's
integrator at the same ``dt`` (Euler by default), and propagate the covariance with
``F_d = I + dt ∂f/∂x`` (EKF) or through the sigma points (UKF). Process noise is
``Q_d = q · dt · I`` (a white-noise intensity), measurement noise ``R = r · I``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import List, Optional, Sequence, Union

import torch

from .integrators import get_integrator, model_step
from .observer import ObserverSettings, Rollout
from .saturation import estimate_bounds
from .systems import Plant


@dataclass
class FilterSettings:
    """
    Tuning of the Kalman-type baselines.

    Attributes
    ----------
    dt : float, s
    q : process-noise intensity (Q_d = q dt I), per state
    r : measurement-noise variance (R = r I)
    p0 : initial covariance P0 = p0 I
        Each of q, r and p0 is a float, or a (B,) tensor giving every run of a batch its
        own (all the candidates of a tuning in one batched rollout).
    integrator : 'euler' or 'rk4' for the mean's prediction
    alpha, beta, kappa : UKF sigma-point spread, prior knowledge, secondary scaling
    divergence_bound : an estimate beyond it (or non-finite) counts as diverged
    estimate_lower, estimate_upper : saturation of the mean after every update and
        prediction (n floats each, or [] for none), as the observers'

    """

    dt: float
    q: Union[float, torch.Tensor] = 1e-3
    r: Union[float, torch.Tensor] = 1e-2
    p0: Union[float, torch.Tensor] = 1.0
    integrator: str = "euler"
    alpha: float = 1.0
    beta: float = 2.0
    kappa: float = 0.0
    divergence_bound: float = 1e6
    estimate_lower: List[float] = field(default_factory=list)
    estimate_upper: List[float] = field(default_factory=list)


class KalmanFilter:
    """
    Shared prediction and bookkeeping of the Kalman-type filters (EKF, UKF, Riccati).

    Their state is an estimate and its covariance; each measurement is used by
    :meth:`filter_step`, in a batched :meth:`rollout` and online alike.
    """

    def __init__(self, plant: Plant, settings: FilterSettings) -> None:
        if plant.m < 1:
            raise ValueError("a filter needs at least one output")
        self.plant = plant
        self.settings = settings
        get_integrator(settings.integrator)  # an unknown name fails here, not at a step
        self.bounds = estimate_bounds(settings, plant.n, plant.state_names)

    def _predict_mean(self, x: torch.Tensor, u: Optional[torch.Tensor]) -> torch.Tensor:
        u_arg = u if self.plant.p else None
        return self.plant.constrain(
            model_step(self.plant, self.settings.integrator, x, u_arg, self.settings.dt))

    def _eye(self, n: int, like: torch.Tensor) -> torch.Tensor:
        return torch.eye(n, dtype=like.dtype, device=like.device)

    def _scaled_eye(self, value, n: int, like: torch.Tensor) -> torch.Tensor:
        """``value · I``: (n, n) for a float, (B, n, n) for a (B,) tensor (one per run)."""
        eye = self._eye(n, like)
        if isinstance(value, torch.Tensor):
            return value.to(like)[:, None, None] * eye
        return value * eye

    def rollout(self, t: torch.Tensor, u: torch.Tensor, y: torch.Tensor, xhat0: torch.Tensor,
                truncate_every: int = 0) -> Rollout:
        """
        Filter recorded measurements.

        Parameters
        ----------
        t : (N,) s
            Sample times.
        u : (N, p) or (B, N, p)
            Inputs.
        y : (B, N, m)
            Measurements.
        xhat0 : (B, n)
            Initial estimates.
        truncate_every : int
            Detach the mean and the covariance every so many steps (truncated
            back-propagation through time, for learned filters); 0 keeps the whole graph.

        Returns
        -------
        Rollout with ``xhat`` (B, N, n), the one-step predictions (``xhat[:, 0] = xhat0``),
        ``correction`` (B, N-1, n), the measurement updates, ``innovation_cov``
        (B, N-1, m, m), each update's innovation covariance ``S_k``, and ``filtered``
        (B, N-1, n), the updated estimates ``x̂(k | k)``.

        """
        b, n_steps = y.shape[0], y.shape[1]
        n = self.plant.n
        u_b = u.to(xhat0)
        u_b = u_b.unsqueeze(0).expand(b, -1, -1) if u_b.dim() == 2 else u_b
        x = xhat0.clone()
        cov = self.initial_covariance(x)
        xs: List[torch.Tensor] = [x]
        corrections: List[torch.Tensor] = []
        innovation_covs: List[torch.Tensor] = []
        filtered: List[torch.Tensor] = []
        dead = torch.zeros(b, dtype=torch.bool, device=x.device)
        for k in range(n_steps - 1):
            if truncate_every and k and k % truncate_every == 0:
                x, cov = x.detach(), cov.detach()
            x_post, x_next, cov, s = self.filter_step(x, cov, y[:, k], u_b[:, k])
            innovation_covs.append(s)
            corrections.append(x_post - x)
            filtered.append(x_post)
            x = x_next
            # A filter that blew up stays blown up (reported as diverged), not NaN-poisoned.
            dead = (dead | ~torch.isfinite(x).all(-1)
                    | (x.abs() > self.settings.divergence_bound).any(-1))
            if dead.any():
                x = torch.where(dead[:, None], torch.full_like(x, float("inf")), x)
                cov = torch.where(dead[:, None, None], self._eye(n, x).expand(b, n, n), cov)
            xs.append(x)
        m = self.plant.m
        empty = x.new_zeros((b, 0, n))
        return Rollout(xhat=torch.stack(xs, dim=1),
                       correction=torch.stack(corrections, dim=1) if corrections else empty,
                       innovation_cov=torch.stack(innovation_covs, dim=1) if innovation_covs
                       else x.new_zeros((b, 0, m, m)),
                       filtered=torch.stack(filtered, dim=1) if filtered else empty)

    def freeze(self) -> None:
        """Make the filter ready to run online: nothing it learned tracks gradients."""

    def filter_step(self, x: torch.Tensor, cov: torch.Tensor, y: torch.Tensor,
                    u: Optional[torch.Tensor]):
        """
        Use one measurement: update with ``y`` (B, m), then predict over one ``dt``.

        ``x`` (B, n) is ``x̂(k|k-1)`` and ``cov`` (B, n, n) its covariance; ``u`` (B, p) the
        input in force over the step. Returns ``(x̂(k|k), x̂(k+1|k), P(k+1|k), S_k)``, both
        estimates saturated (the sigma points stay unclipped). The rollout and the online
        observer (:mod:`.online`) both step through here.
        """
        x_post, cov, s = self.update(x, cov, y)
        x_post = self.bounds.apply(x_post)
        x_next, cov = self.predict(x_post, cov, u)
        return x_post, self.bounds.apply(x_next), cov, s

    def open_loop(self, x: torch.Tensor, u: Optional[torch.Tensor]) -> torch.Tensor:
        """One step of the model's mean without a measurement, saturated, ``(B, n)``."""
        u_b = None
        if self.plant.p:
            u_b = u.to(x).expand(x.shape[0], self.plant.p) if u.ndim == 1 else u.to(x)
        return self.bounds.apply(self._predict_mean(x, u_b))

    def initial_covariance(self, x: torch.Tensor) -> torch.Tensor:
        """``P0`` for every run, ``(B, n, n)``."""
        b, n = x.shape
        return self._scaled_eye(self.settings.p0, n, x).expand(b, n, n).clone()

    def process_noise(self, x: torch.Tensor) -> torch.Tensor:
        """``Q_d = q dt I``, ``(n, n)`` or ``(B, n, n)``."""
        return self._scaled_eye(self.settings.q, self.plant.n, x) * self.settings.dt

    def measurement_noise(self, x: torch.Tensor) -> torch.Tensor:
        """``R = r I``, ``(m, m)`` or ``(B, m, m)``."""
        return self._scaled_eye(self.settings.r, self.plant.m, x)

    #: Whether :meth:`extra_correction` adds anything (the UKF then needs ``∂h/∂x``).
    corrects = False

    def extra_correction(self, innovation: torch.Tensor, h: torch.Tensor
                         ) -> Optional[torch.Tensor]:
        """
        Return a correction added to the Kalman update, ``(B, n)``; none in the baselines.

        ``innovation`` (B, m) is the update's, ``h`` (B, m, n) the output Jacobian at the
        prediction.
        """
        return None

    def update(self, x, cov, y):  # pragma: no cover - abstract
        raise NotImplementedError

    def predict(self, x, cov, u):  # pragma: no cover - abstract
        raise NotImplementedError


def _symmetrise(cov: torch.Tensor) -> torch.Tensor:
    return 0.5 * (cov + cov.transpose(-1, -2))


class ExtendedKalmanFilter(KalmanFilter):
    """Discrete EKF on the plant: Jacobians ``∂f/∂x`` and ``∂h/∂x`` from the plant definition."""

    def update(self, x: torch.Tensor, cov: torch.Tensor, y: torch.Tensor):
        """Measurement update: ``(x⁺, P⁺, S)`` from ``(x⁻, P⁻)`` and ``y`` (B, m)."""
        h = self.plant.output_jacobian(x)  # (B, m, n)
        r = self.measurement_noise(x)
        s = h @ cov @ h.transpose(-1, -2) + r
        gain = torch.linalg.solve(s, h @ cov).transpose(-1, -2)  # P Hᵀ S⁻¹ (S symmetric)
        innovation = y - self.plant.output(x)
        step = (gain @ innovation[..., None])[..., 0]
        extra = self.extra_correction(innovation, h)
        x_post = self.plant.constrain(x + step if extra is None else x + step + extra)
        ikh = self._eye(self.plant.n, x) - gain @ h
        # Joseph form: stays symmetric positive definite in floating point.
        cov_post = ikh @ cov @ ikh.transpose(-1, -2) + gain @ r @ gain.transpose(-1, -2)
        return x_post, _symmetrise(cov_post), s

    def predict(self, x: torch.Tensor, cov: torch.Tensor, u: torch.Tensor):
        """Time update over one ``dt``."""
        dt = self.settings.dt
        f_d = self._eye(self.plant.n, x) + dt * self.plant.state_jacobian(x)
        return self._predict_mean(x, u), _symmetrise(f_d @ cov @ f_d.transpose(-1, -2)
                                                     + self.process_noise(x))


class UnscentedKalmanFilter(KalmanFilter):
    """UKF with scaled sigma points (Van der Merwe), additive noise, no Jacobians."""

    def __init__(self, plant: Plant, settings: FilterSettings) -> None:
        super().__init__(plant, settings)
        n = plant.n
        a, k = settings.alpha, settings.kappa
        lam = a * a * (n + k) - n
        if n + lam <= 0:
            raise ValueError(f"UKF: alpha^2 (n + kappa) must be positive (alpha={a}, kappa={k})")
        self.scale = math.sqrt(n + lam)
        wm = [lam / (n + lam)] + [1.0 / (2 * (n + lam))] * (2 * n)
        wc = [wm[0] + 1 - a * a + settings.beta] + wm[1:]
        self.wm = torch.tensor(wm, dtype=torch.float64)
        self.wc = torch.tensor(wc, dtype=torch.float64)

    def _sigma_points(self, x: torch.Tensor, cov: torch.Tensor) -> torch.Tensor:
        """(B, 2n+1, n) points ``x, x ± scale · columns of chol(P)``."""
        n = self.plant.n
        eye = self._eye(n, x)
        # A blown-up run's covariance (non-finite or absurd) would make the factorisation
        # fail for the whole batch: such rows get the identity (their estimate is already
        # flagged as diverged by the rollout).
        sane = torch.isfinite(cov).all(-1).all(-1) & (cov.abs().amax((-1, -2)) < 1e150)
        if not sane.all():
            cov = torch.where(sane[:, None, None], cov, eye.expand_as(cov))
        jitter = 1e-12 * eye
        root, info = torch.linalg.cholesky_ex(cov + jitter)
        if (info > 0).any():  # not positive definite: repair by clipping the eigenvalues
            try:
                vals, vecs = torch.linalg.eigh(_symmetrise(cov))
                fixed = vecs @ torch.diag_embed(vals.clamp(min=1e-12)) @ vecs.transpose(-1, -2)
                root = torch.linalg.cholesky(fixed + jitter)
            except RuntimeError:  # eigh did not converge (ill-conditioned): keep the diagonal
                root = torch.diag_embed(torch.diagonal(cov, dim1=-2, dim2=-1).abs()
                                        .clamp(min=1e-12).sqrt())
        cols = self.scale * root.transpose(-1, -2)  # rows are the columns of chol(P)
        return torch.cat([x[:, None], x[:, None] + cols, x[:, None] - cols], dim=1)

    def _moments(self, points: torch.Tensor):
        wm, wc = self.wm.to(points), self.wc.to(points)
        mean = (wm[None, :, None] * points).sum(1)
        dev = points - mean[:, None]
        return mean, dev, wc

    def update(self, x: torch.Tensor, cov: torch.Tensor, y: torch.Tensor):
        """Measurement update through the sigma points: ``(x⁺, P⁺, S)``."""
        b, n = x.shape
        pts = self._sigma_points(x, cov)
        ys = self.plant.output(pts.reshape(-1, n)).reshape(b, 2 * n + 1, -1)
        y_mean, y_dev, wc = self._moments(ys)
        x_dev = pts - (self.wm.to(pts)[None, :, None] * pts).sum(1)[:, None]
        s = torch.einsum("k,bki,bkj->bij", wc, y_dev, y_dev) + self.measurement_noise(x)
        pxy = torch.einsum("k,bki,bkj->bij", wc, x_dev, y_dev)
        gain = torch.linalg.solve(s, pxy.transpose(-1, -2)).transpose(-1, -2)
        innovation = y - y_mean
        step = (gain @ innovation[..., None])[..., 0]
        if self.corrects:
            extra = self.extra_correction(innovation, self.plant.output_jacobian(x))
            step = step if extra is None else step + extra
        x_post = self.plant.constrain(x + step)
        cov_post = cov - gain @ s @ gain.transpose(-1, -2)
        return x_post, _symmetrise(cov_post), s

    def predict(self, x: torch.Tensor, cov: torch.Tensor, u: torch.Tensor):
        """Time update: propagate the sigma points through one step of the model."""
        b, n = x.shape
        pts = self._sigma_points(x, cov)
        u_rep = u.repeat_interleave(2 * n + 1, dim=0) if self.plant.p else None
        moved = self._predict_mean(pts.reshape(-1, n), u_rep).reshape(b, 2 * n + 1, n)
        mean, dev, wc = self._moments(moved)
        return mean, _symmetrise(torch.einsum("k,bki,bkj->bij", wc, dev, dev)
                                 + self.process_noise(x))


def high_gain_vector(n: int, theta: float) -> List[float]:
    """
    Gain ``[θ c1, θ² c2, ..., θⁿ cn]`` with ``cᵢ`` the coefficients of ``(s + 1)ⁿ``.

    For a chain of integrators measured at its first state this places every eigenvalue
    of ``A - L C`` at ``-θ``: the classical high-gain observer, one tuning knob ``θ``.
    """
    return [theta ** i * math.comb(n, i) for i in range(1, n + 1)]


def derivative_chain(plant: Plant, measured_index: int, samples: int = 64) -> List[int]:
    """
    States in the order the measurement's derivatives reach them (``y -> y' -> ...``).

    From the measured state, the next one is the not yet chosen state on which its
    derivative depends most (mean ``|∂f_i/∂x_j|`` over points of the plant's IC box), as
    in ``x2 -> x1 -> x3`` for the Rössler system measured at ``x2``.
    """
    lo, hi = (torch.tensor(v, dtype=torch.float64) for v in plant.x0_range)
    gen = torch.Generator().manual_seed(0)
    pts = lo + (hi - lo) * torch.rand(samples, plant.n, generator=gen, dtype=torch.float64)
    influence = plant.state_jacobian(pts).abs().mean(0)  # (n, n): row i, column j
    chain = [measured_index]
    while len(chain) < plant.n:
        row = influence[chain[-1]].clone()
        row[chain] = -1.0
        chain.append(int(torch.argmax(row)))
    return chain


def high_gain_chain(plant: Plant, measured_index: Optional[int] = None) -> List[int]:
    """
    Return the :func:`derivative_chain` from the measured state of a single-output plant.

    ``measured_index`` defaults to the state the linear output reads most (the first
    state for a nonlinear output). The high-gain baseline and the gain network's
    'high_gain' structure both place their gains along it.
    """
    if plant.m != 1:
        raise ValueError(f"the high-gain structure needs one output; '{plant.name}' has {plant.m}")
    if measured_index is None:
        c = plant.output_matrix(torch.zeros(1, plant.n, dtype=torch.float64))
        measured_index = int(torch.argmax(c[0].abs())) if c is not None else 0
    return derivative_chain(plant, measured_index)


def high_gain_settings(plant: Plant, theta: float, dt: float, integrator: str = "euler",
                       measured_index: Optional[int] = None,
                       estimate_lower: Sequence[float] = (),
                       estimate_upper: Sequence[float] = ()) -> ObserverSettings:
    """
    Return a constant-gain observer with the high-gain structure, for a single-output plant.

    The gain ``θᵢ cᵢ`` (see :func:`high_gain_vector`) goes to the i-th state of the
    :func:`high_gain_chain`; the estimate is saturated to ``[estimate_lower,
    estimate_upper]`` (none by default).
    """
    gains = [0.0] * plant.n
    for position, value in zip(high_gain_chain(plant, measured_index),
                               high_gain_vector(plant.n, theta)):
        gains[position] = value
    return ObserverSettings(dt=dt, mode="constant", integrator=integrator, k0=0.0, alpha=0.0,
                            constant_gain=gains, estimate_lower=list(estimate_lower),
                            estimate_upper=list(estimate_upper))
