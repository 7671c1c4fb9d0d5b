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
The observer run online, one measurement at a time (what the observer node wraps).

:class:`OnlineObserver` keeps the estimate, the held input and the time base, and decides
what each new measurement means: a normal step, a gap to bridge by prediction, a jump back
in time to re-initialise from, or a message to refuse. It never lets a bad message touch
the estimate, and resets a diverged estimate to ``xhat0``.

Each step runs on the NumPy fast path (:mod:`.fast_path`) when it agrees with the torch
observer to 1e-6, otherwise through torch; ``backend`` says which.
"""
from __future__ import annotations

import bisect
import copy
import math
from collections import deque
from dataclasses import dataclass
from typing import Any, Callable, Dict, List, Optional, Tuple

import numpy as np
import torch

from .baselines import KalmanFilter
from .errors import Rejected
from .fast_filter import FloatFilterStep, fast_filter
from .fast_path import (FastPathUnavailable, NumpyObserver, NumpyPlant, fast_observer,
                        row_diverged)
from .observer import Observer


@dataclass
class Update:
    """
    What one accepted measurement produced.

    ``xhat`` (n,) is the estimate at the measurement's time ``t`` (s), ``yhat`` (m,) its
    output and ``s`` (m,) the output error ``y - yhat``; ``event`` is 'ok', 'first',
    'gap_predicted', 'gap_reset', 'time_jump_reset' or 'diverged_reset'; ``predicted_steps``
    counts open-loop steps used to bridge a gap; ``missed_samples`` the sensor periods
    between the previous accepted stamp and this one (lost, dropped or never sent).
    """

    t: float
    xhat: np.ndarray
    yhat: np.ndarray
    s: np.ndarray
    event: str
    predicted_steps: int = 0
    missed_samples: int = 0
    #: A filter's updated estimate ``x̂(k|k)`` (n,), which has used ``y`` at ``t``, and its
    #: output (m,); None for the gain-network observers, whose ``xhat`` is ``x̂(k|k-1)``.
    filtered: Optional[np.ndarray] = None
    filtered_output: Optional[np.ndarray] = None

    def published(self) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """
        Return what a node publishes at ``t``: the best estimate there, its output, ``s``.

        The filtered estimate where there is one (a filter's), else ``xhat``; ``s`` is the
        innovation ``y - yhat`` either way (what the gain and the SMC term acted on).
        """
        if self.filtered is None:
            return self.xhat, self.yhat, self.s
        return self.filtered, self.filtered_output, self.s

    def describe(self) -> str:
        """Describe the event for a log: 'gap_predicted at t = 3.200 s (40 predicted steps)'."""
        steps = f" ({self.predicted_steps} predicted steps)" if self.predicted_steps else ""
        return f"{self.event} at t = {self.t:.3f} s{steps}"


@dataclass
class Preview:
    """
    An open-loop estimate while no measurement arrives (:meth:`OnlineObserver.preview`).

    ``xhat`` (n,) and ``yhat`` (m,) are at ``t`` (s, the sensor's time base) =
    ``t_last + steps * dt``, ``steps`` whole model steps after the last measurement.
    """

    t: float
    xhat: np.ndarray
    yhat: np.ndarray
    steps: int


@dataclass
class _PreviewState:
    """
    The preview copy: ``x`` (1, n) at ``t_last + k dt``.

    Grown from the filter's ``xhat`` (at ``t_last + dt``); dropped whenever the filter moves
    on.
    """

    k: int
    x: np.ndarray
    diverged: bool = False


class InputHold:
    """
    The plant input by stamp.

    The input in force at time ``t`` is the last one stamped at or before ``t`` (zero-order
    hold by stamp, as the simulator applies it).

    A measurement and the input of the same stamp travel on separate topics and may arrive
    in either order; holding "the last input received" instead put a spike of ``dt * B du``
    into the estimate at every input switch whose measurement came first. ``covers(t)``
    says whether the input in force at ``t`` is known for sure (an input stamped at or
    after ``t`` has arrived).

    Parameters
    ----------
    p : input dimension
    backward_reset : s; an input stamped this far behind the newest one starts a new time
        base (a restarted simulator, a looped bag): the older inputs are forgotten
    keep : inputs kept (the oldest are dropped; a few seconds at usual rates)

    """

    def __init__(self, p: int, backward_reset: float = 1.0, keep: int = 512) -> None:
        self.p = p
        self.backward_reset = float(backward_reset)
        self.keep = int(keep)
        self.stamps: List[float] = []
        self.values: List[np.ndarray] = []
        self.zero = np.zeros(p)

    def check(self, u) -> np.ndarray:
        """``u`` as a (p,) array, or :class:`Rejected` (wrong length, not finite)."""
        u = np.asarray(u, dtype=np.float64).reshape(-1)
        if u.shape[0] != self.p:
            raise Rejected("wrong_length", f"input has {u.shape[0]} values, expected p = {self.p}")
        if not np.isfinite(u).all():
            raise Rejected("non_finite", f"input {u.tolist()} is not finite")
        return u.copy()

    def add(self, u, t: Optional[float] = None) -> None:
        """
        Hold input ``u`` (p,) from stamp ``t`` (s) on.

        ``t`` None: from now on, for every later measurement whatever its stamp (an unstamped
        input replaces all others).
        """
        u = self.check(u)
        if t is None or not math.isfinite(t):
            self.stamps, self.values = [-math.inf], [u]
            return
        if self.stamps and t <= self.stamps[-1] - self.backward_reset:
            self.stamps, self.values = [], []
        i = bisect.bisect_left(self.stamps, t)
        if i < len(self.stamps) and self.stamps[i] == t:
            self.values[i] = u  # the same stamp again: the newer value wins
        else:
            self.stamps.insert(i, t)
            self.values.insert(i, u)
        if len(self.stamps) > 2 * self.keep:  # trimmed in blocks: amortised O(1)
            del self.stamps[:self.keep], self.values[:self.keep]

    @property
    def newest(self) -> Optional[float]:
        """Stamp (s) of the newest input, None before the first."""
        return self.stamps[-1] if self.stamps else None

    def covers(self, t: float) -> bool:
        """
        Return whether the input in force at ``t`` (s) is known.

        It is once one stamped at or after ``t`` has arrived (or inputs are unstamped).
        """
        return bool(self.stamps) and self.stamps[-1] >= t

    def at(self, t: float) -> np.ndarray:
        """
        Return the input (p,) in force at ``t`` (s).

        The last stamped at or before ``t``; before the first one the earliest known (zeros
        before any input).
        """
        if not self.stamps:
            return self.zero
        i = bisect.bisect_right(self.stamps, t) - 1
        return self.values[max(i, 0)]


class StampGate:
    """
    Keeps one outlier stamp from moving the time base.

    A measurement stamped far from the time base (``jump`` s or more ahead of the last
    accepted stamp, or ``backward_reset`` s or more behind it) is held, not used: it may
    be one corrupt stamp (a zero, a wrapped or far-future value, a clock glitch), or the
    first of a new time base (a restarted simulator, a looped bag) or the end of a dropout.
    Once ``confirm`` consecutive measurements agree with it (each after the previous, and
    each off the old base too: a lossy burst may drop many between two), they are released
    in order and the observer takes the new time base; a measurement that agrees with the
    old base instead makes the held ones outliers. Everything else passes straight through.

    Parameters
    ----------
    jump : s; forward gaps from this on need confirming (below it a gap is a dropout,
        bridged at once)
    backward_reset : s; backward steps from this on need confirming (smaller ones are
        refused by :class:`OnlineObserver` as ``stamp_backwards``)
    confirm : consecutive measurements that confirm a jump (1 = none: act at once)

    """

    def __init__(self, jump: float, backward_reset: float, confirm: int = 5) -> None:
        if confirm < 1:
            raise ValueError(f"confirm must be >= 1, got {confirm}")
        self.jump = float(jump)
        self.backward_reset = float(backward_reset)
        self.confirm = int(confirm)
        self.pending: List[Tuple[float, Any]] = []

    def _is_jump(self, base: float, t: float) -> bool:
        gap = t - base
        return gap >= self.jump or gap <= -self.backward_reset

    def offer(self, t: float, item: Any, base: Optional[float]) -> Tuple[List[Any], List[Any]]:
        """
        Offer measurement ``item`` stamped ``t`` (s), the time base being ``base``.

        ``base`` is the last accepted stamp (s), or None. Returns ``(to_use, outliers)``: items
        to use now, in stamp order, and held items found to be outliers.
        """
        if base is None or not self._is_jump(base, t):
            outliers = [i for _, i in self.pending]
            self.pending = []
            return [item], outliers
        outliers: List[Any] = []
        if self.pending and t <= self.pending[-1][0]:
            outliers = [i for _, i in self.pending]  # agrees with neither: a new candidate
            self.pending = []
        self.pending.append((t, item))
        if len(self.pending) >= self.confirm:
            confirmed = [i for _, i in self.pending]
            self.pending = []
            return confirmed, outliers
        return [], outliers


class PublisherPolicy:
    """
    What to do with several publishers on an input topic (``observer.publisher_policy``).

    With ``exclusive`` their messages are refused until one is left, else they are used and
    warned about (a second sensor or a stray node mixes into the estimate).

    ``matched`` takes the DDS matched-publisher counts; ``names(topic)`` says who they are.
    """

    def __init__(self, exclusive: bool, names: Callable[[str], str]) -> None:
        self.exclusive = exclusive
        self.names = names
        self.count: Dict[str, int] = {}  # resolved topic -> matched publishers

    def matched(self, topic: str, count: int) -> Optional[str]:
        """
        Note that the publishers on ``topic`` are now ``count``.

        Returns the warning to log, if any.
        """
        self.count[topic] = count
        if count <= 1:
            return None
        return (f"{count} publishers on {topic} ({self.names(topic)}): " + (
            "refusing its messages until one is left (observer.publisher_policy "
            "'exclusive')" if self.exclusive else
            "using every message; a second sensor or a stray node mixes into the "
            "estimate (observer.publisher_policy 'exclusive' refuses them)"))

    def refusal(self, topic: str) -> Optional[str]:
        """Why a message on ``topic`` is refused (``multiple_publishers``), or None."""
        count = self.count.get(topic, 0)
        if count > 1 and self.exclusive:
            return (f"{count} publishers on {topic} and observer.publisher_policy is "
                    "'exclusive'")
        return None


class MeasurementQueue:
    """
    The order in which measurements reach an :class:`OnlineObserver`.

    A measurement of a plant with inputs waits until the input in force at its stamp is
    known (:meth:`InputHold.covers`), ``input_wait`` s after it arrived and one more poll;
    then it is used with the input held at its stamp and counted in
    ``input_wait_expired``. The one more poll is for a starved process: when a node has
    been off the CPU for longer than the wait, the next callback may be a later
    measurement while the input it waits for sits, already received, next in the
    executor's queue; the first poll past the deadline marks the measurement due, and
    only a later one gives up on it. Before it gives up, ``take_pending_inputs`` (when
    given) is called: the caller hands over, through :meth:`hold_input` (``input`` with
    ``now`` None), every input that has arrived but not reached it yet (a node takes them
    from its subscription), so that a measurement is never used with the wrong input
    while the right one sits in a queue.
    Measurements leave in arrival order, through a :class:`StampGate`. ``use(t, y, item)``
    is called for each measurement to use, ``outlier(t, item, detail)`` for each the gate
    refused (``detail`` says why, for a log); ``now`` is a monotonic time (s) of the
    caller's.

    ``inputs_late`` counts inputs that came after a measurement of a later stamp had been
    used already (it was used with the input held before them).
    """

    def __init__(self, online: "OnlineObserver", gate: StampGate, input_wait: float,
                 use: Callable[[float, np.ndarray, Any], None],
                 outlier: Callable[[float, Any, str], None],
                 take_pending_inputs: Optional[Callable[[], None]] = None) -> None:
        self.online = online
        self.gate = gate
        self.input_wait = float(input_wait) if online.plant.p else 0.0
        self.use = use
        self.outlier = outlier
        self.take_pending_inputs = take_pending_inputs
        self.waiting: deque = deque()  # (t, y, item, arrived)
        self._due: Optional[Tuple[float, float]] = None  # (stamp, arrived) of a late head
        self.input_wait_expired = 0
        self.inputs_late = 0

    def measurement(self, t: float, y: np.ndarray, item: Any, now: float) -> None:
        """Take a measurement ``y`` (m,) stamped ``t`` (s) that arrived at ``now``."""
        self.waiting.append((t, y, item, now))
        self.poll(now)

    def input(self, u, t: float, now: Optional[float]) -> None:
        """
        Take an input ``u`` (p,) stamped ``t`` (s) that arrived at ``now`` (monotonic s).

        ``now`` None holds it without releasing anything (:meth:`hold_input`).
        :class:`Rejected` if it cannot be used.
        """
        self.hold_input(u, t)
        if now is not None:
            self.poll(now)

    def hold_input(self, u, t: float) -> None:
        """Hold input ``u`` (p,) stamped ``t`` (s) without releasing anything (:meth:`input`)."""
        last = self.online.t_last
        self.online.set_input(u, t)
        if last is not None and last - self.online.backward_reset < t < last:
            self.inputs_late += 1

    def reset(self) -> None:
        """Re-initialise the estimate; held stamps belonged to the old one and are dropped."""
        self.online.reset()
        self.gate.pending.clear()
        self._due = None

    def poll(self, now: float) -> None:
        """Release every measurement whose input is known or whose wait has run out."""
        while self.waiting:
            t, y, item, arrived = self.waiting[0]
            if self.input_wait > 0 and not self.online.inputs.covers(t):
                if now - arrived < self.input_wait:
                    return
                if self.take_pending_inputs is not None:
                    self.take_pending_inputs()  # the input may be received, not delivered
                    if self.online.inputs.covers(t):
                        continue
                if self._due != (t, arrived):  # past its wait: give the input one more poll
                    self._due = (t, arrived)
                    return
                self.input_wait_expired += 1
            self._due = None
            self.waiting.popleft()
            to_use, outliers = self.gate.offer(t, (t, y, item), self.online.t_last)
            for t_bad, _, bad in outliers:
                base = self.online.t_last
                self.outlier(t_bad, bad, (
                    f"stamp {t_bad:.6f} s is {'?' if base is None else f'{t_bad - base:+.3f}'}"
                    " s from the time base and the measurements after it did not confirm it "
                    "(observer.time_jump, observer.time_jump_confirm)"))
            for t_use, y_use, good in to_use:
                self.use(t_use, y_use, good)


class OnlineObserver:
    """
    Step an :class:`Observer` once per measurement.

    Parameters
    ----------
    observer : Observer, or a filter (:class:`.baselines.KalmanFilter`: the EKF, the UKF,
        the learned Riccati observer), whose covariance is then carried from tick to tick
        and reset with the estimate; its ``settings.dt`` is the nominal sampling period
    xhat0 : (n,) initial estimate, also used by resets
    max_gap : s; a gap up to this is bridged by open-loop prediction, a longer one is
        handled by ``gap_policy``
    gap_policy : 'predict' (bridge any gap, up to ``max_gap`` of prediction) or 'reset'
    backward_reset : s; a stamp this far (or more) behind the last one re-initialises
        (a bag played in a loop, a restarted simulator); a smaller step back is refused
    fast_path : try the NumPy fast path (:mod:`.fast_path`); it is used only if it agrees
        with ``observer`` (``fast_path_problem`` says why not, when it is not)

    """

    def __init__(self, observer: Observer, xhat0, max_gap: float = 5.0,
                 gap_policy: str = "predict", backward_reset: float = 1.0,
                 fast_path: bool = True) -> None:
        if gap_policy not in ("predict", "reset"):
            raise ValueError(f"gap_policy must be 'predict' or 'reset', got '{gap_policy}'")
        self.observer = observer
        self.plant = observer.plant
        self.dt = observer.settings.dt
        self.xhat0 = np.array(xhat0, dtype=np.float64).reshape(1, -1)
        if self.xhat0.shape[1] != self.plant.n:
            raise ValueError(f"xhat0 has {self.xhat0.shape[1]} entries; "
                             f"the plant has n = {self.plant.n}")
        self.max_gap = float(max_gap)
        self.gap_policy = gap_policy
        self.backward_reset = float(backward_reset)
        self.inputs = InputHold(self.plant.p, self.backward_reset)
        self.u = np.zeros(self.plant.p)  # the input of the last step
        self.fast_path_problem = "" if fast_path else "disabled"
        self.filter: Optional[FilterStepper] = None
        if isinstance(observer, KalmanFilter):
            self.stepper = self.filter = FilterStepper(observer, fast_path)
            self.fast_path_problem = self.filter.fast_problem
            fast_path = False  # the filter has its own (above)
        else:
            self.stepper = _TorchStepper(observer)
        if fast_path:
            try:
                self.stepper = fast_observer(observer)
            except FastPathUnavailable as err:
                self.fast_path_problem = str(err)
        self.backend = ("numpy" if isinstance(self.stepper, NumpyObserver)
                        or (self.filter is not None and self.filter.fast is not None)
                        else "torch")
        self.reset()

    def warm_up(self, steps: int = 3) -> None:
        """
        Run a few throw-away steps so that the first real tick is not the slow one.

        TorchScript optimises a module on its first calls.
        """
        y = self.stepper.plant.output(self.xhat0)
        for k in range(steps):
            self.stepper.step(self.xhat0, k * self.dt, self.u, y)
        self._reset_covariance()  # a filter's steps moved its P: the first real one starts at P0

    def reset(self) -> None:
        """Forget the estimate and the time base: the next measurement starts from ``xhat0``."""
        self.xhat = self.xhat0.copy()
        self._reset_covariance()
        self.t0: Optional[float] = None
        self.t_last: Optional[float] = None
        self._preview = None

    def _reset_covariance(self) -> None:
        if self.filter is not None:
            self.filter.reset_covariance()

    def set_input(self, u, t: Optional[float] = None) -> None:
        """
        Set input ``u`` (p,) in force from stamp ``t`` (s) on (:class:`InputHold`).

        ``t`` None: for every later measurement. :class:`Rejected` if it cannot be used.
        """
        self.inputs.add(u, t)

    def check_measurement(self, t: float, y: np.ndarray) -> None:
        """Raise :class:`Rejected` if ``y`` (m,) at ``t`` cannot be used; no state changes."""
        if y.shape != (self.plant.m,):
            raise Rejected("wrong_length",
                           f"measurement has {y.size} values, expected m = {self.plant.m}")
        if not (np.isfinite(y).all() and math.isfinite(t)):
            raise Rejected("non_finite", f"measurement {y.tolist()} at t = {t} is not finite")
        if self.t_last is not None:
            gap = t - self.t_last
            if gap == 0:
                raise Rejected("stamp_repeated", f"stamp {t:.6f} s repeats the previous one")
            if -self.backward_reset < gap < 0:
                raise Rejected("stamp_backwards",
                               f"stamp {t:.6f} s is {-gap:.6f} s before the previous one")
            if 0 < gap < 0.5 * self.dt:
                raise Rejected("stamp_too_close", f"stamp {t:.6f} s is only {gap:.2e} s after the "
                                                  f"previous one (model dt {self.dt} s)")

    def check_far_future(self, t: float, now: float, tolerance: float) -> None:
        """
        Raise :class:`Rejected` ('stamp_far_future') if stamp ``t`` is too far ahead of ``now``.

        Too far is more than ``tolerance`` (s) ahead of ``now`` (the receiving node's clock, s,
        same epoch), ``t`` being in s; no state changes.

        Accepted, such a stamp would become the time base: every good measurement after
        it would look backwards (refused, or a reset). ``tolerance <= 0`` disables the
        check; so does ``now <= 0`` (a node on ``use_sim_time`` before the first
        ``/clock`` has no time to compare with).
        """
        if tolerance <= 0 or now <= 0 or not math.isfinite(t):
            return
        ahead = t - now
        if ahead > tolerance:
            raise Rejected("stamp_far_future",
                           f"stamp {t:.6f} s is {ahead:.3f} s ahead of this node's clock "
                           f"({now:.6f} s), more than observer.future_tolerance = {tolerance} s "
                           "(a sensor clock set wrong, a corrupt stamp, or simulated time "
                           "without /clock and use_sim_time)")

    #: The preview copy (:meth:`preview`), None when there is none.
    _preview: Optional[_PreviewState] = None

    def preview(self, t: float) -> Optional[Preview]:
        """
        Return the open-loop estimate at sensor time ``t`` (s) while no measurement arrives.

        The filter's state is not touched.

        After a measurement at ``t_last`` the filter holds ``xhat`` at ``t_last + dt``; the
        preview is that state predicted open loop (the plant model with the held input)
        to the last whole step ``t_last + k dt <= t``: what :meth:`update` would publish
        for a measurement stamped there. A separate copy advances incrementally across
        calls (one prediction per new step, not ``k`` from scratch each call); it is
        discarded once the filter moves on (a measurement, a reset), and the next
        :meth:`update` bridges the gap from the last measured state as before.

        Returns None before the first measurement, before the first whole step, more
        than ``max_gap`` after the last measurement (prediction stops there), or once
        the prediction has diverged (non-finite or beyond the divergence bound).
        """
        if self.t_last is None or not math.isfinite(t):
            return None
        k = int(math.floor((t - self.t_last) / self.dt + 1e-9))
        if k < 1 or k * self.dt > self.max_gap + 1e-9:
            return None
        state = self._preview
        if state is None or k < state.k:
            state = _PreviewState(k=1, x=np.array(self.xhat, copy=True))
            self._preview = state
        while state.k < k and not state.diverged:  # the mean only: a filter's P stays
            state.x = self.stepper.open_loop(state.x, self.u)
            state.k += 1
            state.diverged = bool(self.stepper.diverged(state.x)[0])
        if state.diverged:
            return None
        yhat = self.stepper.plant.output(state.x)
        return Preview(t=self.t_last + k * self.dt, xhat=np.array(state.x[0], copy=True),
                       yhat=np.array(yhat[0], copy=True), steps=k)

    def update(self, t: float, y) -> Update:
        """Use measurement ``y`` (m,) taken at ``t`` (s); see :class:`Update`."""
        y = np.asarray(y, dtype=np.float64).reshape(-1)
        event, predicted, missed = self.prepare(t, y)
        return self.step_prepared(t, y, event, predicted, missed)

    def step_prepared(self, t: float, y: np.ndarray, event: str, predicted: int,
                      missed: int) -> Update:
        """
        Step this plant alone on ``y`` (m,) at ``t`` (s), after :meth:`prepare`; commit it.

        The second half of :meth:`update` for one plant (a fleet of filters steps each
        plant so, as each carries its own covariance).
        """
        yhat = self.stepper.plant.output(self.xhat)
        nxt = self.stepper.step(self.xhat, t - self.t0, self.u, y.reshape(1, -1), yhat)
        update = self.commit(t, y, yhat, nxt, event, predicted, missed=missed)
        if self.filter is not None:
            # fresh arrays every step: nothing to copy
            update.filtered = self.filter.filtered[0]
            update.filtered_output = self.filter.filtered_output[0]
        return update

    def prepare(self, t: float, y: np.ndarray) -> Tuple[str, int, int]:
        """
        Run the first half of :meth:`update`.

        Check ``y`` (m,) at ``t`` (s), classify it, bridge a gap by prediction or
        re-initialise; ``xhat`` is then the estimate at ``t``.

        Returns ``(event, predicted_steps, missed_samples)``. Raises :class:`Rejected` with
        nothing changed.
        (A fleet prepares many plants, steps them in one batch, then commits each.)
        """
        self.check_measurement(t, y)
        self.u = self.inputs.at(t)
        event, predicted, missed = "ok", 0, 0
        if self.t_last is None:
            event = "first"
        else:
            gap = t - self.t_last
            if gap <= -self.backward_reset:
                self.reset()
                event = "time_jump_reset"
            else:
                steps = int(round(gap / self.dt))
                # Sensor periods lost (an outlier stamp never gets here: StampGate; one
                # stamped 0 once made this 1.8e11).
                missed = max(steps - 1, 0)
                if steps > 1:
                    if gap > self.max_gap and self.gap_policy == "reset":
                        self.reset()
                        event = "gap_reset"
                    else:
                        predicted = min(steps - 1, int(self.max_gap / self.dt))
                        t_last = self.t_last
                        for k in range(1, predicted + 1):  # each step with its own input
                            self.xhat = self.stepper.predict(self.xhat,
                                                             self.inputs.at(t_last + k * self.dt))
                        event = "gap_predicted"
        if predicted and bool(self.stepper.diverged(self.xhat)[0]):
            self.xhat = self.xhat0.copy()
            self._reset_covariance()
            event = "diverged_reset"
        if self.t0 is None:
            self.t0 = t
        return event, predicted, missed

    def commit(self, t: float, y: np.ndarray, yhat: np.ndarray, nxt: np.ndarray, event: str,
               predicted: int, diverged: Optional[bool] = None, missed: int = 0) -> Update:
        """
        Run the second half of :meth:`update`.

        Take the stepped estimate ``nxt`` (1, n) for ``t + dt`` (reset to ``xhat0`` if it
        diverged; ``diverged`` may be given when the caller checked a whole batch) and report
        the estimate at ``t`` with ``yhat`` (1, m).
        """
        if diverged is None:
            diverged = bool(self.stepper.diverged(nxt)[0])
        if diverged:
            nxt = self.xhat0.copy()
            self._reset_covariance()
            event = "diverged_reset"
        xhat = self.xhat
        self.xhat = nxt
        self.t_last = t
        self._preview = None  # the filter moved on: a preview starts again from here
        return Update(t=t, xhat=xhat[0].copy(), yhat=yhat[0].copy(), s=y - yhat[0],
                      event=event, predicted_steps=predicted, missed_samples=missed)


class _TorchStepper:
    """
    The torch :class:`Observer` behind the NumPy interface of :class:`NumpyObserver`.

    Used when the fast path is off or refused.
    """

    def __init__(self, observer: Observer) -> None:
        self.observer = observer
        self.plant = NumpyPlant(observer.plant)

    def step(self, xhat, t, u, y, yhat=None):
        with torch.inference_mode():
            return self.observer.step(torch.from_numpy(xhat), t, torch.from_numpy(u),
                                      torch.from_numpy(y),
                                      None if yhat is None else torch.from_numpy(yhat)).numpy()

    def predict(self, xhat, u):
        with torch.inference_mode():
            return self.observer.predict(torch.from_numpy(xhat), torch.from_numpy(u)).numpy()

    def open_loop(self, xhat, u):
        """:meth:`predict`: the estimate is the observer's only state (a preview's step)."""
        return self.predict(xhat, u)

    def diverged(self, xhat):
        return self.observer.diverged(torch.from_numpy(xhat)).numpy()


class FilterStepper:
    """
    A filter (:class:`.baselines.KalmanFilter`) stepped one measurement at a time.

    Unlike a gain-network observer, a filter has state besides its estimate: the
    covariance ``P`` (1, n, n), kept here. :meth:`step` is the filter's own
    :meth:`~.baselines.KalmanFilter.filter_step` (update with ``y_k``, then predict),
    the one the batched rollout runs, so online and offline agree to round-off;
    ``filtered`` then holds ``x̂(k|k)`` (1, n) and ``filtered_output`` its output (1, m).
    With ``fast`` the step runs on floats
    (:mod:`.fast_filter`) where the filter has a float step that agrees with it;
    ``fast_problem`` says why not, when it does not.
    """

    def __init__(self, filt: KalmanFilter, fast: bool = True) -> None:
        self.filter = filt
        filt.freeze()  # online nothing is learned: no autograd through the ticks
        self.plant = NumpyPlant(filt.plant)
        self.filtered: Optional[np.ndarray] = None
        self.filtered_output: Optional[np.ndarray] = None
        self.fast: Optional[FloatFilterStep] = None
        self.fast_problem = "disabled"
        if fast:
            try:
                self.fast = fast_filter(filt)
                self.fast_problem = ""
            except FastPathUnavailable as err:
                self.fast_problem = str(err)
        self.reset_covariance()

    def twin(self) -> "FilterStepper":
        """
        Return a stepper of the same filter with its own covariance, at ``P0``.

        The float step's constants (checked at load) are shared; only the state is not.
        """
        other = copy.copy(self)
        if self.fast is not None:
            other.fast = copy.copy(self.fast)
        other.filtered = other.filtered_output = None
        other.reset_covariance()
        return other

    @property
    def cov(self) -> torch.Tensor:
        """Return the covariance ``P`` (1, n, n) of the estimate the next step starts from."""
        if self.fast is not None:
            return torch.tensor([self.fast.cov], dtype=torch.float64)
        return self._cov

    def reset_covariance(self) -> None:
        """Start again from ``P0`` (with the estimate's reset)."""
        with torch.inference_mode():
            self._cov = self.filter.initial_covariance(
                torch.zeros(1, self.plant.n, dtype=torch.float64))
        if self.fast is not None:
            self.fast.cov = [row[:] for row in self.fast.p0]

    def _input(self, u) -> Optional[torch.Tensor]:
        return torch.from_numpy(np.asarray(u, dtype=np.float64).reshape(1, -1)) \
            if self.plant.p else None

    def step(self, xhat, t, u, y, yhat=None):
        """Use ``y`` (1, m) on ``xhat`` = x̂(k|k-1) (1, n); return x̂(k+1|k); keep P, x̂(k|k)."""
        if self.fast is not None:
            fast = self.fast
            post = fast.update(xhat[0].tolist(), float(y.reshape(-1)[0]),
                               None if yhat is None else float(yhat.reshape(-1)[0]))
            self.filtered = np.array([post])
            self.filtered_output = np.array([fast.model.output(post)])
            return np.array([fast.predict(post, fast.model.input_one(u)[1])])
        with torch.inference_mode():
            post, nxt, self._cov, _ = self.filter.filter_step(
                torch.from_numpy(xhat), self._cov, torch.from_numpy(y), self._input(u))
        self.filtered = post.numpy().copy()
        self.filtered_output = self.plant.output(self.filtered)
        return nxt.numpy().copy()

    def predict(self, xhat, u):
        """Bridge one step of a gap: the mean and ``P`` (which grows by ``Q dt``)."""
        if self.fast is not None:
            return np.array([self.fast.predict(xhat[0].tolist(),
                                               self.fast.model.input_one(u)[1])])
        with torch.inference_mode():
            nxt, self._cov = self.filter.predict(torch.from_numpy(xhat), self._cov,
                                                 self._input(u))
            return self.filter.bounds.apply(nxt).numpy().copy()

    def open_loop(self, xhat, u):
        """One step of the mean alone (a preview, which must not move ``P``)."""
        if self.fast is not None:
            model = self.fast.model
            return np.array([model.limit(model.flow(xhat[0].tolist(), model.input_one(u)[1]))])
        with torch.inference_mode():
            return self.filter.open_loop(torch.from_numpy(xhat), self._input(u)).numpy().copy()

    def diverged(self, xhat):
        """Per-row flag ``(B,)``: not finite or beyond the divergence bound."""
        bound = self.filter.settings.divergence_bound
        if xhat.shape[0] == 1:  # one plant: floats, not three NumPy reductions
            return np.array([row_diverged(xhat[0].tolist(), bound)])
        return ~np.isfinite(xhat).all(-1) | (np.abs(xhat) > bound).any(-1)
