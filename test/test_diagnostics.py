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
What the observers report about themselves, without ROS.

Statistics, the status report, the reject throttle, the model-file watch and the
dropout prediction.
"""
import os

import numpy as np
import pytest

from nn_smo_ros.core import Observer, ObserverSettings, make_plant
from nn_smo_ros.core.diagnostics import (ERROR, OK, WARN, EstimatorStatistics, ObserverStatus,
                                         RejectLog, StatusReport, fleet_report)
from nn_smo_ros.core.dropout import DropoutPrediction
from nn_smo_ros.core.model_file import ModelFileWatch, sha256_of
from nn_smo_ros.core.online import MeasurementQueue, OnlineObserver, PublisherPolicy, StampGate

DT = 0.01


class Clock:
    """A clock the test moves by hand (seconds)."""

    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def _online(max_gap=0.5):
    plant = make_plant("reverse_duffing")
    return OnlineObserver(Observer(plant, ObserverSettings(dt=DT, mode="smc")), [0.5, -0.5],
                          max_gap=max_gap)


def test_status_level_is_the_worst_problem():
    assert StatusReport.of([], [], "fine", {}).level == OK
    report = StatusReport.of(["e"], ["w"], "fine", {"k": "v"})
    assert (report.level, report.message, report.values) == (ERROR, "e; w", {"k": "v"})
    assert StatusReport.of([], ["w1", "w2"], "fine", {}).message == "w1; w2"
    assert StatusReport.of([], ["w"], "fine", {}).level == WARN


def test_statistics_rate_and_events_since_the_last_report():
    clock = Clock()
    stats = EstimatorStatistics(clock)
    stats.accepted = 50
    stats.events["gap_predicted"] += 2
    clock.t += 0.5
    period, rate, recent = stats.since_last_report()
    assert period == pytest.approx(0.5) and rate == pytest.approx(100.0)
    assert recent == {"gap_predicted": 2}
    clock.t += 1.0
    assert stats.since_last_report()[1:] == (0.0, {})  # nothing new
    stats.rejected["non_finite"] += 3
    stats.qos_incompatible["/measured_output"] += 1
    values = stats.values()
    assert values["rejected.non_finite"] == "3" and values["rejected_total"] == "3"
    assert values["tick_compute_us_median"] == "nan"  # no tick yet
    assert values["qos_incompatible./measured_output"] == "1"


def test_reject_log_throttles_per_topic_and_reason_and_counts_the_quiet_ones():
    clock = Clock()
    log = RejectLog(1.0, clock)
    first = log.message("input", "non_finite", "nan")
    assert first == "skipped a message on input (non_finite): nan"
    assert log.message("input", "non_finite", "nan") is None       # throttled
    assert log.message("input", "wrong_length", "2 values") is not None  # another reason
    assert log.message("measured_output", "non_finite", "nan") is not None  # another topic
    clock.t += 1.0
    assert log.message("input", "non_finite", "nan").endswith(
        "(and 1 more since the last such warning)")


def test_model_file_watch_warns_once_per_new_content(tmp_path):
    path = tmp_path / "model.pt"
    path.write_bytes(b"loaded")
    watch = ModelFileWatch(path, sha256_of(path))
    assert watch.check() is None and watch.state == "unchanged"
    path.write_bytes(b"another model")
    os.utime(path, ns=(1, 1))  # a new mtime whatever the file system's resolution
    warning = watch.check()
    assert "changed on disk since it was loaded" in warning and "still using" in warning
    assert watch.state.startswith("changed on disk (sha256 ")
    assert watch.check() is None  # the same content: said once
    path.write_bytes(b"loaded")
    os.utime(path, ns=(2, 2))
    assert watch.check() is None and watch.state == "unchanged"  # put back
    path.unlink()
    assert "is gone" in watch.check() and watch.state == "missing on disk"


def test_dropout_prediction_starts_steps_stops_and_ends():
    online = _online(max_gap=0.5)
    dropout = DropoutPrediction(online, predict_after=0.05)
    assert dropout.due(0) == (None, None)  # no measurement yet
    online.update(0.0, [0.1])
    assert dropout.measured(0) is None
    assert dropout.due(int(0.04e9)) == (None, None)  # within predict_after
    preview, warning = dropout.due(int(0.1e9))
    assert preview.steps == 10 and "predicting open loop" in warning and dropout.active
    assert dropout.due(int(0.105e9)) == (None, None)  # the same whole step: already out
    preview, warning = dropout.due(int(0.2e9))
    assert preview.steps == 20 and warning is None and dropout.predicted_ticks == 2
    preview, warning = dropout.due(int(0.6e9))  # past max_gap
    assert preview is None and "stopped predicting, after observer.max_gap" in warning
    assert not dropout.active and dropout.stopped
    assert dropout.due(int(0.7e9)) == (None, None)  # said once
    online.update(0.7, [0.1])
    assert dropout.measured(int(0.7e9)).startswith("measurements resumed after 0.70 s")
    assert not dropout.stopped and dropout.steps == 0
    dropout.reset()
    assert dropout.due(int(5e9)) == (None, None)


def test_dropout_gap_counts_from_a_stamp_ahead_of_the_clock():
    """
    A clock that lags the stream (``/clock`` delivered after the measurements) is no gap.

    Seven measurements of 1.00…1.06 s used while the node's clock still read 1.00 s: when
    the clock catches up to 1.06 s, 0.06 s after the arrivals, nothing is due, since the
    last measurement was stamped then. A stamp behind the clock (a real sensor's latency)
    changes nothing: the gap counts from the arrival.
    """
    online = _online()
    dropout = DropoutPrediction(online, predict_after=0.05)
    for k in range(7):
        online.update(1.0 + 0.01 * k, [0.1])
        dropout.measured(int(1e9), int((1.0 + 0.01 * k) * 1e9))
    assert dropout.due(int(1.06e9)) == (None, None)
    assert dropout.due(int(1.10e9)) == (None, None)  # 0.04 s after the last stamp
    preview, warning = dropout.due(int(1.12e9))
    assert preview.steps == 6 and "no measurement for 0.06 s" in warning
    online.update(1.07, [0.1])
    assert "resumed after 0.14 s" in dropout.measured(int(1.2e9), int(1.07e9))
    assert dropout.last_measurement_ns == int(1.2e9)  # behind the clock: the arrival


def test_observer_status_stale_publishers_resets_and_values():
    clock = Clock()
    online = _online()
    stats = EstimatorStatistics(clock)
    dropout = DropoutPrediction(online, 0.05)
    queue = MeasurementQueue(online, StampGate(0.25, 1.0, 5), 0.0, lambda *a: None,
                             lambda *a: None)
    names = {"/measured_output": "/a, /b"}.get
    publishers = PublisherPolicy(False, names)
    status = ObserverStatus(stats, dropout, queue, ["measured_output"], stale_after=1.0,
                            publishers=publishers, clock=clock)
    info = {"model": "none"}
    report = status.report({}, None, info)
    assert report.level == WARN and report.message == "stale: no measurements"
    update = online.update(0.0, [0.1])
    assert status.measured(update, at_bound=True) is None and stats.accepted == 1
    clock.t += 0.5
    publishers.matched("/measured_output", 1)
    report = status.report({"subscribers.x": "1"}, "unchanged", info)
    assert report.level == OK and report.message == "estimating"
    assert report.values["saturated_estimates"] == "1" and report.values["subscribers.x"] == "1"
    assert report.values["last_output_error_norm"] == f"{abs(0.1 - 0.5):.6g}"
    assert report.values["update_rate_hz"] == "2.00" and report.values["ready"] == "true"
    # Two publishers: a WARN, or an ERROR when they are refused; a diverged reset: ERROR.
    publishers.matched("/measured_output", 2)
    report = status.report({}, None, info)
    assert report.level == WARN and "2 publishers on /measured_output (/a, /b)" in report.message
    publishers.exclusive = True
    report = status.report({}, None, info)
    assert report.level == ERROR and report.message.endswith("its messages refused")
    publishers.exclusive = False
    publishers.matched("/measured_output", 1)
    stats.events["diverged_reset"] += 1
    stats.events["time_jump_reset"] += 1
    report = status.report({}, "missing on disk", info)
    assert report.level == ERROR
    assert report.message.startswith("1 diverged estimate(s) reset in the last")
    assert "re-initialised in the last period: time_jump_reset 1" in report.message
    assert "model file missing on disk" in report.message
    assert status.report({}, None, info).level == OK  # those were the last period's
    clock.t += 2.0
    assert status.report({}, None, info).message.startswith(
        "stale: no measurement for 2.50 s")


def test_fleet_report_names_its_stale_plants():
    clock = Clock()
    stats = EstimatorStatistics(clock)
    report = fleet_report(stats, ["/a", "/b", "/c"], np.array([clock.t, clock.t - 5, np.nan]),
                          1.0, [3, 3, 2], "numpy")
    assert report.level == WARN and report.message == "stale: 2 of 3 plants without measurements"
    assert report.values["stale_examples"] == "/b, /c"
    assert report.values["batch_size_mean"] == "2.7"
    fresh = fleet_report(stats, ["/a"], np.array([clock.t]), 1.0, [], "numpy")
    assert fresh.level == OK and fresh.message == "estimating 1 plants"
