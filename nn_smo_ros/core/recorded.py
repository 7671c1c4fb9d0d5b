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
Recorded measurements -> uniform training segments (no ROS, no MCAP).

A recording (a bag, a CSV, a data logger) gives stamped output samples ``(t_y, y)``,
stamped input samples ``(t_u, u)`` and, sometimes, the true state. The observer and its
training assume a uniform step ``dt``: this module puts the samples on that grid (linear
interpolation of ``y``, zero-order hold of ``u``, as the plant saw it), cuts the record
where the sensor went quiet, and slices it into equal training segments. It reports what
it did, so the trainer can say so.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import List, Optional, Tuple

import numpy as np


class RecordingError(ValueError):
    """Recorded samples that cannot become training data."""


@dataclass
class RecordedRun:
    """
    One recording's raw samples (any order, any stamps; see :func:`to_uniform_grid`).

    ``t_y`` (K,) s and ``y`` (K, m); ``t_u`` (L,) s and ``u`` (L, p) (L and p may be 0);
    optionally the true state ``t_x`` (J,) s and ``x`` (J, n), for evaluation only.
    """

    t_y: np.ndarray
    y: np.ndarray
    t_u: np.ndarray
    u: np.ndarray
    t_x: Optional[np.ndarray] = None
    x: Optional[np.ndarray] = None


@dataclass
class UniformPiece:
    """
    A stretch of the recording on a uniform grid.

    Attributes
    ----------
    t : (N,) s, absolute stamps ``t0 + k dt``
    y : (N, m) outputs
    u : (N, p) inputs held from their last sample
    x : (N, n) true states (NaN where the recording has none), or None

    """

    t: np.ndarray
    y: np.ndarray
    u: np.ndarray
    x: Optional[np.ndarray] = None


@dataclass
class Resampling:
    """What :func:`to_uniform_grid` did, for the trainer's report."""

    dt: float
    median_period: float
    max_period_deviation: float
    resampled: bool
    pieces: int
    gaps: List[Tuple[float, float]] = field(default_factory=list)
    dropped_duplicates: int = 0
    held_before_first_input: int = 0

    def describe(self) -> str:
        """One or two lines for the user."""
        text = (f"{self.pieces} piece(s) on a {self.dt:g} s grid; median sampling period "
                f"{self.median_period:.6g} s, largest deviation {self.max_period_deviation:.3g} s")
        if self.resampled:
            text += ("; the stamps are not on the model's grid, so y was linearly "
                     "interpolated and u zero-order held onto it")
        if self.gaps:
            text += "; cut at gap(s) " + ", ".join(f"{a:.3f}-{b:.3f} s" for a, b in self.gaps[:5])
        if self.dropped_duplicates:
            text += f"; {self.dropped_duplicates} repeated stamp(s) dropped"
        if self.held_before_first_input:
            text += (f"; {self.held_before_first_input} sample(s) before the first input "
                     "message use its value")
        return text


def _sorted_unique(t: np.ndarray, v: np.ndarray) -> Tuple[np.ndarray, np.ndarray, int]:
    order = np.argsort(t, kind="stable")
    t, v = t[order], v[order]
    keep = np.ones(t.shape[0], dtype=bool)
    keep[1:] = np.diff(t) > 0
    return t[keep], v[keep], int((~keep).sum())


def hold(t_u: np.ndarray, u: np.ndarray, t: np.ndarray) -> Tuple[np.ndarray, int]:
    """
    Zero-order hold of inputs ``u`` (L, p) stamped ``t_u`` (L,) at times ``t`` (N,).

    Returns ``(u_t (N, p), count)`` where ``count`` samples came before the first input
    and take its value. With no input samples at all ``u_t`` is zeros.
    """
    p = u.shape[1] if u.ndim == 2 else 0
    if t_u.size == 0:
        return np.zeros((t.shape[0], p)), 0
    idx = np.searchsorted(t_u, t + 1e-12, side="right") - 1
    before = int((idx < 0).sum())
    return u[np.clip(idx, 0, None)], before


