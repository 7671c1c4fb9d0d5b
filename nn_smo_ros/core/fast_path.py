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
The observer's per-tick fast path: the same step as :class:`~.observer.Observer`, in NumPy.

At one sample per tick, PyTorch spends most of the observer step on dispatching a few
dozen tiny operations (a TorchScript forward alone costs ~20 µs here). This module runs
the identical equation, ``xhat+ = xhat + dt (f(xhat) + B u + L s + nu)`` (or its RK4
step), on NumPy arrays:

* the gain network's weights and feature normalisation are *read out of the loaded
  module* (the TorchScript file stays the source of truth: nothing is stored twice);
* the plant's ``drift`` runs with :data:`~.systems.NUMPY_OPS` (one definition, two array
  libraries); a plugin plant without ``ops`` is called through torch;
* :meth:`NumpyObserver.verify` checks, on random inputs, that this path agrees with the
  torch :class:`~.observer.Observer` it was built from, and :func:`fast_observer`
  refuses to use it otherwise.

Works for any batch size, so the same code serves one plant and a fleet of plants.
"""
from __future__ import annotations

import inspect
import math
from typing import List, Optional, Sequence, Tuple

import numpy as np
import torch

from .integrators import get_integrator
from .observer import Observer
from .systems import MATH_OPS, NUMPY_OPS, Plant

#: Default agreement that :func:`fast_observer` demands with the torch observer.
AGREEMENT_TOLERANCE = 1e-6


class FastPathUnavailable(ValueError):
    """The observer cannot run in NumPy (an unknown network structure, a mismatch)."""


def _drift_takes_ops(plant: Plant) -> bool:
    try:
        return "ops" in inspect.signature(plant.drift).parameters
    except (TypeError, ValueError):
        return False


class NumpyPlant:
    """A :class:`Plant` seen through NumPy: ``(B, n)`` float64 arrays in and out."""

    def __init__(self, plant: Plant) -> None:
        self.plant = plant
        self.n, self.m, self.p = plant.n, plant.m, plant.p
        probe = torch.zeros(1, plant.n, dtype=torch.float64)
        c = plant.output_matrix(probe)
        # detach(): a model calibrated by training holds coefficients that require grad.
        self.C = None if c is None else c.detach().numpy().copy()              # (m, n)
        self.B = plant.input_matrix(probe).detach().numpy().copy() if plant.p else None
        self.lower = None if plant.state_lower is None else np.asarray(plant.state_lower, float)
        self.upper = None if plant.state_upper is None else np.asarray(plant.state_upper, float)
        self.native_drift = _drift_takes_ops(plant)

    def drift(self, x: np.ndarray) -> np.ndarray:
        """``f(x)``, ``(B, n)``."""
        if self.native_drift:
            return self.plant.drift(x, ops=NUMPY_OPS)
        with torch.inference_mode():
            return self.plant.drift(torch.from_numpy(x)).numpy()

    def vector_field(self, x: np.ndarray, u: Optional[np.ndarray]) -> np.ndarray:
        """``f(x) + B u``; ``u`` is ``(B, p)``, ``(p,)`` or None."""
        dx = self.drift(x)
        if self.B is not None and u is not None:
            dx = dx + u @ self.B.T
        return dx

    def output(self, x: np.ndarray) -> np.ndarray:
        """``h(x)``, ``(B, m)``."""
        if self.C is not None:
            return x @ self.C.T
        with torch.inference_mode():
            return self.plant.output(torch.from_numpy(x)).numpy()

    def output_jacobian(self, x: np.ndarray) -> np.ndarray:
        """``H(x)``: ``(m, n)`` for a linear output (shared by the batch), else ``(B, m, n)``."""
        if self.C is not None:
            return self.C
        return self.plant.output_jacobian(torch.from_numpy(x)).detach().numpy()

    def constrain(self, x: np.ndarray) -> np.ndarray:
        """Apply the plant's hard state constraints."""
        if self.lower is None and self.upper is None:
            return x
        return np.clip(x, self.lower, self.upper)


#: From this many rows on, tanh runs in place through torch's vectorised kernel: NumPy's
#: float64 tanh is not vectorised, and was 2.3x slower at a fleet's 1 000 rows x 64 units
#: (0.92 against 0.41 ms), the larger part of the batched step (benchmarks/fleet.py).
TORCH_TANH_FROM = 32


