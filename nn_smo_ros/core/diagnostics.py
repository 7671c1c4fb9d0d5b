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
What an observer reports about itself: counters, timings and a status (ROS-free).

``observer_node`` and ``fleet_observer_node`` keep their statistics in
:class:`EstimatorStatistics` and build a :class:`StatusReport`, which the nodes turn into
``/diagnostics`` (``diagnostic_msgs/DiagnosticArray``); :class:`RejectLog` throttles the
warnings about skipped messages per topic and reason.
"""
from __future__ import annotations

import time
from collections import Counter, deque
from dataclasses import dataclass, field
from typing import Callable, Dict, List, Optional, Tuple

import numpy as np

from .errors import REJECT_REASONS

#: Status levels, as ``diagnostic_msgs/DiagnosticStatus`` numbers them.
OK, WARN, ERROR = 0, 1, 2


@dataclass
class StatusReport:
    """One status: its level (OK/WARN/ERROR), a one-line message and key/value details."""

    level: int
    message: str
    values: Dict[str, str] = field(default_factory=dict)

    @classmethod
    def of(cls, errors: List[str], warnings: List[str], ok_message: str,
           values: Dict[str, str]) -> "StatusReport":
        """
        Build a report from errors and warnings.

        ERROR if there are errors, WARN if warnings, else OK with ``ok_message``; the message
        lists the errors, then the warnings.
        """
        problems = errors + warnings
        level = ERROR if errors else WARN if warnings else OK
        return cls(level, "; ".join(problems) if problems else ok_message, values)


class EstimatorStatistics:
    """
    Counters and per-tick compute times of an observer (one plant or a fleet).

    ``clock`` gives seconds (monotonic); rates and "since the last report" figures are
    taken between two calls of :meth:`since_last_report`.
    """

    def __init__(self, clock: Callable[[], float] = time.monotonic) -> None:
        self.clock = clock
        self.accepted = 0
        self.rejected = Counter({r: 0 for r in REJECT_REASONS})
        self.events = Counter()           # Update.event other than ok/first, per kind
        self.qos_incompatible = Counter()  # per topic (the nodes' QoS event callbacks)
        self.tick_us: deque = deque(maxlen=2000)
        self._accepted_at_report = 0
        self._events_at_report: Counter = Counter()
        self._report_time = clock()

    def tick(self, started: float) -> None:
        """One tick's compute time, from ``started`` (``time.perf_counter()``) to now."""
        self.tick_us.append((time.perf_counter() - started) * 1e6)

    def since_last_report(self) -> Tuple[float, float, Counter]:
        """``(period s, accepted per s, events)`` since the previous call."""
        now = self.clock()
        period = max(now - self._report_time, 1e-9)
        rate = (self.accepted - self._accepted_at_report) / period
        recent = self.events - self._events_at_report
        self._accepted_at_report, self._report_time = self.accepted, now
        self._events_at_report = Counter(self.events)
        return period, rate, recent

    def values(self) -> Dict[str, str]:
        """
        Return the shared details.

        Compute time per tick (median, p99, max in us), accepted, rejected per reason, events
        per kind, incompatible QoS per topic.
        """
        ticks = np.asarray(self.tick_us) if self.tick_us else np.asarray([np.nan])
        return {
            "tick_compute_us_median": f"{np.median(ticks):.1f}",
            "tick_compute_us_p99": f"{np.percentile(ticks, 99):.1f}",
            "tick_compute_us_max": f"{np.max(ticks):.1f}",
            "accepted": str(self.accepted),
            "rejected_total": str(sum(self.rejected.values())),
            **{f"rejected.{k}": str(v) for k, v in sorted(self.rejected.items())},
            **{f"event.{k}": str(v) for k, v in sorted(self.events.items())},
            "qos_incompatible_total": str(sum(self.qos_incompatible.values())),
            **{f"qos_incompatible.{k}": str(v)
               for k, v in sorted(self.qos_incompatible.items())},
        }


