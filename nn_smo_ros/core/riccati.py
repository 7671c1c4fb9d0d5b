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
A gain with memory: the learned Riccati gain, with the paper's adaptive SMC term (issue 17).

The memoryless gain :math:`L_k = N([t, u, y, \hat y, \hat x])` cannot tell "just
started" from "converged with the same innovation". A covariance does: it is propagated
with the model's Jacobian, so the gain starts high and decays as a Kalman gain does. The
step is split into an update with :math:`y_k` and a prediction, so the estimate at a
measurement's stamp, :math:`\hat x(k|k)`, has used that measurement:

.. math::

    s_k = y_k - h(\hat x_k^-), \qquad S_k = H P_k^- H^\top + R, \qquad
    K_k = P_k^- H^\top S_k^{-1} \quad (L_k = K_k / dt \text{ as a rate}),

    \hat x_k^+ = \hat x_k^- + K_k s_k + dt\,\nu_k, \qquad
    \nu_k = (k_0 + \alpha \lVert s_k \rVert^2)\, H^\top \tanh(s_k / \phi),

    P_k^+ = (I - K_k H) P_k^- (I - K_k H)^\top + K_k R K_k^\top,

    \hat x_{k+1}^- = \Phi_{dt}(\hat x_k^+), \qquad
    P_{k+1}^- = F_k P_k^+ F_k^\top + Q\,dt, \qquad F_k = I + dt\,\partial f/\partial x,

with :math:`H = \partial h / \partial x` at :math:`\hat x_k^-` and :math:`\nu_k` the
paper's SMC term (:func:`.observer.adaptive_smc_term`). The learned parts,
:class:`RiccatiGain`, are constants: diagonal :math:`Q`, :math:`R` and :math:`P_0`, and
the SMC's :math:`k_0` and boundary layer :math:`\phi`, and optionally factors on the
plant's coefficients (the model calibrated from the plant's own logs). They are trained
like the gain network, from measurements alone (:mod:`.training`), so nothing of the
plant's state enters. With :math:`k_0 = 0`, isotropic constants and the datasheet's
coefficients this is the EKF baseline exactly (the UKF, for the unscented recursion).

