"""The observer run online, one measurement at a time (what the observer node wraps).

:class:`OnlineObserver` keeps the estimate, the held input and the time base, and decides
what each new measurement means: a normal step, a gap to bridge by prediction, a jump back
in time to re-initialise from, or a message to refuse. It never lets a bad message touch
the estimate, and resets a diverged estimate to ``xhat0``.

Each step runs on the NumPy fast path (:mod:`.fast_path`) when it agrees with the torch
observer to 1e-6, otherwise through torch; ``backend`` says which.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np
import torch

from .fast_path import FastPathUnavailable, NumpyObserver, NumpyPlant, fast_observer
from .observer import Observer

#: Why a measurement or input was refused (counted by the node, shown in diagnostics).
REJECT_REASONS = ("non_finite", "wrong_length", "wrong_names", "stamp_repeated",
                  "stamp_backwards", "stamp_too_close", "stamp_far_future")


class Rejected(ValueError):
    """A measurement that was not used; ``reason`` is one of :data:`REJECT_REASONS`."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f"{reason}: {detail}")
        self.reason = reason
        self.detail = detail


@dataclass
class Update:
    """What one accepted measurement produced.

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


@dataclass
class Preview:
    """An open-loop estimate while no measurement arrives (:meth:`OnlineObserver.preview`).

    ``xhat`` (n,) and ``yhat`` (m,) are at ``t`` (s, the sensor's time base) =
    ``t_last + steps * dt``, ``steps`` whole model steps after the last measurement.
    """

    t: float
    xhat: np.ndarray
    yhat: np.ndarray
    steps: int


@dataclass
class _PreviewState:
    """The preview copy: ``x`` (1, n) at ``t_last + k dt``, grown from the filter's
    ``xhat`` (at ``t_last + dt``); dropped whenever the filter moves on."""

    k: int
    x: np.ndarray
    diverged: bool = False


class OnlineObserver:
    """Step an :class:`Observer` once per measurement.

    Parameters
    ----------
    observer : Observer (its ``settings.dt`` is the nominal sampling period)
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
            raise ValueError(f"xhat0 has {self.xhat0.shape[1]} entries; the plant has n = {self.plant.n}")
        self.max_gap = float(max_gap)
        self.gap_policy = gap_policy
        self.backward_reset = float(backward_reset)
        self.u = np.zeros(self.plant.p)
        self.fast_path_problem = "" if fast_path else "disabled"
        self.stepper = _TorchStepper(observer)
        if fast_path:
            try:
                self.stepper = fast_observer(observer)
            except FastPathUnavailable as err:
                self.fast_path_problem = str(err)
        self.backend = "numpy" if isinstance(self.stepper, NumpyObserver) else "torch"
        self.reset()

    def warm_up(self, steps: int = 3) -> None:
        """Run a few throw-away steps so that the first real tick is not the slow one
        (TorchScript optimises a module on its first calls)."""
        y = self.stepper.plant.output(self.xhat0)
        for k in range(steps):
            self.stepper.step(self.xhat0, k * self.dt, self.u, y)

    def reset(self) -> None:
        """Forget the estimate and the time base: the next measurement starts from ``xhat0``."""
        self.xhat = self.xhat0.copy()
        self.t0: Optional[float] = None
        self.t_last: Optional[float] = None
        self._preview = None

    def set_input(self, u) -> None:
        """Hold a new input ``(p,)`` until the next one (zero-order hold)."""
        u = np.asarray(u, dtype=np.float64).reshape(-1)
        if u.shape[0] != self.plant.p:
            raise Rejected("wrong_length", f"input has {u.shape[0]} values, expected p = {self.plant.p}")
        if not np.isfinite(u).all():
            raise Rejected("non_finite", f"input {u.tolist()} is not finite")
        self.u = u.copy()

    def check_measurement(self, t: float, y: np.ndarray) -> None:
        """Raise :class:`Rejected` if ``y`` (m,) at ``t`` cannot be used; no state changes."""
        if y.shape != (self.plant.m,):
            raise Rejected("wrong_length", f"measurement has {y.size} values, expected m = {self.plant.m}")
        if not (np.isfinite(y).all() and math.isfinite(t)):
            raise Rejected("non_finite", f"measurement {y.tolist()} at t = {t} is not finite")
        if self.t_last is not None:
            gap = t - self.t_last
            if gap == 0:
                raise Rejected("stamp_repeated", f"stamp {t:.6f} s repeats the previous one")
            if -self.backward_reset < gap < 0:
                raise Rejected("stamp_backwards", f"stamp {t:.6f} s is {-gap:.6f} s before the previous one")
            if 0 < gap < 0.5 * self.dt:
                raise Rejected("stamp_too_close", f"stamp {t:.6f} s is only {gap:.2e} s after the "
                                                  f"previous one (model dt {self.dt} s)")

    def check_far_future(self, t: float, now: float, tolerance: float) -> None:
        """Raise :class:`Rejected` ('stamp_far_future') if stamp ``t`` (s) is more than
        ``tolerance`` (s) ahead of ``now`` (the receiving node's clock, s, same epoch); no
        state changes.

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
        """Open-loop estimate at sensor time ``t`` (s) while no measurement arrives,
        without touching the filter's state.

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
        while state.k < k and not state.diverged:
            state.x = self.stepper.predict(state.x, self.u)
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
        yhat = self.stepper.plant.output(self.xhat)
        nxt = self.stepper.step(self.xhat, t - self.t0, self.u, y.reshape(1, -1), yhat)
        return self.commit(t, y, yhat, nxt, event, predicted, missed=missed)

    def prepare(self, t: float, y: np.ndarray) -> Tuple[str, int, int]:
        """First half of :meth:`update`: check ``y`` (m,) at ``t`` (s), classify it, bridge a
        gap by prediction or re-initialise; ``xhat`` is then the estimate at ``t``.

        Returns ``(event, predicted_steps, missed_samples)``. Raises :class:`Rejected` with
        nothing changed.
        (A fleet prepares many plants, steps them in one batch, then commits each.)
        """
        self.check_measurement(t, y)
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
                missed = max(steps - 1, 0)
                if steps > 1:
                    if gap > self.max_gap and self.gap_policy == "reset":
                        self.reset()
                        event = "gap_reset"
                    else:
                        predicted = min(steps - 1, int(self.max_gap / self.dt))
                        for _ in range(predicted):
                            self.xhat = self.stepper.predict(self.xhat, self.u)
                        event = "gap_predicted"
        if predicted and bool(self.stepper.diverged(self.xhat)[0]):
            self.xhat = self.xhat0.copy()
            event = "diverged_reset"
        if self.t0 is None:
            self.t0 = t
        return event, predicted, missed

    def commit(self, t: float, y: np.ndarray, yhat: np.ndarray, nxt: np.ndarray, event: str,
               predicted: int, diverged: Optional[bool] = None, missed: int = 0) -> Update:
        """Second half of :meth:`update`: take the stepped estimate ``nxt`` (1, n) for
        ``t + dt`` (reset to ``xhat0`` if it diverged; ``diverged`` may be given when the
        caller checked a whole batch) and report the estimate at ``t`` with ``yhat`` (1, m)."""
        if diverged is None:
            diverged = bool(self.stepper.diverged(nxt)[0])
        if diverged:
            nxt = self.xhat0.copy()
            event = "diverged_reset"
        xhat = self.xhat
        self.xhat = nxt
        self.t_last = t
        self._preview = None  # the filter moved on: a preview starts again from here
        return Update(t=t, xhat=xhat[0].copy(), yhat=yhat[0].copy(), s=y - yhat[0],
                      event=event, predicted_steps=predicted, missed_samples=missed)


class _TorchStepper:
    """The torch :class:`Observer` behind the NumPy interface of :class:`NumpyObserver`
    (used when the fast path is off or refused)."""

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

    def diverged(self, xhat):
        return self.observer.diverged(torch.from_numpy(xhat)).numpy()