class RejectLog:
    """
    Throttles the warnings about skipped messages per (topic, reason).

    Counts the ones not logged (a per-call-site throttle would let one NaN a second hide
    every other reason).
    """

    def __init__(self, period: float = 1.0, clock: Callable[[], float] = time.monotonic):
        self.period = period
        self.clock = clock
        self._logged: Dict[Tuple[str, str], Tuple[float, int]] = {}

    def message(self, topic: str, reason: str, detail: str) -> Optional[str]:
        """Return the warning to log for this skipped message, or None while throttled."""
        now = self.clock()
        last, quiet = self._logged.get((topic, reason), (-1e9, 0))
        if now - last < self.period:
            self._logged[(topic, reason)] = (last, quiet + 1)
            return None
        self._logged[(topic, reason)] = (now, 0)
        more = f" (and {quiet} more since the last such warning)" if quiet else ""
        return f"skipped a message on {topic} ({reason}): {detail}{more}"


class ObserverStatus:
    """
    The figures and status report of one observed plant.

    Its figures beyond :class:`EstimatorStatistics`, and its status report (what
    ``observer_node`` publishes on ``/diagnostics``).

    Parameters
    ----------
    stats : the observer's shared counters
    dropout : its :class:`~.dropout.DropoutPrediction`
    queue : its :class:`~.online.MeasurementQueue`
    topics : the input topics, for rejections per topic
    stale_after : s without a measurement before the status says stale
    publishers : its :class:`~.online.PublisherPolicy` (several publishers on an input
        topic are an ERROR where it is exclusive, else a WARN)

    """

    def __init__(self, stats: EstimatorStatistics, dropout, queue, topics: List[str],
                 stale_after: float, publishers,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.stats, self.dropout, self.queue = stats, dropout, queue
        self.stale_after, self.publishers, self.clock = stale_after, publishers, clock
        self.rejected_on = Counter({t: 0 for t in topics})
        self.gap_predicted_steps = 0   # open-loop steps that bridged gaps inside update()
        self.missed_samples = 0        # sensor periods with no accepted measurement (stamps)
        self.saturated_estimates = 0   # estimates held on an observer.estimate_* bound
        self.last_error_norm = float("nan")
        self.last_measurement: Optional[float] = None  # clock s
        self._expired_at_report = 0
        self.reject_log = RejectLog(clock=clock)

    def rejected(self, reason: str, detail: str, topic: str) -> Optional[str]:
        """
        Count a message on ``topic`` refused for ``reason``.

        Returns the warning to log, throttled per (topic, reason) by :class:`RejectLog`, or
        None.
        """
        self.stats.rejected[reason] += 1
        self.rejected_on[topic] += 1
        return self.reject_log.message(topic, reason, detail)

    def measured(self, update, at_bound: bool) -> Optional[str]:
        """
        Count an accepted measurement's :class:`~.online.Update`.

        ``at_bound``: the estimate is held on a saturation bound. Returns the warning to log
        for an event other than 'ok' and 'first' (a gap, a reset), or None.
        """
        self.stats.accepted += 1
        self.missed_samples += update.missed_samples  # accepted + missed spans the record
        self.gap_predicted_steps += update.predicted_steps
        self.saturated_estimates += bool(at_bound)
        self.last_error_norm = float(np.linalg.norm(update.s))
        self.last_measurement = self.clock()
        if update.event in ("ok", "first"):
            return None
        self.stats.events[update.event] += 1
        return update.describe()

    def report(self, endpoints: Dict[str, str], model_state: Optional[str],
               info: Dict[str, str]) -> StatusReport:
        """
        Report the status now.

        ``endpoints``: ``subscribers.<topic>`` / ``publishers.<topic>`` counts as the node
        sees them; ``model_state``: the model file's (None without one); ``info``: model,
        plant, mode and backend lines. The publishers on each input topic, and who they are,
        come from the :class:`~.online.PublisherPolicy`.
        """
        period, rate, recent = self.stats.since_last_report()
        age = None if self.last_measurement is None else self.clock() - self.last_measurement
        dropout = self.dropout
        warnings, errors = [], []
        if age is None:
            warnings.append("stale: no measurements")
        elif age > self.stale_after:
            warnings.append(f"stale: no measurement for {age:.2f} s" + (
                ", predicting open loop" if dropout.active
                else ", prediction stopped at observer.max_gap" if dropout.stopped else ""))
        if model_state not in (None, "unchanged"):
            warnings.append(f"model file {model_state}; still using the loaded model")
        if self.stats.qos_incompatible:
            warnings.append("incompatible QoS on "
                            + ", ".join(sorted(self.stats.qos_incompatible)))
        exclusive = self.publishers.exclusive
        for topic, count in sorted(self.publishers.count.items()):
            if count > 1:
                (errors if exclusive else warnings).append(
                    f"{count} publishers on {topic} ({self.publishers.names(topic)})"
                    + (": its messages refused" if exclusive else ""))
        # Resets and divergences since the last report: an estimate that was thrown away.
        if recent["diverged_reset"]:
            errors.append(f"{recent['diverged_reset']} diverged estimate(s) reset in the last "
                          f"{period:.1f} s")
        resets = {k: v for k, v in recent.items()
                  if k.endswith("_reset") and k != "diverged_reset"}
        if resets:
            warnings.append("re-initialised in the last period: " + ", ".join(
                f"{k} {v}" for k, v in sorted(resets.items())))
        expired = self.queue.input_wait_expired - self._expired_at_report
        self._expired_at_report = self.queue.input_wait_expired
        if expired:
            warnings.append(f"{expired} measurement(s) used without the input of their stamp "
                            f"after observer.input_wait = {self.queue.input_wait} s")
        values = {
            "update_rate_hz": f"{rate:.2f}",
            "last_output_error_norm": f"{self.last_error_norm:.6g}",
            **self.stats.values(),
            **{f"rejected_on.{k}": str(v) for k, v in sorted(self.rejected_on.items())},
            "seconds_since_measurement": "never" if age is None else f"{age:.3f}",
            "predicting": "true" if dropout.active else "false",
            "predicted_ticks": str(dropout.predicted_ticks),
            "gap_predicted_steps": str(self.gap_predicted_steps),
            "missed_samples": str(self.missed_samples),
            "saturated_estimates": str(self.saturated_estimates),
            "input_wait_expired": str(self.queue.input_wait_expired),
            "inputs_late": str(self.queue.inputs_late),
            "stamps_held": str(len(self.queue.gate.pending)),
            # Matched endpoints as the node sees them: a replay or a test can wait until
            # the observer itself has matched its readers and its sensor.
            **endpoints,
            "ready": "true",  # subscribed, model loaded and checked, publishers advertised
            **info,
            **({"model_file": model_state} if model_state is not None else {}),
        }
        return StatusReport.of(errors, warnings, "estimating", values)


def fleet_report(stats: EstimatorStatistics, namespaces: List[str], last_arrival: np.ndarray,
                 stale_after: float, batch_sizes, backend: str) -> StatusReport:
    """
    Return the status of a fleet (``fleet_observer_node``).

    WARN while any plant is stale (no measurement for ``stale_after`` s by
    ``last_arrival``, clock s per plant, NaN: never).
    """
    now = stats.clock()
    stale = [ns for ns, t in zip(namespaces, last_arrival)
             if not np.isfinite(t) or now - t > stale_after]
    values = {
        "plants": str(len(namespaces)),
        "stale_plants": str(len(stale)),
        "stale_examples": ", ".join(stale[:10]),
        **stats.values(),
        "batch_size_mean": f"{np.mean(batch_sizes) if len(batch_sizes) else 0:.1f}",
        "step_backend": backend,
    }
    warnings = ([f"stale: {len(stale)} of {len(namespaces)} plants without measurements"]
                if stale else [])
    return StatusReport.of([], warnings, f"estimating {len(namespaces)} plants", values)