The same constants can drive a sigma-point recursion instead (``recursion='unscented'``,
:class:`UnscentedRiccatiObserver`): :math:`P H^\top` and :math:`H P H^\top` become the
sigma points' cross- and output covariances, and :math:`F P F^\top` their spread after
one step of the model, as in the UKF baseline. A Jacobian follows a cubic or a product
of states only to first order, sigma points to second; the SMC term keeps :math:`H`,
the direction in which the output sees the state.
"""
from __future__ import annotations

import math
from typing import Dict, Mapping, Optional, Union

import torch

from .baselines import ExtendedKalmanFilter, FilterSettings, UnscentedKalmanFilter
from .choices import RECURSIONS
from .observer import adaptive_smc_term
from .systems import Plant


def _log_vector(value: float, size: int, name: str) -> torch.nn.Parameter:
    if not value > 0 or not math.isfinite(value):
        raise ValueError(f"Riccati gain: {name} must be a positive finite number, got {value}")
    return torch.nn.Parameter(torch.full((size,), math.log(value), dtype=torch.float64))


class RiccatiGain(torch.nn.Module):
    """
    The learned constants of the Riccati gain, kept as logarithms (always positive).

    Parameters
    ----------
    n, m : int
        State and output dimensions.
    q : float
        Initial process-noise intensity of every state (``Q = diag(q) dt``), state²/s.
    r : float
        Initial measurement-noise variance of every output (``R = diag(r)``), output².
    p0 : float
        Initial covariance of every state (``P0 = diag(p0)``), state².
    k0 : float
        Initial SMC gain, 1/s; 0 switches the SMC term off (and it is not learned).
    boundary_layer : float
        Initial ``phi`` of ``tanh(s / phi)``, output units.
    alpha : float
        The adaptive part of the SMC gain, ``k0 + alpha ||s||²`` (kept fixed).
    coefficients : mapping name -> nominal value, optional
        Plant coefficients to calibrate from the measurements (each learned as a factor on
        its nominal value, starting at 1): the model is then the plant's logs', not its
        datasheet's. Leave out the constants of nature.
    recursion : str
        One of :data:`RECURSIONS`: the covariance through the Jacobian or sigma points.

    """

    #: The recursion is the model file's metadata, not its code: files written before it
    #: existed export the same TorchScript and still load (as the Jacobian's).
    __jit_ignored_attributes__ = ["recursion"]

    def __init__(self, n: int, m: int, q: float = 1e-3, r: float = 1e-2, p0: float = 1.0,
                 k0: float = 0.0, boundary_layer: float = 1.0, alpha: float = 0.0,
                 coefficients: Optional[Mapping[str, float]] = None,
                 recursion: str = "jacobian") -> None:
        super().__init__()
        if recursion not in RECURSIONS:
            raise ValueError(f"Riccati gain: recursion '{recursion}', expected one of "
                             f"{list(RECURSIONS)}")
        self.recursion = recursion
        self.coefficient_names = tuple(sorted(coefficients or {}))
        nominal = [float((coefficients or {})[k]) for k in self.coefficient_names]
        self.register_buffer("nominal_coefficients", torch.tensor(nominal, dtype=torch.float64))
        self.log_coefficient_scale = torch.nn.Parameter(
            torch.zeros(len(nominal), dtype=torch.float64))
        self.n, self.m = n, m
        self.log_q = _log_vector(q, n, "q")
        self.log_r = _log_vector(r, m, "r")
        self.log_p0 = _log_vector(p0, n, "p0")
        self.smc = k0 > 0
        self.alpha = float(alpha)
        if self.smc:
            self.log_k0 = _log_vector(k0, 1, "k0")
            self.log_boundary_layer = _log_vector(boundary_layer, 1, "boundary_layer")

    def forward(self) -> torch.Tensor:
        """
        Return every learned logarithm, ``[log q (n), log r (m), log p0 (n)]``.

        The observer reads the constants through the methods below; ``forward`` is what
        TorchScript compiles, so that the model file (:mod:`.model_file`) holds this
        module's parameters under the code its exporter writes.
        """
        return torch.cat([self.log_q, self.log_r, self.log_p0])

    def q(self) -> torch.Tensor:
        """Return the process-noise intensities ``(n,)``."""
        return self.log_q.exp()

    def r(self) -> torch.Tensor:
        """Return the measurement-noise variances ``(m,)``."""
        return self.log_r.exp()

    def p0(self) -> torch.Tensor:
        """Return the initial variances ``(n,)``."""
        return self.log_p0.exp()

    def k0(self) -> Optional[torch.Tensor]:
        """Return the SMC gain (0-d), or None when the SMC term is off."""
        return self.log_k0.exp()[0] if self.smc else None

    def boundary_layer(self) -> Optional[torch.Tensor]:
        """Return the SMC boundary layer (0-d), or None when the SMC term is off."""
        return self.log_boundary_layer.exp()[0] if self.smc else None

    def coefficients(self) -> Dict[str, torch.Tensor]:
        """Return the calibrated plant coefficients, name -> 0-d tensor (empty if none)."""
        values = self.nominal_coefficients * self.log_coefficient_scale.exp()
        return dict(zip(self.coefficient_names, values.unbind(0)))

    def spec(self) -> Dict[str, object]:
        """Return the module's shape: what its file's code depends on, and its recursion."""
        return {"smc": self.smc, "alpha": self.alpha, "recursion": self.recursion,
                "coefficients": dict(zip(self.coefficient_names,
                                         self.nominal_coefficients.tolist()))}

    def values(self) -> Dict[str, object]:
        """Return the learned constants as plain floats (for records and metadata)."""
        with torch.no_grad():
            out: Dict[str, object] = {"q": self.q().tolist(), "r": self.r().tolist(),
                                      "p0": self.p0().tolist(), "smc": self.smc,
                                      "recursion": self.recursion}
            if self.smc:
                out.update(k0=float(self.k0()), boundary_layer=float(self.boundary_layer()),
                           alpha=self.alpha)
            if self.coefficient_names:
                out["coefficients"] = {k: float(v) for k, v in self.coefficients().items()}
        return out


class _LearnedConstants:
    """
    The learned parts of a Riccati observer, whichever recursion carries the covariance.

    Mixed into a Kalman filter of :mod:`.baselines`: its ``P0``, ``Q`` and ``R`` become the
    gain's, its model the gain's calibrated one, and the paper's SMC term is added to
    each update.
    """

    def __init__(self, plant: Plant, settings: FilterSettings, gain_network: RiccatiGain
                 ) -> None:
        super().__init__(plant, settings)
        if (gain_network.n, gain_network.m) != (plant.n, plant.m):
            raise ValueError(f"Riccati gain is for n={gain_network.n}, m={gain_network.m}; "
                             f"plant '{plant.name}' has n={plant.n}, m={plant.m}")
        self.gain_network = gain_network
        self.nominal_plant = plant
        self.corrects = gain_network.smc
        self._calibrate()

    def _calibrate(self) -> None:
        """Point the model at the gain's current coefficients (after every training step)."""
        coefficients = self.gain_network.coefficients()
        if coefficients:
            self.plant = self.nominal_plant.with_coefficients(coefficients)

    def freeze(self) -> None:
        """Stop the gain's gradients, and point the model at its coefficients as constants."""
        self.gain_network.requires_grad_(False)
        self._calibrate()

    def rollout(self, t, u, y, xhat0, truncate_every: int = 0):
        """
        Filter recorded measurements, as :meth:`.KalmanFilter.rollout`.

        The model is pointed at the gain's coefficients here, once per rollout: the
        k-ahead predictions of the same loss (``open_loop``) then share that model and
        its graph, instead of rebuilding it at every predicted step.
        """
        self._calibrate()
        return super().rollout(t, u, y, xhat0, truncate_every)

    def initial_covariance(self, x: torch.Tensor) -> torch.Tensor:
        """``P0 = diag(p0)`` for every run, ``(B, n, n)``."""
        p0 = torch.diag_embed(self.gain_network.p0().to(x))
        return p0.expand(x.shape[0], -1, -1).clone()

    def process_noise(self, x: torch.Tensor) -> torch.Tensor:
        """``Q_d = diag(q) dt``, ``(n, n)``."""
        return torch.diag_embed(self.gain_network.q().to(x)) * self.settings.dt

    def measurement_noise(self, x: torch.Tensor) -> torch.Tensor:
        """``R = diag(r)``, ``(m, m)``."""
        return torch.diag_embed(self.gain_network.r().to(x))

    def extra_correction(self, innovation: torch.Tensor, h: torch.Tensor
                         ) -> Optional[torch.Tensor]:
        """Return ``dt ν_k``, the paper's adaptive SMC term over one step, or None when off."""
        gain = self.gain_network
        if not gain.smc:
            return None
        return self.settings.dt * adaptive_smc_term(innovation, h, gain.k0(), gain.alpha,
                                                    gain.boundary_layer())


