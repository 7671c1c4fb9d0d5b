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

"""The observer run one measurement at a time: gaps, time jumps, rejections, divergence."""
import math

import numpy as np
import pytest
import torch

from nn_smo_ros.core import GainNetwork, Observer, ObserverSettings, make_plant
from nn_smo_ros.core.online import (InputHold, MeasurementQueue, OnlineObserver, Rejected,
                                    StampGate)

DT = 0.01


def _online(**kw):
    plant = make_plant("reverse_duffing")
    obs = Observer(plant, ObserverSettings(dt=DT, mode="smc"))
    return OnlineObserver(obs, [0.5, -0.5], **kw), obs


def test_matches_the_batched_step():
    online, obs = _online()
    u = online.update(0.0, [0.1])
    assert u.event == "first" and u.xhat.tolist() == [0.5, -0.5]
    assert u.s == pytest.approx([0.1 - 0.5])
    expected = obs.step(torch.tensor([[0.5, -0.5]], dtype=torch.float64), 0.0, None,
                        torch.tensor([[0.1]], dtype=torch.float64))
    assert online.update(DT, [0.1]).xhat == pytest.approx(expected[0].numpy())


def test_gap_is_bridged_by_prediction():
    online, obs = _online()
    online.update(0.0, [0.1])
    after_first = online.xhat.copy()
    u = online.update(5 * DT, [0.1])
    assert u.event == "gap_predicted" and u.predicted_steps == 4
    x = torch.from_numpy(after_first)
    for _ in range(4):
        x = obs.predict(x, None)
    assert u.xhat == pytest.approx(x[0].numpy())


def test_long_gap_with_reset_policy_reinitialises():
    online, _ = _online(max_gap=0.5, gap_policy="reset")
    online.update(0.0, [0.1])
    online.update(DT, [0.1])
    u = online.update(2.0, [0.1])
    assert u.event == "gap_reset" and u.xhat.tolist() == [0.5, -0.5]


@pytest.mark.parametrize("t,y,reason", [
    (0.0, [0.2], "stamp_repeated"),
    (-0.05, [0.2], "stamp_backwards"),
    (0.001, [0.2], "stamp_too_close"),
    (DT, [math.inf], "non_finite"),
    (math.nan, [0.2], "non_finite"),
    (DT, [0.2, 0.3], "wrong_length"),
])
def test_rejections_leave_the_estimate_alone(t, y, reason):
    online, _ = _online()
    online.update(0.0, [0.1])
    before = online.xhat.copy()
    with pytest.raises(Rejected) as err:
        online.update(t, y)
    assert err.value.reason == reason
    assert np.array_equal(online.xhat, before)


def test_backward_jump_reinitialises():
    online, _ = _online(backward_reset=1.0)
    for k in range(10):
        online.update(100.0 + k * DT, [0.1])
    u = online.update(3.0, [0.1])
    assert u.event == "time_jump_reset" and u.xhat.tolist() == [0.5, -0.5]
    assert online.t0 == 3.0


def test_exploding_estimate_is_reset_to_xhat0():
    plant = make_plant("reverse_duffing")
    net = GainNetwork(2, 1, 0, features=("y",)).double()
    with torch.no_grad():
        net.mlp[-1].bias.fill_(1e9)  # an absurd gain
    online = OnlineObserver(Observer(plant, ObserverSettings(dt=DT, mode="nn",
                                                             divergence_bound=1e3), net),
                            [0.0, 0.0])
    for k in range(3):
        u = online.update(k * DT, [1.0])
        assert u.event == "diverged_reset"          # reported every time it happens
        assert u.xhat.tolist() == [0.0, 0.0]        # and what is published stays finite
        assert online.xhat.tolist() == [[0.0, 0.0]]


def test_input_is_held_and_checked():
    plant = make_plant("three_tank")
    online = OnlineObserver(Observer(plant, ObserverSettings(dt=0.1, mode="smc")), [0.3, 0.3, 0.3])
    online.set_input([1e-4, 0.0])
    assert online.inputs.at(123.0).tolist() == [1e-4, 0.0]  # unstamped: held for any stamp
    for bad, reason in (([1.0], "wrong_length"), ([np.nan, 0.0], "non_finite")):
        with pytest.raises(Rejected, match=reason):
            online.set_input(bad)
    assert online.inputs.at(123.0).tolist() == [1e-4, 0.0]