def _tanh(h: np.ndarray) -> np.ndarray:
    """``tanh(h)`` in place (``h`` is a fresh array), either way to within an ulp."""
    if h.shape[0] >= TORCH_TANH_FROM:
        torch.from_numpy(h).tanh_()
        return h
    return np.tanh(h, out=h)


class NumpyGain:
    """The MLP gain network ``L = N(z)`` evaluated in NumPy with the module's own weights."""

    def __init__(self, module: torch.nn.Module) -> None:
        try:
            self.n, self.m = int(module.n), int(module.m)
            self.features: List[str] = list(module.features)
            self.output_tanh = bool(module.output_tanh)
            self.output_scale = float(module.output_scale)
            self.high_gain = bool(getattr(module, "high_gain", False))
            self.theta_init = float(getattr(module, "theta_init", 1.0))
            state = {k: v.detach().cpu().numpy().astype(np.float64)
                     for k, v in module.state_dict().items()}
            children = [(name, getattr(child, "original_name", type(child).__name__))
                        for name, child in module.mlp.named_children()]
        except (AttributeError, RuntimeError) as err:
            raise FastPathUnavailable(
                f"the gain network is not the package's MLP: {err}") from None
        kinds = [kind for _, kind in children]
        expected = ["Linear", "Tanh"] * (len(kinds) // 2) + ["Linear"]
        if kinds != expected:
            raise FastPathUnavailable(f"the gain network's layers are {kinds}; the fast path "
                                      "knows Linear/Tanh stacks ending in Linear")
        self.layers: List[Tuple[np.ndarray, np.ndarray]] = [
            (state[f"mlp.{name}.weight"].T.copy(), state[f"mlp.{name}.bias"].copy())
            for name, kind in children if kind == "Linear"]
        # Fold the feature normalisation z = (raw - mean) / scale into the first layer:
        # raw @ (W / scale)^T + (b - (mean / scale) @ W^T): two fewer array operations a tick.
        mean, scale = state["feature_mean"], state["feature_scale"]
        w_t, b = self.layers[0]
        self.layers[0] = (w_t / scale[:, None], b - (mean / scale) @ w_t)
        self._last = len(self.layers) - 1
        if self.high_gain:
            # The module computes L = (c * θ^[1..n]) @ placement; the permutation folded
            # in once here leaves L = c_state * θ^p_state per tick, no product.
            placement = state["chain_placement"]
            self.state_coefficients = state["chain_coefficients"] @ placement
            self.state_powers = np.arange(1.0, self.n + 1.0) @ placement

    def __call__(self, t: np.ndarray, u: np.ndarray, y: np.ndarray, yhat: np.ndarray,
                 xhat: np.ndarray) -> np.ndarray:
        """
        Gain ``(B, n, m)``.

        From ``t`` (B, 1) s, ``u`` (B, p), ``y``/``yhat`` (B, m), ``xhat`` (B, n).
        """
        cols = []
        for f in self.features:  # canonical order, as GainNetwork.forward assembles them
            cols.append(t if f == "t" else u if f == "u" else y if f == "y" else
                        yhat if f == "yhat" else y - yhat if f == "s" else xhat)
        h = cols[0] if len(cols) == 1 else np.concatenate(cols, axis=-1)
        for i, (w_t, b) in enumerate(self.layers):
            h = h @ w_t + b
            if i < self._last:
                h = _tanh(h)
        if self.output_tanh:
            h = _tanh(h)
        if self.output_scale != 1.0:
            h = self.output_scale * h
        if self.high_gain:
            theta = self.theta_init * np.exp(h)  # (B, 1)
            return (self.state_coefficients * theta ** self.state_powers)[:, :, None]
        return h.reshape(-1, self.n, self.m)


class NumpyObserver:
    """
    :class:`Observer`'s ``step``/``predict``/``diverged`` on ``(B, n)`` float64 arrays.

    Built from an :class:`Observer`; reads its settings at every step, so run-time changes
    of ``k0``, ``alpha`` and ``boundary_layer`` apply to both paths.
    """

    def __init__(self, observer: Observer) -> None:
        self.observer = observer
        self.settings = observer.settings
        self.plant = NumpyPlant(observer.plant)
        self.use_smc = observer.use_smc
        self.gain_network = (None if observer.gain_network is None
                             else NumpyGain(observer.gain_network))
        self.constant_gain = (None if observer.constant_gain is None
                              else observer.constant_gain.numpy().copy())
        self._integrate = get_integrator(self.settings.integrator)
        self._no_input = np.zeros((1, self.plant.p))
        self.bounds = observer.bounds

    # ---- the equation (see nn_smo_ros.core.observer for its statement) ----------------
    def correction(self, xhat: np.ndarray, s: np.ndarray, gain: Optional[np.ndarray]):
        """``L s + nu`` ``(B, n)`` for output error ``s`` (B, m), or None."""
        corr = None
        if gain is not None:
            corr = (gain @ s[..., None])[..., 0] if gain.ndim == 3 else s @ gain.T
        if self.use_smc:
            st = self.settings
            k_bar = st.k0 + st.alpha * (s * s).sum(-1, keepdims=True)
            direction = np.tanh(s if st.boundary_layer == 1.0 else s / st.boundary_layer)
            h = self.plant.output_jacobian(xhat)
            g = direction @ h if h.ndim == 2 else np.einsum("bm,bmn->bn", direction, h)
            nu = k_bar * g
            corr = nu if corr is None else corr + nu
        return corr

    def step(self, xhat: np.ndarray, t, u: Optional[np.ndarray], y: np.ndarray,
             yhat: Optional[np.ndarray] = None) -> np.ndarray:
        """
        Take one step from ``t`` to ``t + dt``.

        ``t`` (s; a float, or (B,) one per row), ``xhat`` (B, n), ``u`` (B, p)/(p,)/None, ``y``
        (B, m) -> ``(B, n)`` (constraints and saturation applied).
        """
        b = xhat.shape[0]
        if yhat is None:
            yhat = self.plant.output(xhat)
        u_arg = self._input(u, b)
        gain = None
        if self.gain_network is not None:
            if np.ndim(t) == 0:
                t_col = np.empty((b, 1))
                t_col.fill(t)
            else:  # one time per row (a fleet of plants on their own time bases)
                t_col = np.asarray(t, dtype=np.float64).reshape(b, 1)
            gain = self.gain_network(t_col, u_arg, y, yhat, xhat)
        elif self.constant_gain is not None:
            gain = self.constant_gain
        # As Observer._advance: the model's flow by the integrator, the correction once.
        free = self._flow(xhat, u_arg if self.plant.p else None)
        corr = self.correction(xhat, y - yhat, gain)
        return self.limit(free if corr is None else free + self.settings.dt * corr)

    def limit(self, xhat: np.ndarray) -> np.ndarray:
        """
        Apply the plant's hard constraints, then the estimate's saturation.

        As the torch observer's ``limit``.
        """
        return self.bounds.apply_numpy(self.plant.constrain(xhat))

    def _flow(self, xhat: np.ndarray, u_field: Optional[np.ndarray]) -> np.ndarray:
        """Return the model's open-loop step ``Phi_dt(xhat, u)`` by the integrator, ``(B, n)``."""
        return self._integrate(lambda z: self.plant.vector_field(z, u_field), xhat,
                               self.settings.dt)

    def predict(self, xhat: np.ndarray, u: Optional[np.ndarray]) -> np.ndarray:
        """Open-loop step ``f_d(xhat) + B u`` (no measurement), ``(B, n)``."""
        u_field = self._input(u, xhat.shape[0]) if self.plant.p else None
        return self.limit(self._flow(xhat, u_field))

    def open_loop(self, xhat: np.ndarray, u: Optional[np.ndarray]) -> np.ndarray:
        """:meth:`predict`: the estimate is the observer's only state (a preview's step)."""
        return self.predict(xhat, u)

    def diverged(self, xhat: np.ndarray) -> np.ndarray:
        """Per-row flag ``(B,)``: not finite or beyond the divergence bound."""
        return ~np.isfinite(xhat).all(-1) | (np.abs(xhat) > self.settings.divergence_bound).any(-1)

    def _input(self, u, b: int) -> np.ndarray:
        if self.plant.p == 0 or u is None:
            if self._no_input.shape[0] != b:
                self._no_input = np.zeros((b, self.plant.p))
            return self._no_input
        u = np.asarray(u, dtype=np.float64)
        return np.broadcast_to(u, (b, self.plant.p)) if u.ndim == 1 else u

    # ---- agreement with the torch observer -----------------------------------------
    def verify(self, samples: int = 64, seed: int = 0) -> float:
        """
        Return the largest relative difference between this path and the torch observer.

        The difference between this path's step (and prediction) and the torch observer's,
        relative to ``max(1, |reference|)``, over ``samples`` random ``(xhat, t, u, y)`` drawn
        in the plant's sampling box.
        """
        draws, ref, ref_pred = self._reference(samples, seed)
        return _relative_difference(self.step(*draws), self.predict(draws[0], draws[2]),
                                    ref, ref_pred)

    def _reference(self, samples: int, seed: int):
        """Random ``(xhat, t, u, y)`` in the plant's box, and the torch step and prediction."""
        plant = self.observer.plant
        rng = np.random.default_rng(seed)
        lo, hi = (np.asarray(v, dtype=np.float64) for v in plant.xhat0_range)
        xhat = rng.uniform(lo, hi, size=(samples, plant.n))
        y = plant.output(torch.from_numpy(rng.uniform(lo, hi, size=(samples, plant.n)))).numpy()
        u = rng.uniform(0.0, 1.0, size=(samples, plant.p)) * (plant.p > 0)
        t = float(rng.uniform(0.0, 10.0))
        with torch.inference_mode():
            ref = self.observer.step(torch.from_numpy(xhat), t, torch.from_numpy(u),
                                     torch.from_numpy(y)).numpy()
            ref_pred = self.observer.predict(torch.from_numpy(xhat), torch.from_numpy(u)).numpy()
        return (xhat, t, u, y), ref, ref_pred


def _relative_difference(out, pred, ref, ref_pred) -> float:
    """Largest difference of a step and a prediction from the reference, over max(1, |ref|)."""
    scale = max(1.0, float(np.max(np.abs(ref))), float(np.max(np.abs(ref_pred))))
    return float(max(np.max(np.abs(out - ref)), np.max(np.abs(pred - ref_pred)))) / scale


def row_diverged(x: Sequence[float], bound: float) -> bool:
    """Whether one estimate (n floats) is not finite or beyond ``bound`` (no NumPy call)."""
    return not all(math.isfinite(v) and abs(v) <= bound for v in x)


class FloatModel:
    """
    One plant's model on plain Python floats: the vector field, its flow, the limits.

    ``plant`` a :class:`NumpyPlant` with a linear output and a ``drift`` that takes ``ops``
    (:class:`FastPathUnavailable` otherwise), ``dt`` (s) and ``integrator`` ('euler' or
    'rk4') the model's step, ``bounds`` the estimate's saturation box. The float steps of
    the observer (:class:`ScalarObserver`) and of the filters (:mod:`.fast_filter`) share it.
    """

    def __init__(self, plant: NumpyPlant, dt: float, integrator: str, bounds) -> None:
        if not plant.native_drift or plant.C is None:
            raise FastPathUnavailable("the float step needs a linear output and a drift "
                                      "that takes ops")
        self.plant, self.dt = plant, float(dt)
        self.drift = plant.plant.drift
        self.C = [tuple(row) for row in plant.C.tolist()]                   # m rows of n
        self.C_columns = list(zip(*self.C))                                 # n columns of m
        self.B = None if plant.B is None else [tuple(r) for r in plant.B.tolist()]  # n of p
        inf = float("inf")
        self.limits = [(lo, hi) for lo, hi in (
            ([-inf] * plant.n if plant.lower is None else plant.lower.tolist(),
             [inf] * plant.n if plant.upper is None else plant.upper.tolist()),
            (list(bounds.lower), list(bounds.upper)))
            if any(v != -inf for v in lo) or any(v != inf for v in hi)]
        self.rk4 = integrator == "rk4"

    def input_one(self, u) -> Tuple[List[float], Optional[List[float]]]:
        """Return the input ``u`` as p floats ([] without inputs or a given one) and ``B u``."""
        if not self.plant.p:
            return [], None
        uv = [] if u is None else np.asarray(u).reshape(-1).tolist()
        return uv, [sum(b * v for b, v in zip(row, uv)) for row in self.B]

    def output(self, x: Sequence[float]) -> List[float]:
        """Return ``h(x) = C x``, m floats."""
        return [sum(c * v for c, v in zip(row, x)) for row in self.C]

    def field(self, x: Sequence[float], bu: Optional[List[float]]) -> Sequence[float]:
        """Return ``f(x) + B u`` (``bu`` from :meth:`input_one`)."""
        dx = self.drift(x, ops=MATH_OPS)
        return dx if bu is None else [a + b for a, b in zip(dx, bu)]

    def flow(self, x: List[float], bu: Optional[List[float]]) -> List[float]:
        """Return the model's open-loop step of one state, by the integrator."""
        dt = self.dt
        k1 = self.field(x, bu)
        if not self.rk4:
            return [a + dt * b for a, b in zip(x, k1)]
        h = 0.5 * dt
        k2 = self.field([a + h * b for a, b in zip(x, k1)], bu)
        k3 = self.field([a + h * b for a, b in zip(x, k2)], bu)
        k4 = self.field([a + dt * b for a, b in zip(x, k3)], bu)
        w = dt / 6.0
        return [a + w * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
                for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4)]

    def limit(self, x: List[float]) -> List[float]:
        """Apply the plant's constraints, then the saturation box."""
        for lower, upper in self.limits:
            x = [min(max(v, lo), hi) for v, lo, hi in zip(x, lower, upper)]
        return x


