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
The Kalman-type filters' one-plant step on plain Python floats (the online fast path).

Torch costs several microseconds a call on a batch of one, and a filter's step makes
about forty. Here the update and the prediction of :meth:`.baselines.KalmanFilter.filter_step`
(the EKF's and the UKF's, and the learned Riccati observer's of either recursion with its
SMC term) run on floats, with the covariance as nested lists. The drift's Jacobian comes
from the plant's own ``drift`` run on dual numbers (:class:`Dual`, forward-mode
differentiation), and the sigma points move through the plant's own ``drift``, so the
equations are still written once. :func:`fast_filter` checks the float step against the
torch filter at load, as :func:`.fast_path.fast_observer` does for the observer.
"""
from __future__ import annotations

import math
from operator import add, mul, neg, sub
from typing import List, Optional, Sequence

import numpy as np
import torch

from .baselines import ExtendedKalmanFilter, KalmanFilter, UnscentedKalmanFilter
from .fast_path import AGREEMENT_TOLERANCE, FastPathUnavailable, FloatModel, NumpyPlant
from .systems import ArrayOps


class Dual:
    """
    A value and its gradient ``d`` (n floats): ``drift`` on these gives its Jacobian.

    The gradient is a list built by ``map`` and comprehensions: a generator per operation
    costs about twice as much, and a Jacobian of the tanks takes some forty operations.
    """

    __slots__ = ("v", "d")

    def __init__(self, v: float, d: List[float]) -> None:
        self.v, self.d = v, d

    def __add__(self, o):
        if type(o) is Dual:
            return Dual(self.v + o.v, list(map(add, self.d, o.d)))
        return Dual(self.v + float(o), self.d)

    __radd__ = __add__

    def __neg__(self):
        return Dual(-self.v, list(map(neg, self.d)))

    def __sub__(self, o):
        if type(o) is Dual:
            return Dual(self.v - o.v, list(map(sub, self.d, o.d)))
        return Dual(self.v - float(o), self.d)

    def __rsub__(self, o):
        return Dual(float(o) - self.v, list(map(neg, self.d)))

    def __mul__(self, o):
        if type(o) is Dual:
            v, w = self.v, o.v
            return Dual(v * w, [a * w + v * b for a, b in zip(self.d, o.d)])
        w = float(o)
        return Dual(self.v * w, [a * w for a in self.d])

    __rmul__ = __mul__

    def __truediv__(self, o):
        if type(o) is Dual:
            w = o.v
            q = self.v / w
            return Dual(q, [(a - q * b) / w for a, b in zip(self.d, o.d)])
        w = float(o)
        return Dual(self.v / w, [a / w for a in self.d])

    def __rtruediv__(self, o):
        q = float(o) / self.v
        slope = -q / self.v
        return Dual(q, [slope * a for a in self.d])

    def __pow__(self, k):
        if isinstance(k, Dual):
            raise TypeError("a dual exponent is not supported")
        k = float(k)
        slope = k * self.v ** (k - 1.0)
        return Dual(self.v ** k, [slope * a for a in self.d])

    def _chain(self, value: float, slope: float) -> "Dual":
        return Dual(value, [slope * a for a in self.d])

    # Comparisons read the value (clamps and signs branch on it, as autograd's do).
    def __gt__(self, o):
        return self.v > _value(o)

    def __lt__(self, o):
        return self.v < _value(o)

    def __ge__(self, o):
        return self.v >= _value(o)

    def __le__(self, o):
        return self.v <= _value(o)


def _value(x) -> float:
    return x.v if isinstance(x, Dual) else float(x)


def _sin(x):
    return x._chain(math.sin(x.v), math.cos(x.v)) if isinstance(x, Dual) else math.sin(x)


def _cos(x):
    return x._chain(math.cos(x.v), -math.sin(x.v)) if isinstance(x, Dual) else math.cos(x)


def _sqrt(x):
    if not isinstance(x, Dual):
        return math.sqrt(x)
    r = math.sqrt(x.v)
    return x._chain(r, 0.5 / r if r > 0 else 0.0)


def _abs(x):
    if not isinstance(x, Dual):
        return abs(x)
    return x if x.v >= 0 else -x


def _clamp_min(x, low):
    if not isinstance(x, Dual):
        return max(x, _value(low))
    return x if x.v > _value(low) else Dual(_value(low), [0.0] * len(x.d))  # as autograd


#: The plant equations' operations on :class:`Dual` numbers (``x`` a sequence of n duals).
DUAL_OPS = ArrayOps("dual", unbind=tuple, stack=tuple, sin=_sin, cos=_cos, sqrt=_sqrt,
                    sign=lambda v: (_value(v) > 0) - (_value(v) < 0), abs=_abs,
                    clamp_min=_clamp_min, zeros_like=lambda v: 0.0)


def drift_jacobian(drift, x: Sequence[float]) -> List[List[float]]:
    """Return ``∂f/∂x`` (n rows of n floats) at ``x`` by running ``drift`` on dual numbers."""
    n = len(x)
    seeds = [Dual(float(v), [1.0 if i == j else 0.0 for j in range(n)])
             for i, v in enumerate(x)]
    rows = []
    for f in drift(seeds, ops=DUAL_OPS):
        rows.append(list(f.d) if isinstance(f, Dual) else [0.0] * n)
    return rows


def _dot(a: Sequence[float], b: Sequence[float]) -> float:
    return sum(map(mul, a, b))


class FloatFilterStep:
    """
    The one-plant step of an EKF (or of the learned Riccati observer's Jacobian recursion).

    Needs one output, a linear one, and a ``drift`` that takes ``ops``
    (:class:`FastPathUnavailable` otherwise). ``cov`` is the covariance, n rows of n floats.
    """

    #: The torch filters this step stands for.
    kind: type = ExtendedKalmanFilter
    #: Added to P's diagonal where the update reads it (the UKF factorises P + 1e-12 I).
    jitter = 0.0

    def __init__(self, filt: KalmanFilter) -> None:
        if not isinstance(filt, self.kind):
            raise FastPathUnavailable(f"no float step for a {type(filt).__name__}")
        plant = filt.plant
        if plant.m != 1:
            raise FastPathUnavailable(f"the float filter step needs one output; "
                                      f"'{plant.name}' has {plant.m}")
        learned = getattr(filt, "gain_network", None)  # a learned Riccati observer's
        if learned is not None and learned.coefficient_names:
            with torch.no_grad():  # the calibrated model, its coefficients as floats
                plant = filt.nominal_plant.with_coefficients(
                    {k: float(v) for k, v in filt.gain_network.coefficients().items()})
        self.filter = filt
        self.model = FloatModel(NumpyPlant(plant), filt.settings.dt, filt.settings.integrator,
                                filt.bounds)
        self.n = plant.n
        probe = torch.zeros(1, plant.n, dtype=torch.float64)
        with torch.no_grad():
            self.q = filt.process_noise(probe).reshape(plant.n, plant.n).tolist()  # Q dt
            self.r = float(filt.measurement_noise(probe).reshape(-1)[0])
            self.p0 = filt.initial_covariance(probe)[0].tolist()
        self.smc = None
        if learned is not None and learned.smc:
            gain = learned
            with torch.no_grad():
                self.smc = (float(gain.k0()), gain.alpha, float(gain.boundary_layer()))
        self.c = list(self.model.C[0])
        self.cov = [row[:] for row in self.p0]

    def update(self, x: List[float], y: float, yhat: Optional[float] = None) -> List[float]:
        """
        Use ``y`` on ``x`` = x̂(k|k-1): return x̂(k|k) (limited); ``cov`` becomes P(k|k).

        ``yhat`` is ``H x`` when the caller has it already (the node publishes it).
        """
        c, p, n, r = self.c, self.cov, self.n, self.r
        pc = [_dot(row, c) for row in p]  # P Hᵀ
        if self.jitter:
            pc = [v + self.jitter * ci for v, ci in zip(pc, c)]
        s_cov = _dot(c, pc) + r
        k = [v / s_cov for v in pc]
        s = y - (_dot(c, x) if yhat is None else yhat)
        post = [xi + ki * s for xi, ki in zip(x, k)]
        if self.smc is not None:  # dt ν: (k0 + α s²) Hᵀ tanh(s / φ)
            k0, alpha, phi = self.smc
            push = self.model.dt * (k0 + alpha * s * s) * math.tanh(s / phi)
            post = [v + push * ci for v, ci in zip(post, c)]
        # The Joseph form (I - K H) P (I - K H)ᵀ + K R Kᵀ, expanded for one output:
        # P - K (P Hᵀ)ᵀ - (P Hᵀ) Kᵀ + S K Kᵀ exactly, for any K (so a rounding error in K
        # still enters only at second order), in n² operations; one triangle, mirrored.
        cov = [[0.0] * n for _ in range(n)]
        for i in range(n):
            ki, pci, row = k[i], pc[i], p[i]
            for j in range(i, n):
                cov[i][j] = cov[j][i] = row[j] - ki * pc[j] - pci * k[j] + s_cov * ki * k[j]
        self.cov = cov
        return self.model.limit(post)

    def predict(self, x: List[float], bu: Optional[List[float]]) -> List[float]:
        """Predict over one ``dt``: return x̂(k+1|k) (limited); ``cov`` becomes P(k+1|k)."""
        n, dt, p, q = self.n, self.model.dt, self.cov, self.q
        jac = drift_jacobian(self.model.drift, x)
        # F P Fᵀ with F = I + dt J: M = P + dt J P (P is symmetric: its row j is its
        # column j), then M + dt M Jᵀ; the mean of both triangles, then Q dt.
        m = [[pij + dt * _dot(ji, pj) for pij, pj in zip(pi, p)] for ji, pi in zip(jac, p)]
        fpf = [[mij + dt * _dot(mi, jj) for mij, jj in zip(mi, jac)] for mi in m]
        cov = [[0.0] * n for _ in range(n)]
        for i in range(n):
            for j in range(i, n):
                cov[i][j] = cov[j][i] = 0.5 * (fpf[i][j] + fpf[j][i]) + q[i][j]
        self.cov = cov
        return self.model.limit(self.model.flow(x, bu))


class FloatUnscentedStep(FloatFilterStep):
    """
    The one-plant step of a UKF (or of the unscented learned Riccati observer) on floats.

    The update is :class:`FloatFilterStep`'s: through a linear output the sigma points'
    output mean is ``H x`` and their covariances are ``H P Hᵀ`` and ``P Hᵀ`` exactly, so
    the sigma-point update is the Kalman one (its ``P - K S Kᵀ`` is the Joseph form's
    value for this ``K``). The prediction moves the 2n+1 sigma points through the model's
    flow, as :meth:`.baselines.UnscentedKalmanFilter.predict` does.
    """

    kind = UnscentedKalmanFilter
    jitter = 1e-12

    def __init__(self, filt: UnscentedKalmanFilter) -> None:
        super().__init__(filt)
        self.scale = filt.scale
        self.wm, self.wc = filt.wm.tolist(), filt.wc.tolist()
        plant = self.model.plant
        inf = float("inf")
        lower = [-inf] * self.n if plant.lower is None else plant.lower.tolist()
        upper = [inf] * self.n if plant.upper is None else plant.upper.tolist()
        # The sigma points keep the plant's hard constraints, not the estimate's box.
        self.constraint = None if plant.lower is None and plant.upper is None \
            else (lower, upper)

    def _root(self) -> List[List[float]]:
        """Return the lower Cholesky factor of ``P + 1e-12 I``, as the torch filter takes."""
        n, p = self.n, self.cov
        if not all(abs(v) < 1e150 for row in p for v in row):  # blown up (NaN fails too)
            return [[1.0 if i == j else 0.0 for j in range(n)] for i in range(n)]  # as torch
        low = [[0.0] * n for _ in range(n)]
        for i in range(n):
            for j in range(i + 1):
                acc = p[i][j] + (1e-12 if i == j else 0.0) - _dot(low[i][:j], low[j][:j])
                if i == j:
                    if not acc > 0.0:  # not positive definite: the torch filter's repair
                        return self._repaired_root()
                    low[i][i] = math.sqrt(acc)
                else:
                    low[i][j] = acc / low[j][j]
        return low

    def _repaired_root(self) -> List[List[float]]:
        """Return the factor with the eigenvalues clipped at 1e-12, as the torch UKF repairs."""
        cov = np.asarray(self.cov)
        try:
            vals, vecs = np.linalg.eigh(0.5 * (cov + cov.T))
            fixed = vecs @ np.diag(np.clip(vals, 1e-12, None)) @ vecs.T
            return np.linalg.cholesky(fixed + 1e-12 * np.eye(self.n)).tolist()
        except np.linalg.LinAlgError:  # ill-conditioned: the diagonal, as torch falls back
            return np.diag(np.sqrt(np.clip(np.abs(np.diag(cov)), 1e-12, None))).tolist()

    def predict(self, x: List[float], bu: Optional[List[float]]) -> List[float]:
        """Predict over one ``dt``: return x̂(k+1|k) (limited); ``cov`` becomes P(k+1|k)."""
        n, scale, flow = self.n, self.scale, self.model.flow
        root = self._root()
        columns = [[scale * root[i][j] for i in range(n)] for j in range(n)]
        points = [x] + [list(map(add, x, c)) for c in columns] \
            + [list(map(sub, x, c)) for c in columns]
        moved = [flow(pt, bu) for pt in points]
        if self.constraint is not None:
            lower, upper = self.constraint
            moved = [[min(max(v, lo), hi) for v, lo, hi in zip(pt, lower, upper)]
                     for pt in moved]
        wm, wc, q = self.wm, self.wc, self.q
        # Per state, its values over the points (map over columns: no generator per sum).
        columns = list(zip(*moved))
        mean = [sum(map(mul, wm, col)) for col in columns]
        devs = [[v - mu for v in col] for col, mu in zip(columns, mean)]
        weighted = [list(map(mul, wc, d)) for d in devs]
        cov = [[0.0] * n for _ in range(n)]
        for i in range(n):
            di = devs[i]
            for j in range(i, n):
                cov[i][j] = cov[j][i] = sum(map(mul, di, weighted[j])) \
                    + 0.5 * (q[i][j] + q[j][i])
        self.cov = cov
        # With the UKF's weights (all >= 0 for alpha 1, kappa 0) the mean of constrained
        # points keeps the constraints, so limiting it is the torch filter's box alone.
        return self.model.limit(mean)


def verify_float_step(filt: KalmanFilter, step: FloatFilterStep, samples: int = 32,
                      seed: int = 0) -> float:
    """
    Return the largest relative difference of the float step from the torch filter.

    Over ``samples`` random estimates, covariances and measurements in the plant's box:
    ``x̂(k|k)``, ``x̂(k+1|k)`` and ``P(k+1|k)`` of one :meth:`filter_step`, relative to
    ``max(1, |reference|)``.
    """
    plant = filt.plant
    rng = np.random.default_rng(seed)
    lo, hi = (np.asarray(v, dtype=np.float64) for v in plant.xhat0_range)
    worst = 0.0
    for _ in range(samples):
        x = rng.uniform(lo, hi)
        root = rng.normal(size=(plant.n, plant.n))
        cov = root @ root.T + 0.1 * np.eye(plant.n)
        y = float(rng.uniform(-1.0, 1.0) + step.model.output(x.tolist())[0])
        u = rng.uniform(0.0, 1.0, size=plant.p)
        with torch.no_grad():
            post, nxt, cov_next, _ = filt.filter_step(
                torch.from_numpy(x[None]), torch.from_numpy(cov[None]),
                torch.tensor([[y]], dtype=torch.float64),
                torch.from_numpy(u[None]) if plant.p else None)
        step.cov = cov.tolist()
        mine_post = step.update(x.tolist(), y)
        mine_next = step.predict(mine_post, step.model.input_one(u)[1])
        for mine, ref in ((mine_post, post[0]), (mine_next, nxt[0]),
                          (step.cov, cov_next[0])):
            ref = np.asarray(ref)
            diff = np.max(np.abs(np.asarray(mine) - ref)) / max(1.0, float(np.max(np.abs(ref))))
            worst = max(worst, float(diff))
    step.cov = [row[:] for row in step.p0]
    return worst


def fast_filter(filt: KalmanFilter, tolerance: float = AGREEMENT_TOLERANCE
                ) -> FloatFilterStep:
    """
    Build the float step of ``filt`` (an EKF's or a UKF's), checked against it to ``tolerance``.

    Raises :class:`FastPathUnavailable` (naming why) when the filter or its plant has no
    float step, or the two disagree.
    """
    step = (FloatUnscentedStep if isinstance(filt, UnscentedKalmanFilter)
            else FloatFilterStep)(filt)
    diff = verify_float_step(filt, step)
    if not diff <= tolerance:
        raise FastPathUnavailable(f"the float filter step differs from the torch filter by "
                                  f"{diff:.3g} (tolerance {tolerance:g})")
    return step