def test_inputs_are_held_by_stamp_whatever_their_arrival_order():
    hold = InputHold(p=1, backward_reset=1.0)
    assert hold.at(5.0).tolist() == [0.0] and not hold.covers(5.0)  # zeros before any
    for t, u in ((0.2, 2.0), (0.0, 0.0), (0.1, 1.0)):  # out of order
        hold.add([u], t)
    assert [hold.at(t)[0] for t in (0.0, 0.05, 0.1, 0.15, 0.2, 9.0)] == [0, 0, 1, 1, 2, 2]
    assert hold.covers(0.2) and not hold.covers(0.21)
    hold.add([5.0], 0.1)  # the same stamp again: the newer value wins
    assert hold.at(0.1)[0] == 5.0
    hold.add([7.0], 0.0)  # 0.2 s back is no new time base (backward_reset 1 s)
    assert hold.at(0.0)[0] == 7.0 and hold.newest == 0.2
    hold.add([9.0], -5.0)  # a jump back by more than backward_reset: a new time base
    assert hold.stamps == [-5.0] and hold.at(0.2)[0] == 9.0
    for k in range(3000):  # bounded memory
        hold.add([k], float(k))
    assert len(hold.stamps) <= 2 * hold.keep and hold.at(2999.5)[0] == 2999


def test_input_in_force_at_the_stamp_is_used_not_the_last_received():
    """The pendulum defect: the measurement handled before the input of its stamp."""
    plant = make_plant("three_tank")
    settings = ObserverSettings(dt=0.1, mode="smc")
    reference = OnlineObserver(Observer(plant, settings), [0.3, 0.3, 0.3])
    last_received = OnlineObserver(Observer(plant, settings), [0.3, 0.3, 0.3])
    for k in range(6):
        u = [1e-4 if k >= 3 else 0.0, 0.0]  # a switch at k = 3
        y = [0.3 - 0.001 * k]
        reference.set_input(u, k * 0.1)   # in order: input, then measurement
        reference.update(k * 0.1, y)
        if k == 3:                         # the old policy, measurement first at the switch
            last_received.update(k * 0.1, y)
            last_received.set_input(u)
        else:
            last_received.set_input(u)
            last_received.update(k * 0.1, y)
    assert not np.allclose(last_received.xhat, reference.xhat, atol=1e-12, rtol=0)
    queue_obs = OnlineObserver(Observer(plant, settings), [0.3, 0.3, 0.3])
    used = []
    queue = MeasurementQueue(queue_obs, StampGate(0.5, 1.0, confirm=1), input_wait=0.01,
                             use=lambda t, y, item: used.append(queue_obs.update(t, y)),
                             outlier=lambda t, item, detail: None)
    for k in range(6):
        u = [1e-4 if k >= 3 else 0.0, 0.0]
        y = [0.3 - 0.001 * k]
        queue.measurement(k * 0.1, np.array(y), k, now=float(k))  # first: it waits ...
        assert len(used) == k
        queue.input(u, k * 0.1, now=float(k) + 0.001)              # ... for its input
        assert len(used) == k + 1
    np.testing.assert_array_equal(queue_obs.xhat, reference.xhat)  # as if in order
    assert queue.input_wait_expired == 0 and queue.inputs_late == 0
    queue.measurement(0.6, np.array([0.29]), 6, now=10.0)  # no input comes: released
    queue.poll(now=10.005)
    assert len(used) == 6
    queue.poll(now=10.011)                                 # after input_wait: marked due
    assert len(used) == 6
    queue.poll(now=10.012)                                 # one poll later: given up on
    assert len(used) == 7 and queue.input_wait_expired == 1
    # A starved node: the next callback is a later measurement, long after the wait, and
    # the input the first one waits for is handled right after it: it is still used.
    queue.measurement(0.7, np.array([0.288]), 7, now=20.0)
    queue.measurement(0.8, np.array([0.287]), 8, now=20.5)   # 0.5 s later: first one due
    assert len(used) == 7 and queue.input_wait_expired == 1
    queue.input([1e-4, 0.0], 0.7, now=20.5)                   # its input, queued behind
    assert len(used) == 8 and queue.input_wait_expired == 1
    queue.input([0.0, 0.0], 0.55, now=10.02)  # older than a measurement used already
    assert queue.inputs_late == 1

    # Starved longer: the wait timer and two later measurements run before the input's
    # callback. The node hands over what its input subscription holds (received, not yet
    # delivered) before a measurement is given up on: nothing expires, nothing is wrong.
    pending = []

    def take_pending():
        while pending:
            queue.hold_input(*pending.pop(0))
    queue.take_pending_inputs = take_pending
    assert len(queue.waiting) == 1  # 0.8 s still waits for its input (none came)
    queue.measurement(0.9, np.array([0.286]), 9, now=30.0)
    pending.append(([2e-4, 0.0], 0.9))       # received by DDS, its callback not run yet
    for now in (30.5, 30.6):
        queue.poll(now)                        # the wait timer, long after the wait
    # 0.8 s with the input held at its stamp (0.7 s's), 0.9 s with its own, none expired
    assert len(used) == 10 and queue.input_wait_expired == 1 and not pending
    np.testing.assert_array_equal(queue_obs.u, [2e-4, 0.0])  # used with its own input
    queue.measurement(1.0, np.array([0.285]), 10, now=31.0)  # none pending: the old rule
    queue.poll(now=31.02)
    queue.poll(now=31.03)
    assert len(used) == 11 and queue.input_wait_expired == 2