class ScalarObserver(NumpyObserver):
    """
    A :class:`NumpyObserver` whose one-plant step (a batch of one) runs on plain floats.

    On one sample NumPy costs about a microsecond a call whatever the size, and the array
    step makes about thirty calls. Here the model's flow (the plant's ``drift`` with
    :data:`~.systems.MATH_OPS`), the output, the SMC term and the limits are Python floats;
    only the gain network's layers stay NumPy products, into buffers allocated once. A
    batch of more than one takes the array step. Needs a linear output and a ``drift``
    that takes ``ops`` (:class:`FastPathUnavailable` otherwise).
    """

    def __init__(self, observer: Observer) -> None:
        super().__init__(observer)
        model = FloatModel(self.plant, self.settings.dt, self.settings.integrator, self.bounds)
        self._model = model
        self._C, self._C_columns = model.C, model.C_columns
        self._input_one, self._flow_one, self._limit_one = model.input_one, model.flow, model.limit
        gain = self.gain_network
        if gain is not None:
            # Each layer's bias as one more row of its weights, against a constant 1 at the
            # end of its input: one NumPy call a layer fewer (about a microsecond each).
            # One-dimensional rows: np.dot of a vector costs a third less than matmul of a
            # (1, k) row here.
            self._weights = [np.vstack([w_t, b[None, :]]) for w_t, b in gain.layers]
            self._inputs = [np.ones(w.shape[0]) for w in self._weights]
            last = np.empty(self._weights[-1].shape[1])
            self._outputs = [h[:-1] for h in self._inputs[1:]] + [last]  # views, no copy
            self._result = last
            # Where each feature comes from, in the network's canonical order, once: the
            # parts of a tick are (t, u, y, yhat, s, xhat).
            self._feature_parts = [("t", "u", "y", "yhat", "s", "xhat").index(f)
                                   for f in gain.features]
        self._constant = (None if self.constant_gain is None
                          else [tuple(r) for r in self.constant_gain.tolist()])  # n rows of m

    def _gain_one(self, t: float, u: List[float], y: List[float], yhat: List[float],
                  s: List[float], x: List[float]) -> List[Tuple[float, ...]]:
        """Return the gain network's ``L`` for one sample: n rows of m floats."""
        net = self.gain_network
        parts = ([t], u, y, yhat, s, x)
        values = [v for i in self._feature_parts for v in parts[i]]
        values.append(1.0)
        self._inputs[0][:] = values
        for h, w, out in zip(self._inputs, self._weights, self._outputs):
            np.dot(h, w, out=out)
            if out is not self._result:
                np.tanh(out, out=out)
        raw = self._result.tolist()
        if net.output_tanh:
            raw = [math.tanh(v) for v in raw]
        if net.output_scale != 1.0:
            raw = [net.output_scale * v for v in raw]
        if net.high_gain:
            theta = net.theta_init * math.exp(raw[0])
            return [(c * theta ** q,) for c, q in zip(net.state_coefficients.tolist(),
                                                      net.state_powers.tolist())]
        m = net.m
        return [tuple(raw[i * m:(i + 1) * m]) for i in range(net.n)]

    def step(self, xhat: np.ndarray, t, u: Optional[np.ndarray], y: np.ndarray,
             yhat: Optional[np.ndarray] = None) -> np.ndarray:
        """:meth:`NumpyObserver.step`; a batch of one on floats."""
        if xhat.shape[0] != 1:
            return super().step(xhat, t, u, y, yhat)
        x = xhat[0].tolist()
        yv = y.reshape(-1).tolist()
        yh = ([sum(c * v for c, v in zip(row, x)) for row in self._C] if yhat is None
              else yhat.reshape(-1).tolist())
        s = [a - b for a, b in zip(yv, yh)]
        uv, bu = self._input_one(u)
        if self.gain_network is not None:
            tf = float(t) if np.ndim(t) == 0 else float(np.asarray(t).reshape(-1)[0])
            gain = self._gain_one(tf, uv, yv, yh, s, x)
        else:
            gain = self._constant
        free = self._flow_one(x, bu)
        corr = None if gain is None else [sum(g * v for g, v in zip(row, s)) for row in gain]
        if self.use_smc:
            st = self.settings
            k_bar = st.k0 + st.alpha * sum(v * v for v in s)
            bl = st.boundary_layer
            direction = [math.tanh(v if bl == 1.0 else v / bl) for v in s]
            nu = [k_bar * sum(d * c for d, c in zip(direction, column))
                  for column in self._C_columns]
            corr = nu if corr is None else [a + b for a, b in zip(corr, nu)]
        dt = self.settings.dt
        nxt = free if corr is None else [a + dt * c for a, c in zip(free, corr)]
        return np.array([self._limit_one(nxt)])

    def predict(self, xhat: np.ndarray, u: Optional[np.ndarray]) -> np.ndarray:
        """:meth:`NumpyObserver.predict`; a batch of one on floats."""
        if xhat.shape[0] != 1:
            return super().predict(xhat, u)
        return np.array([self._limit_one(self._flow_one(xhat[0].tolist(),
                                                        self._input_one(u)[1]))])

    def diverged(self, xhat: np.ndarray) -> np.ndarray:
        """:meth:`NumpyObserver.diverged`; a batch of one on floats."""
        if xhat.shape[0] != 1:
            return super().diverged(xhat)
        return np.array([row_diverged(xhat[0].tolist(), self.settings.divergence_bound)])

    def verify(self, samples: int = 64, seed: int = 0) -> float:
        """:meth:`NumpyObserver.verify` of the array step and of the float step, row by row."""
        (xhat, t, u, y), ref, ref_pred = self._reference(samples, seed)  # torch, once
        batched = _relative_difference(self.step(xhat, t, u, y), self.predict(xhat, u),
                                       ref, ref_pred)
        rows = range(samples)
        out = np.concatenate([self.step(xhat[i:i + 1], t, u[i:i + 1], y[i:i + 1]) for i in rows])
        pred = np.concatenate([self.predict(xhat[i:i + 1], u[i:i + 1]) for i in rows])
        return max(batched, _relative_difference(out, pred, ref, ref_pred))


def fast_observer(observer: Observer, tolerance: float = AGREEMENT_TOLERANCE) -> NumpyObserver:
    """
    Build a :class:`NumpyObserver` for ``observer``, checked against it to ``tolerance``.

    Raises :class:`FastPathUnavailable` (naming the difference) when the two disagree or
    the network has a structure the fast path does not know.
    """
    try:
        fast: NumpyObserver = ScalarObserver(observer)
    except FastPathUnavailable:
        fast = NumpyObserver(observer)  # a plug-in plant's drift or output: arrays only
    diff = fast.verify()
    if not diff <= tolerance:
        raise FastPathUnavailable(f"the NumPy step differs from the torch observer by {diff:.3g} "
                                  f"(tolerance {tolerance:g})")
    return fast