class RiccatiObserver(_LearnedConstants, ExtendedKalmanFilter):
    """
    The observer with the learned Riccati gain: update with ``y_k``, then predict.

    ``rollout`` returns the predictions ``x̂(k | k-1)`` as ``xhat`` (the information set
    of every other method) and the updates ``x̂(k | k)`` as ``filtered``.

    Parameters
    ----------
    plant : Plant
    settings : FilterSettings
        Its ``dt``, integrator, divergence bound and saturation box; its q, r and p0 are
        not used (the gain's are).
    gain_network : RiccatiGain
        The learned constants (the name the trainer looks for).

    """


class UnscentedRiccatiObserver(_LearnedConstants, UnscentedKalmanFilter):
    """
    The learned Riccati gain on the sigma-point recursion (``recursion='unscented'``).

    As :class:`RiccatiObserver`, with the covariance carried by the UKF's sigma points
    (``settings.alpha``, ``beta``, ``kappa``) instead of the Jacobian.
    """


RiccatiObservers = Union[RiccatiObserver, UnscentedRiccatiObserver]


def riccati_observer(plant: Plant, settings: FilterSettings, gain_network: RiccatiGain
                     ) -> RiccatiObservers:
    """Return the observer of ``gain_network``'s recursion on ``plant``."""
    cls = UnscentedRiccatiObserver if gain_network.recursion == "unscented" \
        else RiccatiObserver
    return cls(plant, settings, gain_network)