def test_one_outlier_stamp_never_moves_the_time_base():
    gate = StampGate(jump=0.25, backward_reset=1.0, confirm=3)
    assert gate.offer(10.0, "a", base=None) == (["a"], [])
    assert gate.offer(10.01, "b", base=10.0) == (["b"], [])
    for bad in (0.0, -3.0, 1e9, 10.51):  # zero, far back, far future, +0.5 s
        assert gate.offer(bad, "bad", base=10.01) == ([], [])  # held
        assert gate.offer(10.02, "c", base=10.01) == (["c"], ["bad"])  # the old base goes on
    # A new time base (a restarted simulator): confirmed by three in a row, then used.
    assert gate.offer(1.0, "n1", base=10.02) == ([], [])
    assert gate.offer(1.01, "n2", base=10.02) == ([], [])
    assert gate.offer(1.02, "n3", base=10.02) == (["n1", "n2", "n3"], [])
    # A dropout of 2 s: the same, forward.
    assert gate.offer(3.02, "d1", base=1.02) == ([], [])
    assert gate.offer(3.03, "d2", base=1.02) == ([], [])
    assert gate.offer(3.04, "d3", base=1.02) == (["d1", "d2", "d3"], [])
    # Two outliers, the second before the first: it starts a candidate of its own.
    assert gate.offer(80.0, "x", base=3.04) == ([], [])
    assert gate.offer(50.0, "y", base=3.04) == ([], ["x"])
    assert gate.offer(3.05, "g", base=3.04) == (["g"], ["y"])
    # A lossy burst: samples far apart, but in order, confirm a forward jump.
    assert [gate.offer(3.05 + 2.0 * i, i, base=3.05)[0] for i in range(1, 4)] \
        == [[], [], [1, 2, 3]]
    with pytest.raises(ValueError):
        StampGate(0.25, 1.0, confirm=0)


