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

"""Metrics against values computed by hand."""
import numpy as np
import pytest

from nn_smo_ros.core import convergence_time, estimation_metrics
from nn_smo_ros.core.metrics import Headline


def test_metrics_by_hand():
    t = np.arange(5) * 1.0
    x = np.array([[[1.0, 2.0]] * 5])
    xhat = x.copy()
    xhat[0, :, 0] += [0.5, 0.2, 0.0, 0.0, 0.0]
    xhat[0, :, 1] += [-1.0, 0.1, 0.01, 0.0, 0.0]
    m = estimation_metrics(t, x, xhat, ["a", "b"], transient=2.0, threshold=0.05)
    whole = m["windows"]["whole"]
    assert whole["mae"]["per_component"]["a"]["mean"] == pytest.approx(0.7 / 5)
    assert whole["mse"]["per_component"]["b"]["mean"] == pytest.approx((1 + 0.01 + 1e-4) / 5)
    assert whole["rmse"]["overall"]["mean"] == pytest.approx(
        np.sqrt((0.25 + 0.04 + 1 + 0.01 + 1e-4) / 10))
    after = m["windows"]["after_transient"]
    assert after["mae"]["overall"]["mean"] == pytest.approx(0.01 / 6)
    smape_b = 100 * np.mean([0.01 / ((2.0 + 2.01) / 2), 0, 0])
    assert after["smape"]["per_component"]["b"]["mean"] == pytest.approx(smape_b)
    assert m["convergence_time"]["values"] == [2.0]  # |e| < 0.05 from t = 2 on


def test_smape_is_finite_at_zero_and_convergence_edge_cases():
    t = np.arange(3.0)
    zero = np.zeros((1, 3, 1))
    m = estimation_metrics(t, zero, zero, ["a"])
    assert m["windows"]["whole"]["smape"]["overall"]["mean"] == 0.0
    norm = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0], [1.0, 0.0, 1.0]])
    assert convergence_time(t, norm, 0.5).tolist() == [0.0, np.inf, np.inf]


def test_diverged_trajectories_are_counted_not_averaged():
    t = np.arange(4.0)
    x = np.zeros((2, 4, 1))
    xhat = np.zeros((2, 4, 1))
    xhat[1, 2:, 0] = np.nan  # diverged from t = 2 on
    m = estimation_metrics(t, x, xhat, ["a"])
    assert m["diverged"] == 1
    assert m["windows"]["whole"]["rmse"]["overall"]["mean"] == 0.0
    assert m["convergence_time"]["settled_fraction"] == 0.5


def test_shape_errors():
    with pytest.raises(ValueError, match="shape \\(B, N, n\\)"):
        estimation_metrics(np.arange(3.0), np.zeros((1, 3, 1)), np.zeros((1, 4, 1)), ["a"])


def test_headline_reads_the_windows_and_scores_a_divergence_as_infinite():
    t = np.arange(5) * 1.0
    x = np.ones((2, 5, 1))
    xhat = x.copy()
    xhat[0, :, 0] += [0.4, 0.2, 0.1, 0.1, 0.1]
    xhat[1, :, 0] += [0.2, 0.0, 0.3, 0.3, 0.3]
    h = Headline.of(estimation_metrics(t, x, xhat, ["a"], transient=2.0, threshold=0.05))
    assert h.rmse_after_transient == pytest.approx((0.1 + 0.3) / 2)
    assert h.rmse_after_transient_std == pytest.approx(0.1)
    assert h.mse_after_transient == pytest.approx((0.01 + 0.09) / 2)
    assert h.rmse_whole == pytest.approx((np.sqrt(0.23 / 5) + np.sqrt(0.31 / 5)) / 2)
    assert h.settled_fraction == 0.0 and h.convergence_time_s == np.inf
    assert h.trajectories == 2 and h.diverged == 0 and h.score() == h.rmse_after_transient
    assert h.as_dict("diverged", "trajectories") == {"diverged": 0, "trajectories": 2}
    xhat[1, 3, 0] = np.nan
    diverged = Headline.of(estimation_metrics(t, x, xhat, ["a"], transient=2.0))
    assert diverged.diverged == 1 and diverged.score() == np.inf
    # A transient longer than the run: the whole run is the window "after" it.
    short = Headline.of(estimation_metrics(t, x[:1], xhat[:1], ["a"], transient=10.0))
    assert short.rmse_after_transient == short.rmse_whole
