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
Sensor dropouts: open-loop estimates while no measurement arrives.

After ``predict_after`` s without a measurement (on the caller's clock), the estimate at
the last whole model step is predicted open loop from the last one
(:meth:`~.online.OnlineObserver.preview`, which never touches the filter), up to the
observer's ``max_gap``; the next measurement ends the dropout.
"""
from __future__ import annotations

from typing import Optional, Tuple

from .online import OnlineObserver, Preview


class DropoutPrediction:
    """
    The dropout state of one observed plant.

    Parameters
    ----------
    online : the plant's on-line observer (its time base and ``preview``)
    predict_after : s without a measurement before predicting (> 0)

    """

    def __init__(self, online: OnlineObserver, predict_after: float) -> None:
        self.online = online
        self.predict_after = predict_after
        self.predicted_ticks = 0        # predictions published, all dropouts together
        self.last_measurement_ns: Optional[int] = None  # caller's clock at the last one
        self.steps = 0                  # model steps of the last prediction in this dropout
        self.predicting = False
        self.stopped = False            # max_gap reached or the prediction diverged

    @property
    def active(self) -> bool:
        """Return True while predicted estimates are being published."""
        return self.predicting and not self.stopped

    def measured(self, now_ns: int, stamp_ns: Optional[int] = None) -> Optional[str]:
        """
        Note a measurement used at ``now_ns``, stamped ``stamp_ns`` (both on the caller's clock).

        The gap is counted from the later of the two. A stamp ahead of the clock shows that
        the clock lags the measurement stream: with ``use_sim_time`` the ``/clock`` topic
        can be delivered after the measurements it stamps, and counting from the arrival
        would then see a gap that the stream does not have. Returns the message to log if
        it ended a dropout.
        """
        if stamp_ns is not None:
            now_ns = max(now_ns, stamp_ns)
        message = None
        if self.predicting:
            gap = (now_ns - self.last_measurement_ns) * 1e-9
            message = (f"measurements resumed after {gap:.2f} s ({self.steps} steps "
                       "predicted open loop)")
        self.last_measurement_ns = now_ns
        self.steps = 0
        self.predicting = self.stopped = False
        return message

    def due(self, now_ns: int) -> Tuple[Optional[Preview], Optional[str]]:
        """
        Return what is due at ``now_ns``.

        The prediction to publish (a new whole step, else None) and a warning to log when a
        dropout starts or its prediction stops.
        """
        if self.last_measurement_ns is None or self.online.t_last is None:
            return None, None
        elapsed = (now_ns - self.last_measurement_ns) * 1e-9
        if elapsed <= self.predict_after:
            return None, None
        preview = self.online.preview(self.online.t_last + elapsed)
        if preview is None:
            if not self.active:
                return None, None
            self.stopped = True
            why = (f"after observer.max_gap = {self.online.max_gap} s"
                   if elapsed > self.online.max_gap else "the prediction diverged")
            return None, (f"no measurement for {elapsed:.2f} s: stopped predicting, {why} "
                          f"({self.steps} steps predicted)")
        if preview.steps <= self.steps:
            return None, None  # this step is out already
        self.steps = preview.steps
        self.predicted_ticks += 1
        warning = None
        if not self.predicting:
            self.predicting = True
            warning = (f"no measurement for {elapsed:.2f} s after t = "
                       f"{self.online.t_last:.3f} s: predicting open loop")
        return preview, warning

    def reset(self) -> None:
        """
        Note that the estimate was re-initialised.

        No time base, no prediction until a measurement.
        """
        self.last_measurement_ns = None
        self.predicting = self.stopped = False