def test_preview_predicts_open_loop_incrementally_without_touching_the_filter():
    online, obs = _online(max_gap=0.5)
    assert online.preview(1.0) is None  # nothing measured yet
    for k in range(10):
        online.update(k * DT, [0.2 + 0.01 * k])
    filter_state, t_last = online.xhat.copy(), online.t_last
    assert online.preview(t_last + 0.5 * DT) is None  # not one whole step yet
    calls = []
    predict = online.stepper.predict
    online.stepper.predict = lambda x, u: calls.append(1) or predict(x, u)
    # The filter holds xhat at t_last + dt: step 1 is that state, step k is k - 1
    # open-loop predictions of it (what update() would publish at that stamp).
    x = torch.from_numpy(filter_state.copy())
    expected = {1: x[0].numpy().copy()}
    for k in range(2, 51):
        x = obs.predict(x, None)
        expected[k] = x[0].numpy().copy()
    for k in (1, 2, 3, 7, 20, 50):
        p = online.preview(t_last + k * DT + 0.3 * DT)
        assert p.steps == k and p.t == pytest.approx(t_last + k * DT)
        np.testing.assert_allclose(p.xhat, expected[k], atol=1e-9)
        np.testing.assert_allclose(
            p.yhat, obs.plant.output(torch.from_numpy(expected[k].reshape(1, -1)))[0].numpy(),
            atol=1e-9)
    assert len(calls) == 49  # incremental: one prediction per new step in all
    assert online.preview(t_last + 51 * DT) is None  # beyond max_gap = 0.5 s: stopped
    np.testing.assert_array_equal(online.xhat, filter_state)  # the filter untouched
    assert online.t_last == t_last
    # The next measurement bridges the gap from the filter's own state, as without preview.
    twin, _ = _online(max_gap=0.5)
    for k in range(10):
        twin.update(k * DT, [0.2 + 0.01 * k])
    u, v = online.update(t_last + 30 * DT, [0.3]), twin.update(t_last + 30 * DT, [0.3])
    assert u.event == v.event == "gap_predicted" and u.predicted_steps == 29
    np.testing.assert_array_equal(u.xhat, v.xhat)
    np.testing.assert_allclose(u.xhat, expected[30], atol=1e-9)
    # ... and the preview copy is discarded: a new one starts from the new filter state.
    calls.clear()
    p = online.preview(online.t_last + 2 * DT)
    assert p.steps == 2 and len(calls) == 1
    np.testing.assert_allclose(p.xhat, obs.predict(torch.from_numpy(online.xhat), None)[0].numpy(),
                               atol=1e-9)


def test_preview_stops_when_the_prediction_diverges():
    plant = make_plant("reverse_duffing")  # Euler on x1' = x2^3, x2' = -x1 from x2 = 20 blows up
    online = OnlineObserver(Observer(plant, ObserverSettings(dt=DT, mode="smc",
                                                             divergence_bound=50.0)),
                            [0.0, 20.0], max_gap=100.0)
    online.update(0.0, [0.0])
    steps = [online.preview(k * DT) for k in range(1, 200)]
    assert steps[0] is not None and steps[-1] is None
    assert all(np.isfinite(p.xhat).all() and np.abs(p.xhat).max() <= 50.0 for p in steps if p)


@pytest.mark.parametrize("t,now,tolerance,refused", [
    (1000.0 + 10.5, 1000.0, 10.0, True),      # more than the tolerance ahead
    (1000.0 + 9.5, 1000.0, 10.0, False),      # within it
    (5.0, 1000.0, 10.0, False),               # the past (a simulator from t = 0)
    (1e12, 1000.0, 0.0, False),               # 0 disables the check
    (1e12, 0.0, 10.0, False),                 # no clock yet (use_sim_time, no /clock)
])
def test_far_future_stamps_are_refused_against_the_clock(t, now, tolerance, refused):
    online, _ = _online()
    online.update(999.0, [0.1])
    before = online.xhat.copy()
    if refused:
        with pytest.raises(Rejected) as err:
            online.check_far_future(t, now, tolerance)
        assert err.value.reason == "stamp_far_future"
        assert "observer.future_tolerance = 10.0 s" in err.value.detail
    else:
        online.check_far_future(t, now, tolerance)
    np.testing.assert_array_equal(online.xhat, before)
    assert online.t_last == 999.0


def test_publisher_policy_warns_or_refuses_a_second_publisher():
    from nn_smo_ros.core.online import PublisherPolicy
    names = {"/y": "/sensor, /stray"}.get
    lenient, strict = PublisherPolicy(False, names), PublisherPolicy(True, names)
    for policy in (lenient, strict):
        assert policy.matched("/y", 1) is None and policy.refusal("/y") is None
    assert "using every message" in lenient.matched("/y", 2)
    assert lenient.refusal("/y") is None
    assert "2 publishers on /y (/sensor, /stray): refusing" in strict.matched("/y", 2)
    assert strict.refusal("/y") == ("2 publishers on /y and observer.publisher_policy is "
                                    "'exclusive'")
    strict.matched("/y", 1)  # one left: taken again
    assert strict.refusal("/y") is None and strict.refusal("/u") is None
