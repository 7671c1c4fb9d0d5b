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

A fleet holds one :class:`~.online.OnlineObserver` per plant for the per-plant decisions
(checks, time base, gaps, time jumps, resets: the same code as a single observer), and
steps every plant that has a new measurement in one call of the batched NumPy step
(:class:`~.fast_path.NumpyObserver`), so that the cost per plant falls as the fleet grows.
"""
from __future__ import annotations

import copy
from collections import defaultdict
from typing import List, Sequence, Tuple, Union

import numpy as np

from .fast_path import NumpyObserver
from .observer import Observer
from .online import OnlineObserver, Rejected, Update

#: One measurement for the fleet: (plant index, stamp in s, values (m,)).
Measurement = Tuple[int, float, np.ndarray]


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
            if first.filter is not None:  # its own covariance
                plant.stepper = plant.filter = first.filter.twin()
            plant.reset()
            self.plants.append(plant)
        self.filters = first.filter is not None
        self.stepper = first.stepper
        self.backend = first.backend
        self.dt = first.dt

    def __len__(self) -> int:
        return len(self.plants)

    def set_input(self, index: int, u) -> None:
        """Hold input ``u`` (p,) for plant ``index``; :class:`Rejected` if it is bad."""
        self.plants[index].set_input(u)

    def reset(self, index: int) -> None:
        """Re-initialise plant ``index`` to ``xhat0``."""
        self.plants[index].reset()

    def update(self, measurements: Sequence[Measurement]) -> List[Union[Update, Rejected]]:
        """
        Use a batch of measurements; one result per measurement, in order.

        A plant may appear more than once (several samples since the last tick): its
        samples are taken in order, one batched step per round.
        """
        results: List[Union[Update, Rejected, None]] = [None] * len(measurements)
        rounds = defaultdict(list)  # round -> positions; a plant's k-th sample in round k
        seen = defaultdict(int)
        for pos, (index, _, _) in enumerate(measurements):
            rounds[seen[index]].append(pos)
            seen[index] += 1
        for r in sorted(rounds):
            self._round(measurements, rounds[r], results)
        return results  # type: ignore[return-value]

    def _round(self, measurements, positions, results) -> None:
        ready = []
        for pos in positions:
            index, t, y = measurements[pos]
            plant = self.plants[index]
            y = np.asarray(y, dtype=np.float64).reshape(-1)
            try:
                event, predicted, missed = plant.prepare(t, y)
            except Rejected as rejected:
                results[pos] = rejected
                continue
            ready.append((pos, plant, t, y, event, predicted, missed))
        if not ready:
            return
        if self.filters:  # each plant its own covariance: stepped alone
            for pos, plant, t, y, event, predicted, missed in ready:
                results[pos] = plant.step_prepared(t, y, event, predicted, missed)
            return
        if not isinstance(self.stepper, NumpyObserver):  # torch fallback: row by row
            for pos, plant, t, y, event, predicted, missed in ready:
                yhat = self.stepper.plant.output(plant.xhat)
                nxt = self.stepper.step(plant.xhat, t - plant.t0, plant.u, y.reshape(1, -1), yhat)
                results[pos] = plant.commit(t, y, yhat, nxt, event, predicted, missed=missed)
            return
        plants = [entry[1] for entry in ready]
        xhat = np.concatenate([p.xhat for p in plants])                      # (k, n)
        times = np.array([entry[2] - p.t0 for entry, p in zip(ready, plants)])  # (k,)
        inputs = np.stack([p.u for p in plants])                              # (k, p)
        outputs = np.stack([entry[3] for entry in ready])                     # (k, m)
        yhat = self.stepper.plant.output(xhat)
        nxt = self.stepper.step(xhat, times, inputs, outputs, yhat)
        diverged = self.stepper.diverged(nxt)
        for j, (pos, plant, t, y, event, predicted, missed) in enumerate(ready):
            results[pos] = plant.commit(t, y, yhat[j:j + 1], nxt[j:j + 1], event, predicted,
                                        bool(diverged[j]), missed)