def to_uniform_grid(t_y: np.ndarray, y: np.ndarray, t_u: np.ndarray, u: np.ndarray, dt: float,
                    t_x: Optional[np.ndarray] = None, x: Optional[np.ndarray] = None,
                    max_gap_steps: float = 5.0, tolerance: float = 0.01
                    ) -> Tuple[List[UniformPiece], Resampling]:
    """
    Put recorded samples on a uniform ``dt`` grid, cutting at gaps.

    Parameters
    ----------
    t_y, y : (K,) s, (K, m)
        Output samples (any order; repeated stamps keep the first).
    t_u, u : (L,) s, (L, p)
        Input samples, zero-order held (p may be 0, L may be 0).
    dt : float, s
        The model's step.
    t_x, x : optional (J,), (J, n)
        True states, interpolated onto the grid for evaluation only.
    max_gap_steps : float
        A silence longer than this many ``dt`` cuts the record into separate pieces
        (interpolating across a dropout would invent data).
    tolerance : float
        Stamps within ``tolerance * dt`` of the grid are used as they are.

    Returns
    -------
    (pieces, report)

    """
    if dt <= 0:
        raise RecordingError(f"dt must be positive, got {dt}")
    t_y = np.asarray(t_y, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64).reshape(t_y.shape[0], -1)
    if t_y.size < 2:
        raise RecordingError(f"need at least two output samples, got {t_y.size}")
    t_y, y, dups = _sorted_unique(t_y, y)
    t_u = np.asarray(t_u, dtype=np.float64)
    u = np.asarray(u, dtype=np.float64).reshape(t_u.shape[0], -1) if t_u.size else \
        np.zeros((0, np.asarray(u).shape[-1] if np.asarray(u).ndim == 2 else 0))
    if t_u.size:
        t_u, u, _ = _sorted_unique(t_u, u)
    periods = np.diff(t_y)
    median = float(np.median(periods))
    cuts = np.nonzero(periods > max_gap_steps * dt)[0]
    bounds = np.split(np.arange(t_y.size), cuts + 1)
    on_grid = bool(np.all(np.abs(periods[periods <= max_gap_steps * dt] - dt) <= tolerance * dt))
    pieces: List[UniformPiece] = []
    held = 0
    for idx in bounds:
        if idx.size < 2:
            continue
        ts, ys = t_y[idx], y[idx]
        if on_grid:
            grid, y_grid = ts, ys
        else:
            steps = int(np.floor((ts[-1] - ts[0]) / dt + 1e-9))
            if steps < 1:
                continue
            grid = ts[0] + dt * np.arange(steps + 1)
            y_grid = np.stack([np.interp(grid, ts, ys[:, j]) for j in range(ys.shape[1])], axis=1)
        u_grid, before = hold(t_u, u, grid)
        held += before
        x_grid = None
        if t_x is not None and x is not None and len(t_x) >= 2:
            tx, xs, _ = _sorted_unique(np.asarray(t_x, float), np.asarray(x, float))
            inside = (grid >= tx[0] - 1e-9) & (grid <= tx[-1] + 1e-9)
            if inside.any():  # NaN where the truth was not recorded
                x_grid = np.stack([np.interp(grid, tx, xs[:, j]) for j in range(xs.shape[1])],
                                  axis=1)
                x_grid[~inside] = np.nan
        pieces.append(UniformPiece(grid, y_grid, u_grid, x_grid))
    if not pieces:
        raise RecordingError("no stretch of the recording has two samples within "
                             f"{max_gap_steps:g} dt = {max_gap_steps * dt:g} s of each other")
    deviation = float(np.max(np.abs(periods - dt))) if periods.size else 0.0
    gaps = [(float(t_y[i]), float(t_y[i + 1])) for i in cuts]
    return pieces, Resampling(dt, median, deviation, not on_grid, len(pieces), gaps, dups, held)


def segments(pieces: List[UniformPiece], steps: int) -> List[UniformPiece]:
    """
    Consecutive, non-overlapping segments of ``steps`` samples from each piece.

    A piece shorter than ``steps`` gives no segment. Each segment keeps its absolute
    stamps; callers re-origin time as the observer does (``t - t[0]``).
    """
    out: List[UniformPiece] = []
    for piece in pieces:
        for start in range(0, piece.t.shape[0] - steps + 1, steps):
            sl = slice(start, start + steps)
            out.append(UniformPiece(piece.t[sl], piece.y[sl], piece.u[sl],
                                    None if piece.x is None else piece.x[sl]))
    return out
