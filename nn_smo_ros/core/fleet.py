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
Many plants of one system observed together: one batched observer step per tick.

The fleet keeps every plant's estimate and time base in arrays over plants (``xhat``
(N, n), ``t0`` and ``t_last`` (N,), NaN before the first measurement), so that a tick of
ordinary measurements is a few array operations and one call of the batched NumPy step
(:class:`~.fast_path.NumpyObserver`), whatever the number of plants: the per-plant Python
of a loop over plants cost more than the step itself at a thousand plants.

The decisions are :class:`~.online.OnlineObserver`'s, and it still makes the rare ones:
each plant has one, which holds its inputs (and a filter's covariance); a measurement that
is refused, bridges a gap or jumps back in time is handed to it, with the plant's state
loaded from the arrays and stored back, so that the fleet and a single observer agree to
round-off (``test_fleet``). A filter's plants carry a covariance each and are stepped
alone, on their float step where they have one.
"""
from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from .fast_path import NumpyObserver
from .observer import Observer
from .online import OnlineObserver, Rejected, Update

#: One measurement for the fleet: (plant index, stamp in s, values (m,)).
Measurement = Tuple[int, float, np.ndarray]

#: The events of :class:`~.online.Update`, by code (:attr:`FleetUpdate.event`).
EVENTS = ("ok", "first", "gap_predicted", "gap_reset", "time_jump_reset", "diverged_reset")
_CODE = {name: code for code, name in enumerate(EVENTS)}
_OK, _FIRST, _DIVERGED = _CODE["ok"], _CODE["first"], _CODE["diverged_reset"]

#: Batches of fewer measurements are stepped plant by plant (each on the one-plant float
#: step): the array bookkeeping's fixed cost, some seventy NumPy calls, is more than three
#: float steps (benchmarks/fleet.py; 180 µs against 66 µs a plant on the 2-core CI machine).
BATCH_FROM = 4


@dataclass
class FleetUpdate:
    """
    What a batch of ``k`` measurements produced, row ``j`` for the ``j``-th measurement.

    ``accepted`` (k,) says which were used; the rows of the others hold NaN and their
    reasons are in ``rejected`` (position -> :class:`Rejected`). ``xhat`` (k, n), ``yhat``
    (k, m), ``s`` (k, m), ``event`` (k,) codes into :data:`EVENTS`, ``predicted_steps`` and
    ``missed_samples`` (k,) are :class:`~.online.Update`'s fields by row; ``filtered``
    (k, n) and ``filtered_output`` (k, m) a filter's ``x̂(k|k)``, else None.
    """

    t: np.ndarray
    accepted: np.ndarray
    xhat: np.ndarray
    yhat: np.ndarray
    s: np.ndarray
    event: np.ndarray
    predicted_steps: np.ndarray
    missed_samples: np.ndarray
    rejected: Dict[int, Rejected] = field(default_factory=dict)
    filtered: Optional[np.ndarray] = None
    filtered_output: Optional[np.ndarray] = None

    def published(self, j: int) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return what a node publishes for row ``j`` (:meth:`.online.Update.published`)."""
        if self.filtered is None:
            return self.xhat[j], self.yhat[j], self.s[j]
        return self.filtered[j], self.filtered_output[j], self.s[j]

    def event_counts(self) -> Dict[str, int]:
        """Count the accepted rows by event, for the events that occurred."""
        counts = np.bincount(self.event[self.accepted], minlength=len(EVENTS))
        return {EVENTS[c]: int(counts[c]) for c in np.flatnonzero(counts)}

    def row(self, j: int) -> Union[Update, Rejected]:
        """Return row ``j`` as one :class:`~.online.Update` (or its :class:`Rejected`)."""
        if not self.accepted[j]:
            return self.rejected[j]
        filtered = None if self.filtered is None else self.filtered[j]
        output = None if self.filtered is None else self.filtered_output[j]
        return Update(t=float(self.t[j]), xhat=self.xhat[j], yhat=self.yhat[j], s=self.s[j],
                      event=EVENTS[self.event[j]], predicted_steps=int(self.predicted_steps[j]),
                      missed_samples=int(self.missed_samples[j]), filtered=filtered,
                      filtered_output=output)


def _rounds(index: np.ndarray) -> np.ndarray:
    """Return each position's round (k,): a plant's r-th sample of the batch is in round r."""
    order = np.argsort(index, kind="stable")
    ranked = index[order]
    starts = np.flatnonzero(np.r_[True, ranked[1:] != ranked[:-1]])
    lengths = np.diff(np.r_[starts, index.size])
    rank = np.empty(index.size, dtype=np.int64)
    rank[order] = np.arange(index.size) - np.repeat(starts, lengths)
    return rank


class FleetObserver:
    """
    ``count`` plants of the same system, each with its own estimate and time base.

    Parameters
    ----------
    observer : Observer (shared: the plants have the same model and gain network), or a
        filter (:class:`.baselines.KalmanFilter`: each plant then carries its own
        covariance and is stepped alone, on its float step where it has one)
    xhat0 : (n,) initial estimate of every plant
    count : number of plants
    **online : the options of :class:`OnlineObserver` (max_gap, gap_policy, ...)

    """

    def __init__(self, observer: Observer, xhat0, count: int, **online) -> None:
        if count < 1:
            raise ValueError(f"a fleet needs at least one plant, got count = {count}")
        first = OnlineObserver(observer, xhat0, **online)  # checks the fast path once
        self.plants: List[OnlineObserver] = [first]
        for _ in range(count - 1):
            plant = copy.copy(first)
            plant.inputs = copy.deepcopy(first.inputs)  # its own
            if first.filter is not None:  # its own covariance
                plant.stepper = plant.filter = first.filter.twin()
            plant.reset()
            self.plants.append(plant)
        self.filters = first.filter is not None
        self.stepper = first.stepper
        self.backend = first.backend
        self.batched = not self.filters and isinstance(self.stepper, NumpyObserver)
        self.dt = first.dt
        self.backward_reset = first.backward_reset
        self.xhat0 = first.xhat0                              # (1, n)
        self.xhat = np.repeat(self.xhat0, count, axis=0)      # (N, n) estimate for the next
        self.t0 = np.full(count, np.nan)                      # (N,) s, NaN: no time base yet
        self.t_last = np.full(count, np.nan)                  # (N,) s, last accepted stamp
        self.u = np.zeros((count, first.plant.p))             # (N, p) input held

    def __len__(self) -> int:
        return len(self.plants)

    def set_input(self, index: int, u) -> None:
        """Hold input ``u`` (p,) for plant ``index``; :class:`Rejected` if it is bad."""
        self.plants[index].set_input(u)
        self.u[index] = self.plants[index].inputs.at(math.inf)

    def reset(self, index: int) -> None:
        """Re-initialise plant ``index`` to ``xhat0``."""
        self.plants[index].reset()
        self.xhat[index] = self.xhat0[0]
        self.t0[index] = self.t_last[index] = np.nan

    def _load(self, i: int) -> OnlineObserver:
        """Plant ``i``'s :class:`OnlineObserver` with its state from the arrays."""
        plant = self.plants[i]
        plant.xhat = self.xhat[i:i + 1].copy()
        plant.t0 = None if math.isnan(self.t0[i]) else float(self.t0[i])
        plant.t_last = None if math.isnan(self.t_last[i]) else float(self.t_last[i])
        return plant

    def _store(self, i: int, plant: OnlineObserver) -> None:
        self.xhat[i] = plant.xhat[0]
        self.t0[i] = np.nan if plant.t0 is None else plant.t0
        self.t_last[i] = np.nan if plant.t_last is None else plant.t_last

    def update(self, measurements: Sequence[Measurement]) -> List[Union[Update, Rejected]]:
        """
        Use a batch of measurements; one result per measurement, in order.

        A plant may appear more than once (several samples since the last tick): its
        samples are taken in order, one batched step per round (:meth:`update_batch`).
        """
        m = self.plants[0].plant.m
        results: List[Union[Update, Rejected, None]] = [None] * len(measurements)
        keep, index, stamps, values = [], [], [], []
        for pos, (i, t, y) in enumerate(measurements):
            y = np.asarray(y, dtype=np.float64).reshape(-1)
            if y.shape != (m,):
                try:
                    self.plants[i].check_measurement(float(t), y)
                except Rejected as rejected:
                    results[pos] = rejected
                    continue
            keep.append(pos)
            index.append(i)
            stamps.append(t)
            values.append(y)
        if keep:
            batch = self.update_batch(np.array(index, dtype=np.int64),
                                      np.array(stamps, dtype=np.float64), np.stack(values))
            for j, pos in enumerate(keep):
                results[pos] = batch.row(j)
        return results  # type: ignore[return-value]

    def update_batch(self, index: np.ndarray, t: np.ndarray, y: np.ndarray) -> FleetUpdate:
        """
        Use measurements ``y`` (k, m) of plants ``index`` (k,) stamped ``t`` (k,) s.

        Returns a :class:`FleetUpdate`, row ``j`` for measurement ``j``. A plant may appear
        more than once: its samples are taken in the order given, one round each.
        """
        index = np.asarray(index, dtype=np.int64)
        t = np.asarray(t, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        k, n = index.size, self.xhat.shape[1]
        m = y.shape[1] if y.ndim == 2 else 0
        if y.shape != (k, self.plants[0].plant.m) or t.shape != (k,):
            raise ValueError(f"update_batch takes index (k,), t (k,) and y (k, m = "
                             f"{self.plants[0].plant.m}); got {index.shape}, {t.shape}, "
                             f"{y.shape}")
        if k and (index.min() < 0 or index.max() >= len(self.plants)):
            raise ValueError(f"plant index out of range 0..{len(self.plants) - 1}")
        out = FleetUpdate(t=t, accepted=np.zeros(k, dtype=bool), xhat=np.full((k, n), np.nan),
                          yhat=np.full((k, m), np.nan), s=np.full((k, m), np.nan),
                          event=np.zeros(k, dtype=np.int64),
                          predicted_steps=np.zeros(k, dtype=np.int64),
                          missed_samples=np.zeros(k, dtype=np.int64))
        if self.filters:
            out.filtered, out.filtered_output = np.full((k, n), np.nan), np.full((k, m), np.nan)
        if not self.batched or k < BATCH_FROM:  # in order: a plant's samples one by one
            for j in range(k):
                self._alone(int(index[j]), float(t[j]), y[j], j, out)
            return out
        rounds = _rounds(index)
        for r in range(int(rounds.max()) + 1):
            rows = np.flatnonzero(rounds == r)
            self._round(index[rows], t[rows], y[rows], rows, out)
        return out

    def _alone(self, i: int, t: float, y: np.ndarray, j: int, out: FleetUpdate) -> None:
        """Step plant ``i`` by itself (a filter's, the torch step, a small batch); row ``j``."""
        plant = self._load(i)
        try:
            update = plant.update(t, y)
        except Rejected as rejected:
            out.rejected[j] = rejected
            return
        self._store(i, plant)
        out.accepted[j] = True
        out.xhat[j], out.yhat[j], out.s[j] = update.xhat, update.yhat, update.s
        out.event[j] = _CODE[update.event]
        out.predicted_steps[j], out.missed_samples[j] = update.predicted_steps, \
            update.missed_samples
        if out.filtered is not None:
            out.filtered[j], out.filtered_output[j] = update.filtered, update.filtered_output

    def _round(self, index, t, y, rows, out: FleetUpdate) -> None:
        """One round: each plant at most once. Rows ``rows`` of ``out``."""
        t_last = self.t_last[index]
        gap = t - t_last
        started = ~np.isnan(t_last)
        # OnlineObserver.check_measurement's refusals, vectorised; a refused row is handed
        # to it for its reason and its message (rare)
        refused = ~(np.isfinite(y).all(axis=1) & np.isfinite(t))
        refused |= started & ((gap == 0) | ((gap > -self.backward_reset) & (gap < 0))
                              | ((gap > 0) & (gap < 0.5 * self.dt)))
        steps = np.rint(np.where(started, gap, 0.0) / self.dt)
        # a gap to bridge, or a jump back in time: OnlineObserver.prepare decides (rare)
        special = ~refused & started & ((gap <= -self.backward_reset) | (steps > 1))
        first = ~refused & ~started
        event = np.where(first, _FIRST, _OK)
        predicted = np.zeros(index.size, dtype=np.int64)
        missed = np.zeros(index.size, dtype=np.int64)
        for j in np.flatnonzero(refused | special):
            i = int(index[j])
            plant = self._load(i)
            try:
                if refused[j]:
                    plant.check_measurement(float(t[j]), y[j])
                    raise AssertionError(f"plant {i}: a refused row passed the check")
                event[j], predicted[j], missed[j] = self._prepared(plant, float(t[j]), y[j])
            except Rejected as rejected:
                out.rejected[int(rows[j])] = rejected
                refused[j] = True
                continue
            self._store(i, plant)
        use = ~refused
        if not use.any():
            return
        index, t, y, rows = index[use], t[use], y[use], rows[use]
        event, predicted, missed = event[use], predicted[use], missed[use]
        fresh = first[use]
        self.t0[index[fresh]] = t[fresh]
        xhat = self.xhat[index]                                          # (k, n) at t
        yhat = self.stepper.plant.output(xhat)
        nxt = self.stepper.step(xhat, t - self.t0[index], self.u[index], y, yhat)
        diverged = self.stepper.diverged(nxt)
        nxt[diverged] = self.xhat0[0]
        event[diverged] = _DIVERGED
        self.xhat[index] = nxt
        self.t_last[index] = t
        out.accepted[rows] = True
        out.xhat[rows], out.yhat[rows], out.s[rows] = xhat, yhat, y - yhat
        out.event[rows], out.predicted_steps[rows], out.missed_samples[rows] = \
            event, predicted, missed

    @staticmethod
    def _prepared(plant: OnlineObserver, t: float, y: np.ndarray) -> Tuple[int, int, int]:
        event, predicted, missed = plant.prepare(t, y)
        return _CODE[event], predicted, missed
