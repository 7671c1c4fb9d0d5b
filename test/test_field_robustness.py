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
The observer node on a real robot's messy topics (issue 18, defects 1-4).

As real processes on loopback DDS: inputs matched by stamp, one bad stamp, a second
publisher, and the safe defaults. What each shows is written up in ``docs/faults.md``.
"""
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from nn_smo_ros.config import load_config
from nn_smo_ros.core import InputSignal, Observer, simulate
from nn_smo_ros.core.online import OnlineObserver
from nn_smo_ros.nodes.collector import ros_environment
from nn_smo_ros.nodes.messages import to_joint_state
from ros_harness import REPO, RosHarness

pytestmark = pytest.mark.ros
RELIABLE = ["-p", "qos.reliability:=reliable", "-p", "qos.depth:=1000"]
SYSTEM3 = ["--params-file", str(REPO / "config/sin_cos_oscillator.yaml")]
NO_PREDICTION = ["-p", "observer.predict_after:=0.0"]  # one estimate per measurement, no more


@pytest.fixture()
def ros(tmp_path):
    harness = RosHarness(tmp_path, ["estimated_state"], reliable=True)
    yield harness
    harness.close()


def _reliable(depth=20000):
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)


def _start_observer(ros, *args, tag="observer", node="observer"):
    """
    Start an observer, ready by its own /diagnostics.

    Its estimates may be remapped away from this test's reader.
    """
    return ros.start_observer(*args, tag=tag, node=node, estimates_matched=False)


def _wait_matched(ros, diag, pub, topic="measured_output"):
    """Both sides: this publisher sees the observer, and the observer sees a publisher."""
    ros.spin_until(lambda: pub.get_subscription_count() >= 1
                   and int(diag.latest().get(f"publishers.{topic}", 0)) >= 1, 30,
                   f"the observer to match this test's publisher of {topic}")


def _accepted(diag):
    return int(diag.latest().get("accepted", 0))


def test_inputs_are_matched_to_measurements_by_stamp(ros):
    """
    Check that inputs are matched to measurements by stamp.

    Defect 1: a driven pendulum with a square-wave torque, each measurement sent before
    the input of its stamp. The estimates must equal an offline run fed in order (the old
    node held "the last input received" and put dt * du into the estimate at each switch).
    """
    ros.env["PYTHONPATH"] = os.pathsep.join([str(REPO / "test"), ros.env.get("PYTHONPATH", "")])
    overrides = {"plant.name": "helper_plants:DrivenPendulum", "observer.mode": "constant",
                 "observer.constant_gain": [8.0, 15.0]}
    cfg = load_config(None, overrides=overrides)
    plant, dt = cfg.plant, cfg["simulation.dt"]
    signal = InputSignal(kind="square", p=1, u_max=[2.0], u_min=[0.0], frequency=1.0)
    steps = 300
    traj = simulate(plant, torch.tensor([[0.5, 0.0]], dtype=torch.float64), signal, dt, steps,
                    "rk4", substeps=4)
    y, u = traj.y[0].numpy(), traj.u.numpy()
    assert np.unique(u).size == 2  # it switches
    t0 = math.floor(time.time())
    stamps = t0 + dt * np.arange(steps + 1)

    def offline(in_order: bool) -> np.ndarray:
        online = OnlineObserver(Observer(plant, cfg.observer_settings()), cfg.xhat0)
        out = []
        for k, t in enumerate(stamps):
            if in_order:
                online.set_input(u[k], t)
            out.append(online.update(t, y[k]).xhat)
            if not in_order:
                online.set_input(u[k])  # the old node: held from the last input received
        return np.stack(out)
    reference, last_received = offline(True), offline(False)
    assert np.abs(last_received - reference).max() > 1e-3  # the old policy's spikes

    args = ["-p", f"plant.name:={overrides['plant.name']}", "-p", "observer.mode:=constant",
            "-p", "observer.constant_gain:=[8.0, 15.0]", *RELIABLE, *NO_PREDICTION]
    _, diag = _start_observer(ros, *args)
    sensor = ros.node.create_publisher(JointState, "measured_output", _reliable())
    torque = ros.node.create_publisher(JointState, "input", _reliable())
    _wait_matched(ros, diag, sensor)
    _wait_matched(ros, diag, torque, "input")
    for k, t in enumerate(stamps):  # the measurement first, then the input of its stamp
        sensor.publish(to_joint_state(t, plant.output_names, y[k]))
        torque.publish(to_joint_state(t, plant.input_names, u[k]))
        if k % 20 == 0:
            ros.executor.spin_once(timeout_sec=0.001)
    ros.spin_until(lambda: ros.node.count("estimated_state") >= steps + 1, 30, "the estimates")
    got = {round(t, 6): v for t, v in ros.node.samples["estimated_state"]}
    estimates = np.stack([got[round(t, 6)] for t in stamps])
    np.testing.assert_allclose(estimates, reference, atol=1e-9, rtol=0)
    print(f"inputs by stamp: node vs in-order offline run max |dx| = "
          f"{np.abs(estimates - reference).max():.1e}; the old 'last input received' policy "
          f"would differ by up to {np.abs(last_received - reference).max():.1e}")
    ros.spin_until(lambda: _accepted(diag) == steps + 1, 10, "the diagnostics")
    assert diag.latest()["input_wait_expired"] == "0" and diag.latest()["inputs_late"] == "0"


def _bad_stamp(t, kind):
    """Return a measurement at ``t`` whose stamp is then spoilt as ``kind`` says."""
    msg = to_joint_state(t + (0.5 if kind == "ahead" else 0.0), ["x1"], [0.5])
    stamp = msg.header.stamp
    if kind == "zero":
        stamp.sec, stamp.nanosec = 0, 0
    elif kind == "negative":
        stamp.sec = -5
    elif kind == "unnormalised":
        stamp.nanosec = 1_500_000_000
    elif kind == "wrapped":
        stamp.sec = 2**31 - 1
    return msg


def test_one_bad_stamp_never_resets_the_estimate(ros):
    """
    Check that one bad stamp never resets the estimate.

    Defect 2: zero, negative, unnormalised, wrapped and +0.5 s stamps, one each among
    good samples; then a real new time base (a restarted sensor), which must re-initialise
    after observer.time_jump_confirm samples.
    """
    _, diag = _start_observer(ros, *SYSTEM3, *RELIABLE, *NO_PREDICTION)
    sensor = ros.node.create_publisher(JointState, "measured_output", _reliable())
    _wait_matched(ros, diag, sensor)
    t0, dt = math.floor(time.time()), 0.01
    bad_at = {40: "zero", 60: "negative", 80: "unnormalised", 100: "wrapped", 120: "ahead"}
    good = 200
    for k in range(good):
        t = t0 + k * dt
        sensor.publish(to_joint_state(t, ["x1"], [math.sin(k * dt)]))
        if k in bad_at:
            sensor.publish(_bad_stamp(t, bad_at[k]))
        if k % 20 == 0:
            ros.executor.spin_once(timeout_sec=0.001)
    ros.spin_until(lambda: _accepted(diag) >= good, 20, "every good sample accepted")
    d = diag.latest()
    assert d["accepted"] == str(good), d
    assert (d["rejected.stamp_invalid"], d["rejected.stamp_far_future"],
            d["rejected.stamp_outlier"], d["rejected.stamp_backwards"]) == ("3", "1", "1", "0"), d
    assert "event.time_jump_reset" not in d and d["missed_samples"] == "0", d
    # A restarted sensor, 100 s back: held until 5 samples agree, then re-initialised.
    for k in range(10):
        sensor.publish(to_joint_state(t0 - 100.0 + k * dt, ["x1"], [0.1]))
    ros.spin_until(lambda: _accepted(diag) >= good + 10, 20, "the new time base")
    d = diag.latest()
    assert d["event.time_jump_reset"] == "1" and d["rejected.stamp_outlier"] == "1", d
    assert int(d["missed_samples"]) < 10, d  # sane after a change of time base
    stamps = sorted(t for t, _ in ros.node.samples["estimated_state"])
    assert len(stamps) == good + 10 and stamps[0] == pytest.approx(t0 - 100.0)


def test_a_second_publisher_is_reported_and_refused_when_exclusive(ros):
    """
    Defect 3: a rogue publisher on measured_output.

    The default observer warns, naming both; one with observer.publisher_policy 'exclusive' refuses
    the topic until one is left (ERROR meanwhile), then estimates again.
    """
    _, warn = _start_observer(ros, *SYSTEM3, *RELIABLE, *NO_PREDICTION)
    _, exclusive = _start_observer(ros, *SYSTEM3, *RELIABLE, *NO_PREDICTION, "-p",
                                   "observer.publisher_policy:=exclusive", "-r",
                                   "estimated_state:=/exclusive/estimated_state",
                                   tag="exclusive", node="exclusive_observer")
    sensor = ros.node.create_publisher(JointState, "measured_output", _reliable())
    _wait_matched(ros, warn, sensor)
    _wait_matched(ros, exclusive, sensor)
    t0, dt, k = math.floor(time.time()), 0.01, 0

    def send(count):
        nonlocal k
        for _ in range(count):
            sensor.publish(to_joint_state(t0 + k * dt, ["x1"], [0.5]))
            k += 1
    send(50)
    ros.spin_until(lambda: _accepted(warn) == 50 and _accepted(exclusive) == 50, 20, "both")
    rogue_node = Node("rogue_sensor", context=ros.context)
    rogue = rogue_node.create_publisher(JointState, "measured_output", _reliable())
    ros.spin_until(lambda: int(exclusive.latest().get("publishers.measured_output", 0)) == 2
                   and exclusive.latest_status().level == DiagnosticStatus.ERROR
                   and warn.latest_status().level == DiagnosticStatus.WARN, 30,
                   "both observers to report the second publisher")
    assert "2 publishers on /measured_output" in warn.latest_status().message
    assert "rogue_sensor" in warn.latest_status().message
    assert "its messages refused" in exclusive.latest_status().message
    ros.spin_until(lambda: rogue.get_subscription_count() >= 2, 20, "the rogue to match")
    rogue.publish(to_joint_state(t0 + k * dt, ["x1"], [3.0]))
    k += 1
    ros.spin_until(lambda: _accepted(warn) == 51, 20, "the rogue's sample")
    send(50)
    ros.spin_until(lambda: _accepted(warn) == 101, 20, "the warning observer to use all")
    ros.spin_until(lambda: int(exclusive.latest().get("rejected.multiple_publishers", 0)) == 51,
                   20, "the exclusive observer to refuse the topic")
    assert _accepted(exclusive) == 50
    assert "2 publishers on /measured_output" in ros.log("observer")
    rogue_node.destroy_node()
    ros.spin_until(lambda: int(exclusive.latest().get("publishers.measured_output", 0)) == 1
                   and exclusive.latest_status().level != DiagnosticStatus.ERROR, 30,
                   "the rogue to be gone")
    k += 10  # a gap: the estimate is bridged by prediction
    send(20)
    ros.spin_until(lambda: _accepted(exclusive) == 70, 20, "the exclusive observer to go on")


def test_safe_defaults_box_ranges_status_and_reset(ros, tmp_path):
    """
    Check the safe defaults: the start-up check, the box, the status and the reset.

    Defect 4: an insane K0 is refused at start-up; with no parameters at all a burst of
    10 000 measurements keeps the estimate in the plant's declared range; a divergence is
    an ERROR; 100 back-to-back ~/reset calls are all answered.
    """
    r = subprocess.run([str(Path(sys.executable).parent / "observer_node"), "--ros-args",
                        "-p", "observer.k0:=1e300"], env=ros_environment(),
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "parameter 'observer.k0'" in r.stderr, r.stderr
    assert "out of range" in r.stderr and "Max: 10000.0" in r.stderr, r.stderr

    _, diag = _start_observer(ros)  # no parameters at all
    sensor = ros.node.create_publisher(JointState, "measured_output", _reliable())
    _wait_matched(ros, diag, sensor)
    cfg = load_config(None)
    burst = 10_000
    traj = simulate(cfg.plant, torch.tensor([cfg.x0], dtype=torch.float64), InputSignal(), 0.01,
                    burst - 1, "rk4", substeps=2)
    t0 = math.floor(time.time()) - 120.0  # 100 s of samples, all stamped in the past
    for k, y in enumerate(traj.y[0].numpy()):
        sensor.publish(to_joint_state(t0 + 0.01 * k, ["x1"], y))
    ros.spin_until(lambda: ros.node.count("estimated_state") > 0, 30, "the first estimates")
    ros.spin_until(lambda: time.monotonic() - ros.node.last_arrival > 2.0, 60, "the burst")
    estimates = np.stack([v for _, v in ros.node.samples["estimated_state"]])
    assert len(estimates) > 100  # best effort by default: some may drop, never a whole burst
    assert np.abs(estimates).max() <= 6.0 + 1e-9  # the plant's declared state range
    print(f"burst with no parameters: {len(estimates)} estimates, max |x̂| "
          f"{np.abs(estimates).max():.3f} (box ±6), {diag.latest().get('saturated_estimates')} "
          "on the box")

    client = ros.node.create_client(Trigger, "/observer/reset", qos_profile=QoSProfile(depth=1000))
    ros.spin_until(client.service_is_ready, 20, "~/reset")
    futures = [client.call_async(Trigger.Request()) for _ in range(100)]
    ros.spin_until(lambda: all(f.done() for f in futures), 30, "every reply")
    assert all(f.result().success for f in futures)
    ros.spin_until(lambda: diag.latest().get("event.service_reset") == "100", 10, "the count")
    assert any(st.level == DiagnosticStatus.WARN and "re-initialised in the last period: "
               "service_reset" in st.message for st in diag.statuses())

    # A divergence bound the estimate crosses: diverged resets, reported as an ERROR.
    _, tight = _start_observer(ros, "-p", "observer.divergence_bound:=0.5", "-r",
                               "estimated_state:=/tight/estimated_state", tag="tight",
                               node="tight_observer")
    _wait_matched(ros, tight, sensor)
    for k in range(100):
        sensor.publish(to_joint_state(t0 + 110.0 + 0.01 * k, ["x1"], [2.0]))
    ros.spin_until(lambda: tight.latest_status() is not None
                   and tight.latest_status().level == DiagnosticStatus.ERROR, 20, "an ERROR")
    assert "diverged estimate(s) reset" in tight.latest_status().message
    assert int(tight.latest()["event.diverged_reset"]) > 0


def test_parameters_set_at_run_time_tune_the_smc_and_leave_ros_own_alone(ros):
    """
    Check that parameters set at run time tune the SMC and leave ROS's own alone.

    ``ros2 param set``: the SMC gains change while the observer runs, a parameter that
    needs a restart is refused with a reason, and ROS's own ``use_sim_time`` is accepted
    (rclpy's time source acts on it; the node used to refuse it).
    """
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import GetParameters, SetParameters

    # The gain network's SMC term (in mode riccati the constants are the model file's, and
    # a change is refused: test_nodes).
    _start_observer(ros, *SYSTEM3, "-p", "observer.mode:=nn_smc",
                    "-p", "observer.model:=gain_network/sin_cos_oscillator_x1.pt")
    setter = ros.node.create_client(SetParameters, "/observer/set_parameters")
    getter = ros.node.create_client(GetParameters, "/observer/get_parameters")
    ros.spin_until(lambda: setter.service_is_ready() and getter.service_is_ready(), 30,
                   "the observer's parameter services")

    def call(client, request):
        future = client.call_async(request)
        ros.spin_until(future.done, 30, "a parameter service reply")
        return future.result()

    def value(name, kind, v):
        field = {ParameterType.PARAMETER_DOUBLE: "double_value",
                 ParameterType.PARAMETER_BOOL: "bool_value",
                 ParameterType.PARAMETER_STRING: "string_value"}[kind]
        return Parameter(name=name, value=ParameterValue(type=kind, **{field: v}))

    results = call(setter, SetParameters.Request(parameters=[
        value("observer.k0", ParameterType.PARAMETER_DOUBLE, 2.5),
        value("observer.model", ParameterType.PARAMETER_STRING, "other.pt"),
        value("use_sim_time", ParameterType.PARAMETER_BOOL, True)])).results
    assert results[0].successful, results[0].reason
    assert not results[1].successful and "cannot change at run time" in results[1].reason
    assert results[2].successful, results[2].reason
    got = call(getter, GetParameters.Request(names=["observer.k0", "use_sim_time"])).values
    assert got[0].double_value == 2.5 and got[1].bool_value is True
    # Out of range is refused by the declared range, naming it.
    bad = call(setter, SetParameters.Request(parameters=[
        value("observer.k0", ParameterType.PARAMETER_DOUBLE, -1.0)])).results[0]
    assert not bad.successful


def test_a_node_takes_the_inputs_received_but_not_yet_delivered(ros):
    """
    What a starved observer does before it gives a waiting measurement up.

    Inputs published on loopback reach the subscription's reader; taken from it directly
    (``MeasurementSubscriptions.take_pending``), they come in order and are then not
    delivered to the callback again.
    """
    from helper_plants import DrivenPendulum

    from nn_smo_ros.nodes.endpoints import MeasurementSubscriptions
    plant = DrivenPendulum()
    node = Node("pending_taker", context=ros.context)  # in no executor: nothing delivers
    delivered, taken = [], []
    try:
        subs = MeasurementSubscriptions(node, plant, "reliable", 100, False, {},
                                        lambda msg: None, delivered.append, lambda text: None)
        pub = ros.node.create_publisher(JointState, "input", _reliable(100))
        ros.spin_until(lambda: pub.get_subscription_count() >= 1, 30, "the input subscription")
        stamps = [100.0 + 0.01 * k for k in range(5)]
        for t in stamps:
            pub.publish(to_joint_state(t, plant.input_names, [t]))
        ros.spin_until(lambda: taken.extend(subs.take_pending("input")) or
                       len(taken) >= len(stamps), 30, "the inputs in the reader")
        got = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in taken]
        assert got == pytest.approx(stamps, abs=1e-6)
        ros.executor.add_node(node)
        for _ in range(20):  # the executor finds nothing left to deliver
            ros.executor.spin_once(timeout_sec=0.01)
        assert delivered == []
        ros.executor.remove_node(node)
    finally:
        node.destroy_node()


def _observer_in_this_process(ros, config, topics):
    """
    Build an ``ObserverNode`` of ``config`` here, in no executor, and a publisher per topic.

    Its timers run only when a test calls them, as a starved executor would.
    """
    from nn_smo_ros.nodes.observer import ObserverNode
    args = ["--ros-args", "--params-file", str(REPO / "config" / config),
            "-p", "observer.predict_after:=0.05", "-p", "observer.diagnostics_period:=10.0"]
    node = ObserverNode(context=ros.context, cli_args=args)
    pubs = [ros.node.create_publisher(JointState, topic, _reliable(100)) for topic in topics]
    ros.spin_until(lambda: all(pub.get_subscription_count() >= 1
                               and node.count_publishers(topic) >= 1
                               for pub, topic in zip(pubs, topics))
                   and ros.node.count_publishers("estimated_state") >= 1, 30,
                   "the observer's endpoints")
    return node, pubs


def _send(pub, t, names):
    """Publish ``sin(t)`` for each of ``names`` at stamp ``t``; return once it is received."""
    pub.publish(to_joint_state(t, names, [math.sin(t)] * len(names)))
    assert pub.wait_for_all_acked(Duration(seconds=30))  # in the observer's reader


def _use_by_executor(ros, node, t):
    """Spin ``node`` alone until it has used the measurement of stamp ``t``."""
    executor = SingleThreadedExecutor(context=ros.context)
    executor.add_node(node)
    ros.spin_until(lambda: executor.spin_once(timeout_sec=0.01) or (
        node.online.t_last is not None and abs(node.online.t_last - t) < 1e-9), 30,
        f"the measurement of {t} s used")
    executor.remove_node(node)


def _wait_gap(ros, node, gap=0.1):
    """Wait until ``gap`` s (past observer.predict_after) went by on the node's clock."""
    arrived = node.dropout.last_measurement_ns
    ros.spin_until(lambda: node.get_clock().now().nanoseconds - arrived > gap * 1e9, 30,
                   "a gap past observer.predict_after on the observer's clock")


def test_a_received_measurement_is_no_dropout(ros):
    """
    A starved observer's prediction timer does not predict over a received measurement.

    The CI failure of ``test_sim_time_with_clock``: at twice real time the prediction timer
    ran while the measurement after the first sat in the reader, so an open-loop estimate
    stamped 1.06 s went out before the measured one of 1.01 s. Here the timer is called by
    hand, as a starved executor would call it ahead of the measurement callback: the
    measurement received meanwhile is used first, and nothing is predicted.
    """
    node, (pub,) = _observer_in_this_process(ros, "sin_cos_oscillator.yaml",
                                             ["measured_output"])
    names = node.plant.output_names
    try:
        _send(pub, 1.0, names)
        _use_by_executor(ros, node, 1.0)
        _wait_gap(ros, node)
        _send(pub, 1.01, names)
        node._predict_tick()
        assert node.online.t_last == pytest.approx(1.01)
        assert node.dropout.predicted_ticks == 0 and not node.dropout.active
        ros.spin_until(lambda: ros.node.count("estimated_state") >= 2, 30, "both estimates")
        stamps = [t for t, _ in ros.node.samples["estimated_state"]]
        assert stamps == pytest.approx([1.0, 1.01], abs=1e-9)
        # With nothing received, the same gap is a dropout: the next step is predicted.
        _wait_gap(ros, node)
        node._predict_tick()
        assert node.dropout.predicted_ticks == 1 and node.dropout.active
        ros.spin_until(lambda: ros.node.count("estimated_state") >= 3, 30, "the prediction")
        assert ros.node.samples["estimated_state"][2][0] > 1.01 + 0.05
    finally:
        node.destroy_node()


def test_a_measurement_waiting_for_its_input_is_no_dropout(ros):
    """
    The prediction timer leaves a measurement that waits for its input (three tanks).

    The measurement is received and queued (observer.input_wait); its input has not come.
    Predicting over it would publish an estimate stamped after one still to come.
    """
    node, (meas, inp) = _observer_in_this_process(ros, "three_tank_exp1.yaml",
                                                  ["measured_output", "input"])
    outputs, inputs = node.plant.output_names, node.plant.input_names
    try:
        _send(inp, 1.0, inputs)
        _send(meas, 1.0, outputs)
        _use_by_executor(ros, node, 1.0)
        _wait_gap(ros, node)
        _send(meas, 1.1, outputs)  # its input (stamped 1.1; dt = 0.1 s) is not sent
        node._predict_tick()
        assert [t for t, *_ in node.queue.waiting] == pytest.approx([1.1])
        assert node.dropout.predicted_ticks == 0 and node.online.t_last == pytest.approx(1.0)
        _send(inp, 1.1, inputs)
        _use_by_executor(ros, node, 1.1)
        assert node.dropout.predicted_ticks == 0 and not node.queue.waiting
    finally:
        node.destroy_node()


def test_estimates_reuse_one_message_per_topic_and_each_publish_goes_out_as_filled(ros):
    """
    Check that one JointState per topic is filled again at each publish.

    Each message that arrives is the publish it came from (stamp, frame, values), not the
    last fill: rclpy serialises in ``publish``.
    """
    from collections import Counter

    from nn_smo_ros.nodes.endpoints import EstimatePublishers
    plant = load_config(REPO / "config/sin_cos_oscillator.yaml").plant
    node = Node("estimate_publisher", context=ros.context)
    got = []
    ros.node.create_subscription(JointState, "estimated_output", got.append, _reliable(100))
    try:
        pubs = EstimatePublishers(node, plant, 100, Counter())
        ros.spin_until(lambda: all(p.get_subscription_count() >= 1 for p in pubs.publishers[:2]),
                       30, "the test's subscribers of the estimates")
        sent = [(1.0 + 0.01 * k, f"frame_{k % 2}", np.array([k, -k], float), np.array([0.5 * k]))
                for k in range(4)]
        for t, frame, xhat, yhat in sent:
            header = to_joint_state(t, plant.output_names, yhat, frame).header
            pubs.publish(header, (xhat, yhat, -yhat))
        ros.spin_until(lambda: ros.node.count("estimated_state") >= 4 and len(got) >= 4, 30,
                       "the four estimates")
        assert [t for t, _ in ros.node.samples["estimated_state"]] == pytest.approx(
            [t for t, *_ in sent])
        for (_, values), (_, _, xhat, _) in zip(ros.node.samples["estimated_state"], sent):
            assert values.tolist() == xhat.tolist()
        assert [(m.header.frame_id, list(m.name), list(m.position)) for m in got] == [
            (frame, list(plant.output_names), yhat.tolist()) for _, frame, _, yhat in sent]
        # Nobody listens to output_error: nothing was filled for it.
        assert pubs.messages[2].position.tolist() == [0.0]
    finally:
        node.destroy_node()
