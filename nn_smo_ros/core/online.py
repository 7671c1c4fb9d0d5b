"""The observer run online, one measurement at a time (what the observer node wraps).

:class:`OnlineObserver` keeps the estimate, the held input and the time base, and decides
what each new measurement means: a normal step, a gap to bridge by prediction, a jump back
in time to re-initialise from, or a message to refuse. It never lets a bad message touch
the estimate, and resets a diverged estimate to ``xhat0``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np
import torch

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
    counts open-loop steps used to bridge a gap.
    """

    t: float
    xhat: np.ndarray
    yhat: np.ndarray
    s: np.ndarray
    event: str
    predicted_steps: int = 0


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
    """

    def __init__(self, observer: Observer, xhat0, max_gap: float = 5.0,
                 gap_policy: str = "predict", backward_reset: float = 1.0) -> None:
        if gap_policy not in ("predict", "reset"):
            raise ValueError(f"gap_policy must be 'predict' or 'reset', got '{gap_policy}'")
        self.observer = observer
        self.plant = observer.plant
        self.dt = observer.settings.dt
        self.xhat0 = torch.as_tensor(np.asarray(xhat0, dtype=np.float64)).reshape(1, -1)
        if self.xhat0.shape[1] != self.plant.n:
            raise ValueError(f"xhat0 has {self.xhat0.shape[1]} entries; the plant has n = {self.plant.n}")
        self.max_gap = float(max_gap)
        self.gap_policy = gap_policy
        self.backward_reset = float(backward_reset)
        self.u = torch.zeros(self.plant.p, dtype=torch.float64)
        self.reset()

    def warm_up(self, steps: int = 3) -> None:
        """Run a few throw-away steps so that the first real tick is not the slow one
        (TorchScript optimises a module on its first calls)."""
        y = self.plant.output(self.xhat0)
        with torch.inference_mode():
            for k in range(steps):
                self.observer.step(self.xhat0, k * self.dt, self.u, y)

    def reset(self) -> None:
        """Forget the estimate and the time base: the next measurement starts from ``xhat0``."""
        self.xhat = self.xhat0.clone()
        self.t0: Optional[float] = None
        self.t_last: Optional[float] = None

    def set_input(self, u) -> None:
        """Hold a new input ``(p,)`` until the next one (zero-order hold)."""
        u = np.asarray(u, dtype=np.float64).reshape(-1)
        if u.shape[0] != self.plant.p:
            raise Rejected("wrong_length", f"input has {u.shape[0]} values, expected p = {self.plant.p}")
        if not np.isfinite(u).all():
            raise Rejected("non_finite", f"input {u.tolist()} is not finite")
        self.u = torch.from_numpy(u.copy())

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

    def update(self, t: float, y) -> Update:
        """Use measurement ``y`` (m,) taken at ``t`` (s); see :class:`Update`."""
        y = np.asarray(y, dtype=np.float64).reshape(-1)
        self.check_measurement(t, y)
        event, predicted = "ok", 0
        if self.t_last is None:
            event = "first"
        else:
            gap = t - self.t_last
            if gap <= -self.backward_reset:
                self.reset()
                event = "time_jump_reset"
            else:
                steps = int(round(gap / self.dt))
                if steps > 1:
                    if gap > self.max_gap and self.gap_policy == "reset":
                        self.reset()
                        event = "gap_reset"
                    else:
                        predicted = min(steps - 1, int(self.max_gap / self.dt))
                        with torch.inference_mode():
                            for _ in range(predicted):
                                self.xhat = self.observer.predict(self.xhat, self.u)
                        event = "gap_predicted"
        if predicted and bool(self.observer.diverged(self.xhat)[0]):
            self.xhat = self.xhat0.clone()
            event = "diverged_reset"
        if self.t0 is None:
            self.t0 = t
        y_t = torch.from_numpy(y.copy()).reshape(1, -1)
        with torch.inference_mode():
            xhat = self.xhat
            yhat = self.plant.output(xhat)
            nxt = self.observer.step(xhat, t - self.t0, self.u, y_t, yhat)
            if bool(self.observer.diverged(nxt)[0]):
                nxt = self.xhat0.clone()
                event = "diverged_reset"
        self.xhat = nxt
        self.t_last = t
        return Update(t=t, xhat=xhat[0].numpy().copy(), yhat=yhat[0].numpy().copy(),
                      s=(y_t - yhat)[0].numpy().copy(), event=event, predicted_steps=predicted)
