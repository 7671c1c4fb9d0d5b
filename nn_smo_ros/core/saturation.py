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
Saturation of the estimate: ``x̂`` held in a box ``[lower, upper]`` after every step.

Why: a high-gain observer *peaks*. While it re-converges from a large output error its
unmeasured states overshoot by about θ times that error (Khalil & Praly, "High-gain
observers in nonlinear feedback control", 2014), and the overshoot can leave the
region where the model is valid. The usual remedy is to saturate the estimate to a box
that holds every state the plant can reach: projecting onto a box that contains the true
state never moves any component of ``x̂`` further from it, so the saturation can only
shorten the peak, never lengthen the error.

The bounds are an observer setting (``observer.estimate_lower``/``estimate_upper``), not a
plant constraint: the simulated plant is never clipped. Every estimator of the comparison
(the learned observer and each baseline) takes the same bounds.
"""
from __future__ import annotations

import math
from typing import Sequence, Tuple

import numpy as np
import torch


class EstimateBounds:
    """
    Per-state bounds of the estimate; ``±inf`` leaves a side open.

    Parameters
    ----------
    lower, upper : n floats each (state units), or both empty for no saturation
    n : state dimension of the plant
    state_names : for messages

    """

    def __init__(self, lower: Sequence[float], upper: Sequence[float], n: int,
                 state_names: Sequence[str] = ()) -> None:
        lower, upper = [float(v) for v in lower], [float(v) for v in upper]
        names = list(state_names) or [f"x{i + 1}" for i in range(n)]
        for side, values in (("estimate_lower", lower), ("estimate_upper", upper)):
            if values and len(values) != n:
                raise ValueError(f"observer.{side} has {len(values)} entries; the plant has "
                                 f"n = {n} states {names} (or give [] for no bound)")
            if any(math.isnan(v) for v in values):
                raise ValueError(f"observer.{side} = {values} contains NaN")
        lo = lower or [-math.inf] * n
        hi = upper or [math.inf] * n
        bad = [f"{names[i]}: {a} > {b}" for i, (a, b) in enumerate(zip(lo, hi)) if not a < b]
        if bad:
            raise ValueError("observer.estimate_lower must be below observer.estimate_upper "
                             "for every state; " + ", ".join(bad))
        self.lower: Tuple[float, ...] = tuple(lo)
        self.upper: Tuple[float, ...] = tuple(hi)
        self.active = any(math.isfinite(v) for v in lo + hi)
        self._lo_np, self._hi_np = np.asarray(lo), np.asarray(hi)
        self._lo_t = torch.tensor(lo, dtype=torch.float64)
        self._hi_t = torch.tensor(hi, dtype=torch.float64)

    def __repr__(self) -> str:
        return f"EstimateBounds(lower={list(self.lower)}, upper={list(self.upper)})"

    def apply(self, xhat: torch.Tensor) -> torch.Tensor:
        """
        ``xhat`` ``(B, n)`` clipped to the box (the identity when no bound is set).

        The clip passes gradients inside the box and none outside, so training through
        it stays well defined.
        """
        if not self.active:
            return xhat
        return torch.clamp(xhat, min=self._lo_t.to(xhat), max=self._hi_t.to(xhat))

    def at_bound(self, xhat: np.ndarray) -> bool:
        """Whether any component of ``xhat`` (any shape ending in n) sits on a finite bound."""
        if not self.active:
            return False
        # Plain floats: two thirds of the cost of array comparisons for a few states
        # (1.1 µs against 1.6 µs; the node asks once per measurement).
        values = np.asarray(xhat, dtype=np.float64).reshape(-1, len(self.lower)).tolist()
        return any(not lo < v < hi for row in values
                   for lo, v, hi in zip(self.lower, row, self.upper))

    def apply_numpy(self, xhat: np.ndarray) -> np.ndarray:
        """:meth:`apply` on a float64 array ``(B, n)``."""
        if not self.active:
            return xhat
        # Two ufuncs: 1.2 µs on a one-sample batch, where np.clip takes 1.9 µs.
        return np.minimum(np.maximum(xhat, self._lo_np), self._hi_np)


def estimate_bounds(settings, n: int, state_names: Sequence[str] = ()) -> EstimateBounds:
    """
    Return the :class:`EstimateBounds` of an observer's or filter's settings.

    From their fields ``estimate_lower``, ``estimate_upper``.
    """
    return EstimateBounds(settings.estimate_lower, settings.estimate_upper, n, state_names)
