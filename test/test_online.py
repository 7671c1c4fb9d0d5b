"""The observer run one measurement at a time: gaps, time jumps, rejections, divergence."""
import math

import numpy as np
import pytest
import torch

from nn_smo_ros.core import GainNetwork, Observer, ObserverSettings, make_plant
from nn_smo_ros.core.online import OnlineObserver, Rejected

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
    after_first = online.xhat.clone()
    u = online.update(5 * DT, [0.1])
    assert u.event == "gap_predicted" and u.predicted_steps == 4
    x = after_first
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
    before = online.xhat.clone()
    with pytest.raises(Rejected) as err:
        online.update(t, y)
    assert err.value.reason == reason
    assert torch.equal(online.xhat, before)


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
    online = OnlineObserver(Observer(plant, ObserverSettings(dt=DT, mode="nn", divergence_bound=1e3),
                                     net), [0.0, 0.0])
    for k in range(3):
        u = online.update(k * DT, [1.0])
        assert u.event == "diverged_reset"          # reported every time it happens
        assert u.xhat.tolist() == [0.0, 0.0]        # and what is published stays finite
        assert online.xhat.tolist() == [[0.0, 0.0]]


def test_input_is_held_and_checked():
    plant = make_plant("three_tank")
    online = OnlineObserver(Observer(plant, ObserverSettings(dt=0.1, mode="smc")), [0.3, 0.3, 0.3])
    online.set_input([1e-4, 0.0])
    assert online.u.tolist() == [1e-4, 0.0]
    for bad, reason in (([1.0], "wrong_length"), ([np.nan, 0.0], "non_finite")):
        with pytest.raises(Rejected, match=reason):
            online.set_input(bad)
    assert online.u.tolist() == [1e-4, 0.0]
