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
Plant definitions: the paper's seven benchmark systems, a registry, plugin loading.

A plant is the model ``x' = f(x) + B u``, ``y = h(x)`` that the simulator integrates,
the observer copies, the trainer differentiates through and the baselines linearise.
It is defined once here (or in a user's module) and nothing else in the package
needs to know which plant it is.

All functions take batched torch tensors: ``x`` has shape ``(batch, n)``, ``u`` shape
``(batch, p)`` or ``(p,)``; they work in float32 and float64 and are differentiable.

A plant's ``drift`` may also take an array namespace ``ops`` (:data:`TORCH_OPS`, the
default, :data:`NUMPY_OPS` or :data:`MATH_OPS`): the same equations then run on NumPy
arrays, or on the plain floats of one state, for the observer's per-tick fast path
(:mod:`nn_smo_ros.core.fast_path`), so that each plant is still written down once. A
plugin plant whose ``drift(x)`` takes no ``ops`` works too; the
fast path then calls it through torch.
"""
from __future__ import annotations

import copy
import importlib
import math
from typing import ClassVar, Dict, Mapping, Optional, Sequence, Tuple, Type

import numpy as np
import torch


class ArrayOps:
    """
    The few array operations the plant equations use, for one array library.

    ``unbind(x)`` splits ``(batch, n)`` into ``n`` columns ``(batch,)``; ``stack(cols)`` joins
    them back; the rest are elementwise.
    """

    def __init__(self, name, unbind, stack, sin, cos, sqrt, sign, abs, clamp_min, zeros_like):
        self.name = name
        self.unbind, self.stack = unbind, stack
        self.sin, self.cos, self.sqrt, self.sign, self.abs = sin, cos, sqrt, sign, abs
        self.clamp_min, self.zeros_like = clamp_min, zeros_like

    def __repr__(self) -> str:
        return f"ArrayOps({self.name})"


TORCH_OPS = ArrayOps("torch", unbind=lambda x: x.unbind(-1),
                     stack=lambda cols: torch.stack(cols, dim=-1),
                     sin=torch.sin, cos=torch.cos, sqrt=torch.sqrt, sign=torch.sign,
                     abs=torch.abs, clamp_min=torch.clamp_min, zeros_like=torch.zeros_like)
NUMPY_OPS = ArrayOps("numpy", unbind=lambda x: tuple(x[..., i] for i in range(x.shape[-1])),
                     # np.array(...).T: a third of np.stack's cost on one-sample batches
                     stack=lambda cols: np.array(cols).T,
                     sin=np.sin, cos=np.cos, sqrt=np.sqrt, sign=np.sign, abs=np.abs,
                     clamp_min=np.maximum, zeros_like=np.zeros_like)
#: Plain Python floats: ``x`` is a sequence of ``n`` floats, one state (the one-plant fast path).
MATH_OPS = ArrayOps("math", unbind=tuple, stack=tuple, sin=math.sin, cos=math.cos,
                    sqrt=math.sqrt, sign=lambda v: (v > 0) - (v < 0), abs=abs,
                    clamp_min=max, zeros_like=lambda v: 0.0)


class PlantError(ValueError):
    """A plant name, plugin path or plant definition that cannot be used."""


def _rows(rows) -> torch.Tensor:
    """Stack a closed-form Jacobian given as rows of (B,) tensors into ``(B, n, n)``."""
    return torch.stack([torch.stack(row, dim=-1) for row in rows], dim=-2)


def _sqrt_slope(d: torch.Tensor) -> torch.Tensor:
    """``d/dd sqrt(max(|d|, 1e-12))`` up to the sign: ``1/(2 sqrt|d|)``, 0 inside the clamp."""
    mag = d.abs()
    return torch.where(mag > 1e-12, 0.5 / torch.sqrt(mag.clamp_min(1e-12)),
                       torch.zeros_like(d))


def _signed_sqrt(d, ops: ArrayOps = TORCH_OPS):
    """
    ``sign(d) sqrt(|d|)`` with a finite (zero) gradient at ``d = 0``.

    The exact derivative is infinite at 0; autograd would turn it into NaN when
    two tank levels meet, so the magnitude is clamped away from zero first.
    """
    return ops.sign(d) * ops.sqrt(ops.clamp_min(ops.abs(d), 1e-12))


class Plant:
    """
    Base class of a plant ``x' = f(x) + B u``, ``y = h(x)``.

    Subclasses set the class attributes and implement :meth:`drift` and, unless
    :attr:`output_matrix` makes the output linear, :meth:`output`.

    Attributes
    ----------
    name : str
        Registry name.
    state_names, output_names, input_names : tuple of str
        Component names, of lengths ``n``, ``m`` and ``p`` (``p`` may be 0).
    default_params : dict
        Numeric parameters and their default values; :attr:`params` holds the ones in use.
    x0, xhat0 : tuple of float
        Default initial plant and observer states (the paper's training conditions).
    x0_range, xhat0_range : (low, high) tuples of length-n tuples
        Box from which initial conditions are sampled for training and testing.
    state_lower, state_upper : tuple of float or None
        Hard state constraints (``x >= 0`` for tank levels), applied after each step.
    state_range : (low, high) tuples of length n, or None
        A box that holds every state the plant reaches from its initial-condition boxes
        (its orbits, transients included): the observer's default saturation box
        (``observer.estimate_saturation``). None where no such box is known (Rössler
        passes x3 = 111 on its way to the attractor).

    """

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    state_names: Tuple[str, ...] = ()
    output_names: Tuple[str, ...] = ()
    input_names: Tuple[str, ...] = ()
    default_params: ClassVar[Dict[str, float]] = {}
    #: Coefficients that are constants of nature (gravity): never calibrated from logs.
    constants_of_nature: ClassVar[Tuple[str, ...]] = ()
    #: Exact symmetries of the output map: directions in log-coefficient space (name ->
    #: weight) along which the coefficients, with the unmeasured states rescaled, give the
    #: same outputs for all time (``test_systems`` checks each). Measurements cannot tell
    #: where along one the plant is, so a calibration is projected off them
    #: (:meth:`off_output_symmetries`).
    output_symmetries: ClassVar[Tuple[Dict[str, float], ...]] = ()
    x0: Tuple[float, ...] = ()
    xhat0: Tuple[float, ...] = ()
    x0_range: Tuple[Tuple[float, ...], Tuple[float, ...]] = ((), ())
    xhat0_range: Tuple[Tuple[float, ...], Tuple[float, ...]] = ((), ())
    state_lower: Optional[Tuple[float, ...]] = None
    state_upper: Optional[Tuple[float, ...]] = None
    state_range: Optional[Tuple[Tuple[float, ...], Tuple[float, ...]]] = None
    #: Output variants selectable with the ``output`` option: name -> rows of C.
    output_variants: ClassVar[Dict[str, Sequence[Sequence[float]]]] = {}
    default_output: ClassVar[str] = ""

    def __init__(self, output: str = "", **params: float) -> None:
        unknown = sorted(set(params) - set(self.default_params))
        if unknown:
            raise PlantError(
                f"plant '{self.name}' has no parameter(s) {unknown}; "
                f"its parameters are {sorted(self.default_params) or 'none'}")
        self.params: Dict[str, float] = {**self.default_params,
                                         **{k: float(v) for k, v in params.items()}}
        self.output_variant = output or self.default_output
        self._output_matrix: Optional[torch.Tensor] = None
        if self.output_variants:
            if self.output_variant not in self.output_variants:
                raise PlantError(
                    f"plant '{self.name}' has no output '{output}'; "
                    f"choose one of {sorted(self.output_variants)}")
            self._output_matrix = torch.tensor(
                self.output_variants[self.output_variant], dtype=torch.float64)
            self.output_names = (self.output_variant.replace(" ", ""),) \
                if self._output_matrix.shape[0] == 1 else self.output_names
        elif output:
            raise PlantError(f"plant '{self.name}' has a single output; got output='{output}'")
        self._input_matrix = torch.as_tensor(self.input_matrix_values(), dtype=torch.float64)
        self._validate()

    # ---- sizes -----------------------------------------------------------------
    @property
    def measured_states(self) -> Tuple[str, ...]:
        """Return the states the output reads directly (named like an output), for figures."""
        return tuple(n for n in self.state_names if n in self.output_names)

    @property
    def n(self) -> int:
        """State dimension."""
        return len(self.state_names)

    @property
    def m(self) -> int:
        """Output dimension."""
        return len(self.output_names)

    @property
    def p(self) -> int:
        """Input dimension (0 for an autonomous plant)."""
        return len(self.input_names)

    @property
    def identity(self) -> Dict[str, object]:
        """
        Return what identifies this plant in a model file.

        Its name, output variant and parameters.
        """
        return {"name": self.name, "output": self.output_variant, "params": dict(self.params)}

    def with_coefficients(self, params: Mapping[str, object]) -> "Plant":
        """
        Return a copy whose coefficients are ``params`` (the others kept).

        Values may be floats or 0-d tensors that require grad: a model calibrated by
        training (:mod:`.riccati`) differentiates through them. No check is run (the
        copy is not meant for a model file).
        """
        unknown = sorted(set(params) - set(self.params))
        if unknown:
            raise PlantError(f"plant '{self.name}' has no parameter(s) {unknown}; "
                             f"its parameters are {sorted(self.params) or 'none'}")
        twin = copy.copy(self)
        twin.params = {**self.params, **params}
        if self.p:
            rows = twin.input_matrix_values()
            twin._input_matrix = torch.stack([torch.stack([
                torch.as_tensor(v, dtype=torch.float64) for v in row]) for row in rows])
        return twin

    def calibratable_params(self) -> Dict[str, float]:
        """
        Return the coefficients a model can be wrong in, name -> value.

        Every ``params`` entry but the :attr:`constants_of_nature`: what a mismatch
        perturbs and a calibration from the plant's logs learns.
        """
        return {k: v for k, v in self.params.items() if k not in self.constants_of_nature}

    def off_output_symmetries(self, calibrated: Mapping[str, float]) -> Dict[str, float]:
        """
        Return ``calibrated`` (name -> value) with its moves along the output symmetries removed.

        The change from this plant's coefficients, in logarithms, is projected onto the
        complement of :attr:`output_symmetries` (restricted to the calibrated names): of
        all the coefficients that give the same outputs, the nearest to this plant's. So
        system 7's ``(a, b)`` keeps its ``a b³`` and system 2's ``k`` stays as it is.
        """
        names = list(calibrated)
        change = np.array([math.log(float(calibrated[k]) / float(self.params[k]))
                           for k in names])
        basis: list = []  # orthonormal, Gram-Schmidt over the declared directions
        for symmetry in self.output_symmetries:
            v = np.array([float(symmetry.get(k, 0.0)) for k in names])
            for b in basis:
                v = v - (v @ b) * b
            if np.linalg.norm(v) > 1e-12:
                basis.append(v / np.linalg.norm(v))
        for b in basis:
            change = change - (change @ b) * b
        return {k: float(self.params[k]) * math.exp(c) for k, c in zip(names, change)}

    # ---- model -----------------------------------------------------------------
    def drift(self, x: torch.Tensor, ops: ArrayOps = TORCH_OPS) -> torch.Tensor:
        """
        Return the autonomous part ``f(x)``, shape ``(batch, n)`` -> ``(batch, n)``.

        Written with ``ops`` (see :class:`ArrayOps`), the same code also runs on NumPy.
        """
        raise NotImplementedError

    def input_matrix_values(self) -> Sequence[Sequence[float]]:
        """Rows of ``B`` (``n x p``); override when the plant has inputs."""
        return [[] for _ in range(self.n)] if self.p == 0 else [[0.0] * self.p] * self.n

    def input_matrix(self, like: torch.Tensor) -> torch.Tensor:
        """``B`` as a tensor of the dtype and device of ``like``, shape ``(n, p)``."""
        return self._input_matrix.to(dtype=like.dtype, device=like.device)

    def vector_field(self, x: torch.Tensor, u: Optional[torch.Tensor] = None) -> torch.Tensor:
        """``f(x) + B u``; ``x`` ``(batch, n)``, ``u`` ``(batch, p)`` or ``(p,)`` or None."""
        dx = self.drift(x)
        if self.p and u is not None:
            dx = dx + u @ self.input_matrix(x).T
        return dx

    def output(self, x: torch.Tensor) -> torch.Tensor:
        """``y = h(x)``, shape ``(batch, n)`` -> ``(batch, m)``."""
        if self._output_matrix is None:
            raise NotImplementedError(f"plant '{self.name}' defines no output")
        return x @ self._output_matrix.to(dtype=x.dtype, device=x.device).T

    def output_matrix(self, like: torch.Tensor) -> Optional[torch.Tensor]:
        """``C`` ``(m, n)`` when the output is linear, else None."""
        if self._output_matrix is None:
            return None
        return self._output_matrix.to(dtype=like.dtype, device=like.device)

    def output_jacobian(self, x: torch.Tensor) -> torch.Tensor:
        """
        ``H(x) = dh/dx``, shape ``(batch, n)`` -> ``(batch, m, n)``.

        Analytic for a linear output; otherwise by ``torch.func`` (differentiable).
        """
        c = self.output_matrix(x)
        if c is not None:
            return c.expand(x.shape[0], self.m, self.n)
        jac = torch.func.vmap(torch.func.jacrev(lambda xi: self.output(xi[None])[0]))
        return jac(x)

    def state_jacobian(self, x: torch.Tensor) -> torch.Tensor:
        """
        ``F(x) = df/dx``, shape ``(batch, n)`` -> ``(batch, n, n)`` (EKF-type filters).

        A plant's own :meth:`drift_jacobian` when it has one (a tenth of the cost on
        small batches, where ``torch.func``'s per-call overhead dominates), else by
        ``torch.func``; either way differentiable.
        """
        jac = self.drift_jacobian(x)
        if jac is not None:
            return jac
        return torch.func.vmap(torch.func.jacrev(lambda xi: self.drift(xi[None])[0]))(x)

    def drift_jacobian(self, x: torch.Tensor) -> Optional[torch.Tensor]:
        """
        Return ``df/dx`` ``(batch, n, n)`` in closed form, or None to have it by autograd.

        Optional: a plug-in plant need not define it. Where defined, it must equal the
        autograd Jacobian of :meth:`drift` (``test_systems`` checks every registered one).
        """
        return None

    @property
    def has_drift_jacobian(self) -> bool:
        """Whether the plant defines :meth:`drift_jacobian` in closed form."""
        return type(self).drift_jacobian is not Plant.drift_jacobian

    def coefficients_require_grad(self) -> bool:
        """Whether any coefficient is a tensor that requires grad (a model being calibrated)."""
        return any(isinstance(v, torch.Tensor) and v.requires_grad for v in self.params.values())

    def constrain(self, x: torch.Tensor) -> torch.Tensor:
        """Apply the hard state constraints (identity when there are none)."""
        if self.state_lower is None and self.state_upper is None:
            return x
        lo = None if self.state_lower is None else torch.tensor(
            self.state_lower, dtype=x.dtype, device=x.device)
        hi = None if self.state_upper is None else torch.tensor(
            self.state_upper, dtype=x.dtype, device=x.device)
        return torch.clamp(x, min=lo, max=hi)

    # ---- checks ----------------------------------------------------------------
    def _validate(self) -> None:
        missing = [a for a in ("name", "state_names", "output_names") if not getattr(self, a)]
        if missing:
            raise PlantError(f"plant class {type(self).__name__} does not set {missing}")
        n = self.n
        for attr in ("x0", "xhat0"):
            if len(getattr(self, attr)) != n:
                raise PlantError(f"plant '{self.name}': {attr} has length "
                                 f"{len(getattr(self, attr))}, expected n = {n}")
        for attr in ("x0_range", "xhat0_range"):
            lo, hi = getattr(self, attr)
            if len(lo) != n or len(hi) != n or any(a > b for a, b in zip(lo, hi)):
                raise PlantError(f"plant '{self.name}': {attr} must be (low, high) with "
                                 f"{n} entries each and low <= high")
        if tuple(self._input_matrix.shape) != (n, self.p) and self.p:
            raise PlantError(f"plant '{self.name}': B has shape {tuple(self._input_matrix.shape)},"
                             f" expected ({n}, {self.p})")
        probe = torch.tensor([self.x0], dtype=torch.float64)
        try:
            dx, y = self.drift(probe), self.output(probe)
        except NotImplementedError as err:
            raise PlantError(
                f"plant '{self.name}' is missing drift(x) or output(x): {err}") from err
        if tuple(dx.shape) != (1, n):
            raise PlantError(f"plant '{self.name}': drift(x) returned shape {tuple(dx.shape)}, "
                             f"expected (batch, {n})")
        if tuple(y.shape) != (1, self.m):
            raise PlantError(f"plant '{self.name}': output(x) returned shape {tuple(y.shape)}, "
                             f"expected (batch, {self.m}) for outputs {self.output_names}")

    def __repr__(self) -> str:
        return f"{type(self).__name__}(output={self.output_variant!r}, params={self.params})"


# ---------------------------------------------------------------------------------
# The seven benchmark systems of the paper (Section VI), numbered as in its Table.
# ---------------------------------------------------------------------------------

class Rossler(Plant):
    """System 1: Rössler attractor ``x1'=-x2-x3, x2'=x1+a x2, x3'=b+x3(x1-c)``, ``y = x2``."""

    name = "rossler"
    description = "1: Rössler attractor, y = x2 (noisy in the paper)"
    state_names = ("x1", "x2", "x3")
    output_names = ("x2",)
    default_params = {"a": 0.2, "b": 0.2, "c": 5.7}
    output_variants = {"x2": [[0.0, 1.0, 0.0]]}
    default_output = "x2"
    x0 = (1.0, 1.0, 1.0)
    xhat0 = (0.0, 1.0, 2.0)
    x0_range = ((-5.0, -5.0, 0.0), (5.0, 5.0, 5.0))
    xhat0_range = ((-5.0, -5.0, 0.0), (5.0, 5.0, 5.0))

    def drift(self, x, ops: ArrayOps = TORCH_OPS):
        a, b, c = self.params["a"], self.params["b"], self.params["c"]
        x1, x2, x3 = ops.unbind(x)
        return ops.stack((-x2 - x3, x1 + a * x2, b + x3 * (x1 - c)))

    def drift_jacobian(self, x):
        a, c = self.params["a"], self.params["c"]
        x1, x2, x3 = x.unbind(-1)
        one, zero = torch.ones_like(x1), torch.zeros_like(x1)
        return _rows(((zero, -one, -one), (one, a * one, zero), (x3, zero, x1 - c)))


class HarmonicOscillator(Plant):
    """
    System 2: harmonic oscillator of unknown frequency ``x1'=x2, x2'=-k x3 x1, x3'=0``.

    ``k`` (1, the paper's) scales the restoring term: a real oscillator whose frequency
    state ``x3`` is read through a miscalibrated stiffness.
    """

    name = "harmonic_oscillator"
    description = "2: harmonic oscillator with unknown (constant, unmeasured) frequency x3, y = x1"
    state_names = ("x1", "x2", "x3")
    output_names = ("x1",)
    output_variants = {"x1": [[1.0, 0.0, 0.0]]}
    default_output = "x1"
    x0 = (2.0, -1.0, 3.0)
    xhat0 = (1.0, 1.0, 2.0)
    x0_range = ((-2.0, -2.0, 1.0), (2.0, 2.0, 4.0))
    xhat0_range = ((-2.0, -2.0, 1.0), (2.0, 2.0, 4.0))
    # x3 is constant; from x0_range, x1 and x2 orbit with amplitudes of at most 2.9 and
    # 4.7 for k within ±10 %. Saturation on it stays off (config/harmonic_oscillator.yaml).
    state_range = ((-3.0, -5.0, 1.0), (3.0, 5.0, 4.0))
    default_params = {"k": 1.0}
    output_symmetries = ({"k": 1.0},)  # k -> λk with x3 -> x3/λ: only k·x3 is seen

    def drift(self, x, ops: ArrayOps = TORCH_OPS):
        x1, x2, x3 = ops.unbind(x)
        return ops.stack((x2, -self.params["k"] * x3 * x1, ops.zeros_like(x3)))

    def drift_jacobian(self, x):
        k = self.params["k"]
        x1, x2, x3 = x.unbind(-1)
        one, zero = torch.ones_like(x1), torch.zeros_like(x1)
        return _rows(((zero, one, zero), (-k * x3, zero, -k * x1), (zero, zero, zero)))


class SinCosOscillator(Plant):
    """
    System 3: ``x1' = x2 + a sin x1, x2' = -b x1 + c cos x2``, ``y = x1`` or ``y = x1 + x2``.

    The paper's coefficients are ``a = b = c = 1``.
    """

    name = "sin_cos_oscillator"
    description = "3: x1'=x2+sin x1, x2'=-x1+cos x2 (Miao & Gatsis 2023), y = x1 or y = x1+x2"
    state_names = ("x1", "x2")
    output_names = ("x1",)
    output_variants = {"x1": [[1.0, 0.0]], "x1+x2": [[1.0, 1.0]]}
    default_output = "x1"
    x0 = (1.0, 1.0)
    xhat0 = (1.0, 2.0)
    x0_range = ((-1.0, -1.0), (1.0, 1.0))
    xhat0_range = ((-2.0, -2.0), (2.0, 2.0))
    state_range = ((-6.0, -6.0), (6.0, 6.0))  # the box of benchmarks/peaking.py
    default_params = {"a": 1.0, "b": 1.0, "c": 1.0}

    def drift(self, x, ops: ArrayOps = TORCH_OPS):
        a, b, c = self.params["a"], self.params["b"], self.params["c"]
        x1, x2 = ops.unbind(x)
        return ops.stack((x2 + a * ops.sin(x1), -b * x1 + c * ops.cos(x2)))

    def drift_jacobian(self, x):
        a, b, c = self.params["a"], self.params["b"], self.params["c"]
        x1, x2 = x.unbind(-1)
        one = torch.ones_like(x1)
        return _rows(((a * torch.cos(x1), one), (-b * one, -c * torch.sin(x2))))


class Sanfelice(Plant):
    """
    System 4: ``x1' = a x2 sqrt(1+x1^2), x2' = -b x1 x2^2 / sqrt(1+x1^2)`` (Sanfelice & Praly).

    The paper's coefficients are ``a = b = 1``.
    """

    name = "sanfelice"
    description = "4: Sanfelice-Praly academic system, weakly observable, y = x1+x2 or y = x1"
    state_names = ("x1", "x2")
    output_names = ("x1+x2",)
    output_variants = {"x1+x2": [[1.0, 1.0]], "x1": [[1.0, 0.0]]}
    default_output = "x1+x2"
    x0 = (1.0, 1.0)
    xhat0 = (0.0, 0.0)
    x0_range = ((-1.0, -1.0), (1.0, 1.0))
    xhat0_range = ((-2.0, -2.0), (2.0, 2.0))
    default_params = {"a": 1.0, "b": 1.0}

    def drift(self, x, ops: ArrayOps = TORCH_OPS):
        a, b = self.params["a"], self.params["b"]
        x1, x2 = ops.unbind(x)
        r = ops.sqrt(1.0 + x1 * x1)
        return ops.stack((a * x2 * r, -b * x1 * x2 * x2 / r))

    def drift_jacobian(self, x):
        a, b = self.params["a"], self.params["b"]
        x1, x2 = x.unbind(-1)
        r = torch.sqrt(1.0 + x1 * x1)
        return _rows(((a * x2 * x1 / r, a * r),
                      (-b * x2 * x2 / r ** 3, -2.0 * b * x1 * x2 / r)))


class SanfeliceModified(Sanfelice):
    """
    System 5: ``x1' = a x2 sqrt(1+x2^2), x2' = -b x1 x2^2 / sqrt(1+x2^2)``, ``y = x1``.

    System 4 with the nonlinearity moved to x2; same initial conditions, ranges and
    coefficients (the paper's: ``a = b = 1``).
    """

    name = "sanfelice_modified"
    description = "5: system 4 with the nonlinearity in x2, y = x1"
    output_names = ("x1",)
    output_variants = {"x1": [[1.0, 0.0]]}
    default_output = "x1"
    state_range = ((-6.0, -4.0), (6.0, 4.0))  # the box of benchmarks/peaking.py

    def drift(self, x, ops: ArrayOps = TORCH_OPS):
        a, b = self.params["a"], self.params["b"]
        x1, x2 = ops.unbind(x)
        r = ops.sqrt(1.0 + x2 * x2)
        return ops.stack((a * x2 * r, -b * x1 * x2 * x2 / r))

    def drift_jacobian(self, x):
        a, b = self.params["a"], self.params["b"]
        x1, x2 = x.unbind(-1)
        r2 = 1.0 + x2 * x2
        r = torch.sqrt(r2)
        return _rows(((torch.zeros_like(x1), a * (r + x2 * x2 / r)),
                      (-b * x2 * x2 / r, -b * x1 * (2.0 * x2 * r2 - x2 ** 3) / r ** 3)))


class ThreeTank(Plant):
    """
    System 6: three tanks in series, pumps into T1 and T3, outflow from T3, ``y = x2``.

    ``x1' = u1/S_T - Q12``, ``x2' = Q12 - Q23``, ``x3' = u2/S_T + Q23 - beta3 sqrt(x3)``
    with ``Q_ij = beta_i sign(x_i - x_j) sqrt(|x_i - x_j|)`` and
    ``beta_i = gamma_i S_p sqrt(2 g) / S_T``. Levels in m, pump flows in m^3/s, time in s.

    The paper gives no numbers. The defaults are those of the AMIRA DTS200 laboratory
    three-tank rig (tank section S_T = 0.0154 m^2, pipe section S_p = 5e-5 m^2, pump
    flows up to 1e-4 m^3/s, levels up to 0.62 m; outflow coefficients 0.5 between
    tanks and 0.675 at the outlet), as given in AMIRA, *DTS200 Laboratory Setup Three-Tank
    System*, Duisburg 2002, and used in Noura, Theilliol, Ponsart & Chamseddine,
    *Fault-tolerant Control Systems: Design and Practical Applications*, Springer 2009,
    ch. 2. The paper's middle tank (measured) plays the DTS200's T3 and its pump-fed
    outlet tank the DTS200's T2.
    """

    name = "three_tank"
    description = "6: three-tank system (AMIRA DTS200 parameters), inputs u1, u2, y = x2"
    state_names = ("x1", "x2", "x3")
    output_names = ("x2",)
    input_names = ("u1", "u2")
    output_variants = {"x2": [[0.0, 1.0, 0.0]]}
    default_output = "x2"
    default_params = {"S_T": 0.0154, "S_p": 5e-5, "gamma1": 0.5, "gamma2": 0.5,
                      "gamma3": 0.675, "g": 9.81}
    constants_of_nature = ("g",)
    x0 = (0.5, 0.3, 0.1)
    xhat0 = (0.3, 0.3, 0.3)
    x0_range = ((0.05, 0.05, 0.05), (0.6, 0.6, 0.6))
    xhat0_range = ((0.05, 0.05, 0.05), (0.6, 0.6, 0.6))
    state_lower = (0.0, 0.0, 0.0)

    def betas(self) -> Tuple[float, float, float]:
        """``beta_i = gamma_i S_p sqrt(2 g) / S_T`` in m^0.5/s."""
        p = self.params
        k = p["S_p"] * math.sqrt(2.0 * p["g"]) / p["S_T"]
        return p["gamma1"] * k, p["gamma2"] * k, p["gamma3"] * k

    def input_matrix_values(self) -> Sequence[Sequence[float]]:
        inv = 1.0 / self.params["S_T"]
        return [[inv, 0.0], [0.0, 0.0], [0.0, inv]]

    def drift(self, x, ops: ArrayOps = TORCH_OPS):
        b1, b2, b3 = self.betas()
        x1, x2, x3 = ops.unbind(x)
        q12 = b1 * _signed_sqrt(x1 - x2, ops)
        q23 = b2 * _signed_sqrt(x2 - x3, ops)
        q30 = b3 * ops.sqrt(ops.clamp_min(x3, 1e-12))
        return ops.stack((-q12, q12 - q23, q23 - q30))

    def drift_jacobian(self, x):
        b1, b2, b3 = self.betas()
        x1, x2, x3 = x.unbind(-1)
        # d/dd of sign(d) sqrt(max(|d|, eps)): 1 / (2 sqrt|d|), and 0 where the clamp
        # holds, as autograd gives through _signed_sqrt.
        d12, d23 = _sqrt_slope(x1 - x2), _sqrt_slope(x2 - x3)
        d30 = torch.where(x3 > 1e-12, _sqrt_slope(x3), torch.zeros_like(x3))  # max(x3, eps)
        zero = torch.zeros_like(x1)
        return _rows(((-b1 * d12, b1 * d12, zero),
                      (b1 * d12, -b1 * d12 - b2 * d23, b2 * d23),
                      (zero, b2 * d23, -b2 * d23 - b3 * d30)))


class ReverseDuffing(Plant):
    """
    System 7: reverse Duffing oscillator ``x1' = a x2^3, x2' = -b x1``, ``y = x1``.

    The paper's coefficients are ``a = b = 1``.
    """

    name = "reverse_duffing"
    description = "7: reverse Duffing oscillator (weak differential observability), y = x1"
    state_names = ("x1", "x2")
    output_names = ("x1",)
    output_variants = {"x1": [[1.0, 0.0]]}
    default_output = "x1"
    x0 = (0.5, 0.5)
    xhat0 = (-1.0, 1.0)
    x0_range = ((-1.0, -1.0), (1.0, 1.0))
    xhat0_range = ((-2.0, -2.0), (2.0, 2.0))
    state_range = ((-5.0, -4.0), (5.0, 4.0))  # the box of benchmarks/peaking.py
    default_params = {"a": 1.0, "b": 1.0}
    output_symmetries = ({"a": -3.0, "b": 1.0},)  # (a, b) -> (a/λ³, λb) with x2 -> λx2

    def drift(self, x, ops: ArrayOps = TORCH_OPS):
        a, b = self.params["a"], self.params["b"]
        x1, x2 = ops.unbind(x)
        return ops.stack((a * x2 ** 3, -b * x1))

    def drift_jacobian(self, x):
        a, b = self.params["a"], self.params["b"]
        x1, x2 = x.unbind(-1)
        return _rows(((torch.zeros_like(x1), 3.0 * a * x2 * x2),
                      (-b * torch.ones_like(x1), torch.zeros_like(x1))))


# ---------------------------------------------------------------------------------
# Registry and plugins
# ---------------------------------------------------------------------------------

PLANTS: Dict[str, Type[Plant]] = {}


def register_plant(cls: Type[Plant]) -> Type[Plant]:
    """Add a plant class to the registry under ``cls.name`` (usable as a decorator)."""
    if not (isinstance(cls, type) and issubclass(cls, Plant)) or not cls.name:
        raise PlantError(f"{cls!r} is not a Plant subclass with a name")
    PLANTS[cls.name] = cls
    return cls


for _cls in (Rossler, HarmonicOscillator, SinCosOscillator, Sanfelice, SanfeliceModified,
             ThreeTank, ReverseDuffing):
    register_plant(_cls)


def resolve_plant_class(name: str) -> Type[Plant]:
    """Find a plant class by registry name or by plugin path ``package.module:ClassName``."""
    if ":" in name:
        module_name, _, attr = name.partition(":")
        try:
            module = importlib.import_module(module_name)
        except ImportError as err:
            raise PlantError(f"cannot import plugin plant module '{module_name}' "
                             f"(from '{name}'): {err}") from err
        cls = getattr(module, attr, None)
        if cls is None:
            raise PlantError(f"module '{module_name}' has no attribute '{attr}'")
        if not (isinstance(cls, type) and issubclass(cls, Plant)):
            raise PlantError(f"plugin '{name}' is not a subclass of nn_smo_ros.core.Plant")
        return cls
    try:
        return PLANTS[name]
    except KeyError:
        raise PlantError(f"unknown plant '{name}'; registered plants are {sorted(PLANTS)}, "
                         "or give a plugin as 'package.module:ClassName'") from None


def make_plant(name: str, output: str = "", params: Optional[Mapping[str, float]] = None) -> Plant:
    """Build a plant by name (or plugin path) with an output variant and parameter overrides."""
    return resolve_plant_class(name)(output=output, **dict(params or {}))


def available_plants() -> Dict[str, str]:
    """Registry names and one-line descriptions."""
    return {k: v.description for k, v in sorted(PLANTS.items())}
