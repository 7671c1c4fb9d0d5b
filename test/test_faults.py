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
Fault injection on the real nodes (subprocesses, DDS on loopback).

Bad input, stamps, a burst, a sensor dropout, a restarted simulator, incompatible QoS,
SIGTERM and a model file replaced on disk. What each case does and shows is written up
in ``docs/faults.md``.

Two scenarios, each with one set of processes and one ``bag_recorder`` recording
throughout, faults injected one after another:

* :func:`test_sensor_faults_dropout_burst_qos_and_model_change`: this test plays the
  sensor of system 3 (y = x1) for ``observer_node``.
* :func:`test_restarted_simulator_bad_inputs_and_sigterm`: the real
  ``plant_simulator_node`` (three tanks, with inputs) is SIGTERM'd mid-run and started
  again, while this test injects bad inputs.

After each, every message this test published on the package's topics must be in the
bag, the observer must have kept running with finite estimates, and each fault's reason
must be in the node's log and in ``/diagnostics``. (The recorder SIGKILLed is
``test_bag_nodes.py::test_sigkilled_recorder_leaves_a_bag_readable_up_to_its_last_chunk``.)
"""
import json
import math
import os
import re
import shutil
import signal
import time

import numpy as np
import pytest
import torch
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from bag_helpers import decode
from nn_smo_ros.bag import BagReader
from nn_smo_ros.config import load_config
from nn_smo_ros.core import InputSignal, Observer, simulate
from nn_smo_ros.core.model_file import load_model, sha256_of
from nn_smo_ros.nodes.messages import to_joint_state
from nn_smo_ros.nodes.plant_simulator import SIM_TIME_ORIGIN
from ros_harness import REPO, Diagnostics, RosHarness

pytestmark = pytest.mark.ros
TOPICS = ["estimated_state", "estimated_output", "output_error"]
RELIABLE = ["-p", "qos.reliability:=reliable", "-p", "qos.depth:=200"]
DT = 0.01
BURST = 10_000


@pytest.fixture()
def ros(tmp_path):
    # Reliable: this test's collector must not drop what the observer sends it.
    harness = RosHarness(tmp_path, TOPICS, reliable=True)
    yield harness
    harness.close()


def _key(stamp_sec, stamp_nanosec, names, values):
    """Return a message's identity for comparing with the bag (NaN equal to NaN, via repr)."""
    return (stamp_sec * 10**9 + stamp_nanosec, tuple(names), repr([float(v) for v in values]))


def _bag_keys(reader, topic):
    keys = []
    for m in reader.messages([topic]):
        msg = decode(m.data)
        keys.append(_key(msg.header.stamp.sec, msg.header.stamp.nanosec, msg.name, msg.position))
    return keys


def _start_recorder(ros, bag, *extra, tag="recorder"):
    ros.start("bag_recorder", *extra, "-p", f"recorder.output:={json.dumps(str(bag))}",
              "-p", "recorder.flush_period:=0.2", tag=tag)
    ros.spin_until(lambda: (bag / "metadata.yaml").is_file(), 30, "the recorder to create its bag")


def _wait_recorded(ros, bag, topic, count, timeout=60.0):
    """
    Wait until the bag being written holds ``count`` messages on ``topic``.

    A recorder stopped while behind drops what it has not taken yet. Read every 0.5 s (it
    syncs its open chunk every recorder.flush_period = 0.2 s).
    """
    state = {"next": 0.0, "count": 0}

    def done():
        if time.monotonic() >= state["next"]:
            info = BagReader([bag]).topics.get(topic)
            state["count"] = info.count if info else 0
            state["next"] = time.monotonic() + 0.5
        return state["count"] >= count
    ros.spin_until(done, timeout, f"{count} messages on {topic} in the bag")
    return state["count"]


def _sigterm(ros, tag, timeout=5.0):
    """SIGTERM a node; returns (exit status, seconds until it was gone)."""
    proc = ros.procs[tag][0]
    assert proc.poll() is None, f"{tag} died before its SIGTERM\n{ros.logs()}"
    start = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    code = proc.wait(timeout)
    return code, time.monotonic() - start


def test_sensor_faults_dropout_burst_qos_and_model_change(ros, tmp_path):
    """
    System 3 (y = x1), this test as the sensor at 100 Hz, wall-clock stamps.

    k = 0..299 good samples with every kind of bad one mixed in; k = 300..499 a 2 s
    dropout (the observer must predict open loop, say stale, and converge afterwards);
    the model file replaced on disk during the dropout; k = 500..999 good; then a burst
    of 10 000 samples as fast as this process publishes them; incompatible QoS on both
    sides of the observer; SIGTERM. A second observer with a wrong observer.model_sha256
    must refuse to start.
    """
    # The gain network in mode nn: its open-loop prediction is the configured plant's own
    # model, the reference below (a Riccati gain's is its calibrated one; its gaps and
    # previews are test_online_filter's).
    cfg = load_config(REPO / "config/sin_cos_oscillator.yaml",
                      overrides={"observer.mode": "nn"})
    plant = cfg.plant
    n_total = 1000 + BURST
    # The plant as the shipped configuration simulates it (RK4 in sub-steps), not the
    # observer's one-step model: the "truth" shares no discretisation with it.
    traj = simulate(plant, torch.tensor([cfg.x0], dtype=torch.float64), InputSignal(), DT, n_total,
                    cfg["simulation.integrator"], substeps=cfg["simulation.substeps"])
    truth, y_true = traj.x[0].numpy(), traj.y[0].numpy()
    model = tmp_path / "model.pt"  # a copy, replaced on disk mid-run
    shutil.copyfile(REPO / "models/gain_network/sin_cos_oscillator_x1.pt", model)
    loaded_sha = sha256_of(model)
    common = ["--params-file", str(REPO / "config/sin_cos_oscillator.yaml"), *RELIABLE]
    bag = tmp_path / "bag"
    # A history as deep as the burst: the recorder may lag it but must lose nothing.
    _start_recorder(ros, bag, *common, "-p", f"qos.depth:={BURST}")
    diag = Diagnostics(ros)
    sensor = ros.node.create_publisher(JointState, "measured_output", QoSProfile(
        depth=BURST + 1000, reliability=ReliabilityPolicy.RELIABLE))
    ros.start("observer_node", *common, "-p", f"observer.model:={json.dumps(str(model))}",
              "-p", "observer.mode:=nn", "-p", f"observer.model_sha256:={json.dumps(loaded_sha)}",
              "-p", "observer.diagnostics_period:=0.2", tag="observer")
    wrong = "ab" * 32
    ros.start("observer_node", *common, "-p", f"observer.model_sha256:={json.dumps(wrong)}",
              "-r", "__node:=observer_wrong_sha", tag="wrong_sha")
    observer = ros.procs["observer"][0]
    # Both sides: the recorder and the observer subscribed to the sensor, and this test's
    # collector matched by the observer's estimates.
    ros.spin_until(lambda: sensor.get_subscription_count() >= 2
                   and ros.node.count_publishers("estimated_state") >= 1
                   and diag.latest().get("accepted") == "0" or observer.poll() is not None,
                   60, "the observer and the recorder")
    assert observer.poll() is None, ros.logs()

    # Case 8b: a wrong SHA-256 refuses start-up, naming the file and both hashes.
    assert ros.wait_exit("wrong_sha", 60) == 2
    log = ros.log("wrong_sha")
    real_sha = sha256_of(REPO / "models/sin_cos_oscillator_x1.pt")
    assert f"has SHA-256 {real_sha}, but the configuration expects {wrong}" in log, log

    # Case 6: incompatible QoS on both sides of the observer, no message needed.
    best_effort_pub = ros.node.create_publisher(  # into the observer's reliable subscription
        JointState, "measured_output",
        QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    latched_sub = ros.node.create_subscription(  # wants history the observer does not keep
        JointState, "estimated_state", lambda m: None,
        QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                   durability=DurabilityPolicy.TRANSIENT_LOCAL))

    sent = []  # identity of every message this test publishes on measured_output
    # The sensor's clock: 200 s behind this machine's (any offset will do; whole seconds,
    # so that stamps are exact multiples of dt), so that the burst's 100 s of samples in a
    # second or so stay in the past (more than 10 s ahead would be refused as far-future).
    origin = float(int(time.time())) - 200.0
    t_start = time.monotonic()

    def publish(stamp, names, values):
        msg = to_joint_state(stamp, names, np.asarray(values, dtype=np.float64))
        sensor.publish(msg)
        sent.append(_key(msg.header.stamp.sec, msg.header.stamp.nanosec, msg.name, msg.position))

    def stamp(k):
        return origin + k * DT

    bad_kinds = ["nan", "inf", "minus_inf", "wrong_length", "wrong_names", "stamp_repeated",
                 "stamp_backwards", "stamp_far_future"]
    reason_of = {"nan": "non_finite", "inf": "non_finite", "minus_inf": "non_finite"}
    per_kind = 5

    def inject(kind, k):
        t = stamp(k)
        if kind == "nan":
            publish(t + 0.001, ["x1"], [math.nan])
        elif kind == "inf":
            publish(t + 0.001, ["x1"], [math.inf])
        elif kind == "minus_inf":
            publish(t + 0.001, ["x1"], [-math.inf])
        elif kind == "wrong_length":
            publish(t + 0.001, ["x1"], [1.0, 2.0])
        elif kind == "wrong_names":
            publish(t + 0.001, ["x2"], [1.0])
        elif kind == "stamp_repeated":
            publish(t, ["x1"], [0.5])
        elif kind == "stamp_backwards":
            publish(t - 0.05, ["x1"], [0.5])
        elif kind == "stamp_far_future":
            publish(time.time() + 3600.0, ["x1"], [0.5])

    def paced(ks, after=None):
        """Publish sample k at wall time t_start + k dt (the sensor's own pace)."""
        for k in ks:
            target = t_start + k * DT
            while (now := time.monotonic()) < target:
                ros.executor.spin_once(timeout_sec=min(0.005, target - now))
            publish(stamp(k), ["x1"], y_true[k])
            if after:
                after(k)

    # ---- case 1 and 2: bad values, lengths, names; repeated, backwards, far-future stamps
    bad_at = {50 + 2 * i: bad_kinds[i % len(bad_kinds)] for i in range(per_kind * len(bad_kinds))}
    paced(range(300), lambda k: inject(bad_at[k], k) if k in bad_at else None)
    ros.spin_until(lambda: diag.latest().get("accepted") == "300", 20, "300 accepted")
    values = diag.latest()
    expected = {}
    for kind in bad_kinds:
        reason = reason_of.get(kind, kind)
        expected[reason] = expected.get(reason, 0) + per_kind
    for reason, count in expected.items():
        assert values[f"rejected.{reason}"] == str(count), (reason, values)
    assert values["rejected_total"] == str(per_kind * len(bad_kinds))
    assert values["rejected_on.measured_output"] == str(per_kind * len(bad_kinds))
    log = ros.log("observer")
    for reason in expected:
        assert f"skipped a message on measured_output ({reason})" in log, (reason, log)
    assert re.search(r"\(stamp_far_future\): stamp \d+\.\d+ s is 3\d{3}\.\d+ s ahead of this "
                     r"node's clock \(\d+\.\d+ s\), more than observer.future_tolerance = 10.0 s",
                     log), log

    # ---- case 6: both incompatible QoS reported (events arrive asynchronously)
    ros.spin_until(lambda: diag.latest().get("qos_incompatible./measured_output", "0") != "0"
                   and diag.latest().get("qos_incompatible./estimated_state", "0") != "0",
                   20, "the incompatible QoS in diagnostics")
    log = ros.log("observer")
    assert ("incompatible QoS on /measured_output: a publisher does not match this subscription "
            "(policy RELIABILITY; this subscription requests reliable") in log, log
    assert ("incompatible QoS on /estimated_state: a subscription does not match this publisher "
            "(policy DURABILITY; this publisher offers reliable, volatile") in log, log
    assert "incompatible QoS on /estimated_state" in diag.latest_status().message

    # ---- case 4: a 2 s dropout; case 8: the model file replaced on disk meanwhile
    dropout_start = time.monotonic()
    replaced = tmp_path / "other.pt"
    shutil.copyfile(REPO / "models/gain_network/sin_cos_oscillator_x1_plus_x2.pt", replaced)
    new_sha = sha256_of(replaced)
    os.replace(replaced, model)
    stale_seen = []

    def note_stale(_k=None):
        st = diag.latest_status()
        if st is not None and st.message.startswith("stale: no measurement for"):
            stale_seen.append((st.level, st.message, {kv.key: kv.value for kv in st.values}))
    # The dropout lasts until the sensor's schedule resumes (sample 500), and 2 s at least:
    # on a loaded machine the paced samples before it may have run late.
    dropout_end = max(t_start + 500 * DT, dropout_start + 2.0)
    ros.spin_until(lambda: note_stale() or time.monotonic() >= dropout_end, 30,
                   "the dropout's end")
    dropout_wall = time.monotonic() - dropout_start
    paced(range(500, 1000))
    ros.spin_until(lambda: diag.latest().get("accepted") == "800", 20, "800 accepted")
    # Accepted by the observer is not yet received here: after a late schedule the last
    # samples go out in a burst, and their estimates may still be on the way.
    last = round(stamp(999), 6)
    ros.spin_until(lambda: any(round(t, 6) == last
                               for t, _ in ros.node.samples["estimated_state"][-100:]),
                   20, "the estimate of the last sample")

    assert stale_seen, "no stale diagnostics during the dropout"
    level, message, stale_values = stale_seen[-1]
    assert level == DiagnosticStatus.WARN
    assert re.match(r"stale: no measurement for [12]\.\d\d s, predicting open loop",
                    message), message
    assert stale_values["predicting"] == "true" and int(stale_values["predicted_ticks"]) > 50
    # Predicted estimates: stamped in the sensor's time base, whole steps after the last
    # measurement (k = 299), none touching the filter.
    last_t = stamp(299)
    est = ros.node.samples["estimated_state"]
    predicted = [(t, v) for t, v in est if last_t + 0.5 * DT < t < stamp(500) - 0.5 * DT]
    steps = np.array([(t - last_t) / DT for t, _ in predicted])
    assert len(predicted) >= 100, \
        f"only {len(predicted)} predicted estimates in {dropout_wall:.2f} s"
    assert np.abs(steps - np.round(steps)).max() < 1e-3 and (np.diff(steps) > 0).all()
    assert round(steps[0]) >= 5  # observer.predict_after = 0.05 s: not before 5 steps
    # They are the open-loop model run from the first one (the plant model: f, no
    # correction), and the first estimate after the dropout (k = 500, the gap bridged from
    # the last measured state by update()) continues the same prediction: the preview
    # never touched the filter.
    obs = Observer(plant, cfg.observer_settings(),
                   load_model(REPO / "models/gain_network/sin_cos_oscillator_x1.pt")[0])
    x = torch.tensor(predicted[0][1]).reshape(1, -1)
    j = int(round(steps[0]))
    reference = {j: x[0].numpy().copy()}
    while j < 201:
        x = obs.predict(x, None)
        j += 1
        reference[j] = x[0].numpy().copy()
    for (t, v), s in zip(predicted, np.round(steps).astype(int)):
        np.testing.assert_allclose(v, reference[s], atol=1e-6)
    measured = {round(t, 6): v for t, v in est}
    np.testing.assert_allclose(measured[round(stamp(500), 6)], reference[201], atol=1e-6)
    # predicted estimates stay finite and near the truth (the model is exact here)
    err_pred = [np.linalg.norm(v - truth[int(round(s)) + 299])
                for (_, v), s in zip(predicted, steps)]
    assert max(err_pred) < 0.5, max(err_pred)
    # Convergence goes on after the resumption: whatever error the open-loop bridge left
    # (the shipped model has nearly converged before the dropout), below 0.05 two seconds
    # later and below 0.01 at the end.
    err = {k: np.linalg.norm(measured[round(stamp(k), 6)] - truth[k]) for k in range(500, 1000)}
    assert err[500] < 0.5
    assert max(err[k] for k in range(700, 1000)) < 0.05, max(err[k] for k in range(700, 1000))
    assert err[999] < 0.01, err[999]
    print(f"dropout: {dropout_wall:.2f} s without measurements, {len(predicted)} predicted "
          f"estimates (steps {int(round(steps[0]))}..{int(round(steps[-1]))} after the last "
          f"measurement), largest error of a prediction {max(err_pred):.3f}; error "
          f"{err[500]:.3f} at the resumption, max {max(err[k] for k in range(700, 1000)):.4f} "
          f"from 2 s later, {err[999]:.4f} at the end; last stale report: {message!r}, "
          f"predicted_ticks {stale_values['predicted_ticks']}")
    log = ros.log("observer")
    assert re.search(r"no measurement for 0\.\d+ s after t = \d+\.\d{3} s: "
                     r"predicting open loop", log)
    assert re.search(r"measurements resumed after [12]\.\d\d s "
                     r"\(\d+ steps predicted open loop\)", log)
    # the model file: warned once, named with both hashes, in diagnostics, model kept
    warning = (f"model file {model} changed on disk since it was loaded (loaded sha256 "
               f"{loaded_sha}, now {new_sha}); still using the loaded model; restart to use "
               "the new one")
    assert log.count(warning) == 1, log
    values = diag.latest()
    assert values["model_file"] == f"changed on disk (sha256 {new_sha})"
    assert values["model"].startswith(f"model.pt sha256:{loaded_sha[:12]}")
    assert "model file changed on disk" in diag.latest_status().message

    # ---- case 3: a burst of 10 000 samples as fast as this process can publish them
    before = diag.latest()
    burst_start = time.monotonic()
    for k in range(1000, n_total):
        publish(stamp(k), ["x1"], y_true[k])
    burst_s = time.monotonic() - burst_start
    # The last sample always reaches the observer (keep last drops the oldest; reliable
    # delivery repairs transport losses, within heartbeat periods when the burst
    # overflows the shared-memory transport). Then one more report with its count.
    last = round(stamp(n_total - 1), 6)
    ros.spin_until(lambda: any(round(t, 6) == last
                               for t, _ in ros.node.samples["estimated_state"][-50:]),
                   60, "the estimate of the burst's last sample")
    processed_s = time.monotonic() - burst_start
    reports = len(diag.statuses())
    ros.spin_until(lambda: len(diag.statuses()) >= reports + 2, 10, "diagnostics after the burst")
    after = diag.latest()
    accepted = int(after["accepted"])
    assert observer.poll() is None, ros.log("observer")
    got = accepted - int(before["accepted"])
    missed = int(after["missed_samples"]) - int(before["missed_samples"])
    bridged = int(after["gap_predicted_steps"]) - int(before["gap_predicted_steps"])
    # Every sample is either accepted or missed (dropped from the observer's full queue:
    # keep last qos.depth): the counts add up; the gaps were bridged by prediction (up
    # to observer.max_gap each); nothing was rejected.
    assert 0 < got <= BURST and got + missed == BURST, (got, missed, bridged, burst_s)
    assert bridged <= missed and (missed == 0 or bridged > 0)
    assert after["rejected_total"] == before["rejected_total"]
    burst_est = [(t, v) for t, v in ros.node.samples["estimated_state"]
                 if stamp(999) + 0.5 * DT < t < stamp(n_total - 1) + 0.5 * DT]
    # Finite and inside the configured saturation box (observer.estimate_*, ±6), though not
    # always close: a gap longer than observer.max_gap is bridged only up to max_gap, and
    # the estimate then re-converges (docs/faults.md). The shipped gain has the high-gain
    # structure (θ up to 37/s), which peaks on re-convergence by about θ times the output
    # error; unsaturated, its estimates passed 10 and 50 here in two CI runs.
    lower = np.asarray(cfg["observer.estimate_lower"])
    upper = np.asarray(cfg["observer.estimate_upper"])
    assert lower.size == plant.n and upper.size == plant.n
    assert burst_est and all(np.isfinite(v).all() and (lower <= v).all() and (v <= upper).all()
                             for _, v in burst_est), max(np.abs(v).max() for _, v in burst_est)
    saturated = int(after["saturated_estimates"]) - int(before["saturated_estimates"])
    assert 0 <= saturated <= got
    gap_count = (int(after.get("event.gap_predicted", 0))
                 - int(before.get("event.gap_predicted", 0)))
    print(f"burst: {BURST} published in {burst_s:.2f} s, last estimate after {processed_s:.2f} s; "
          f"observer: {got} accepted, {missed} "
          f"missed, {bridged} bridged by prediction, "
          f"{gap_count} gaps, "
          f"{saturated} estimates on the saturation box")

    # ---- case 7: SIGTERM: status 0 within a second
    code, seconds = _sigterm(ros, "observer")
    print(f"observer_node SIGTERM: exit {code} after {seconds:.3f} s")
    assert code == 0 and seconds < 1.0, (code, seconds, ros.log("observer"))
    drain_start = time.monotonic()
    _wait_recorded(ros, bag, "/measured_output", len(sent))
    print(f"recorder: all {len(sent)} measurements in the bag "
          f"{time.monotonic() - drain_start:.2f} s after the observer stopped")
    code, _ = _sigterm(ros, "recorder")
    assert code == 0, ros.log("recorder")
    best_effort_pub.destroy()
    ros.node.destroy_subscription(latched_sub)

    # ---- the bag: everything this test published is there; the faults are on record
    reader = BagReader([bag])
    assert reader.problems == []
    assert sorted(_bag_keys(reader, "/measured_output")) == sorted(sent), (
        f"{len(sent)} published, {reader.topics['/measured_output'].count} in the bag")
    recorded = [decode(m.data) for m in reader.messages(["/estimated_state"])]
    assert recorded and all(np.isfinite(m.position).all() for m in recorded)
    diag_msgs = [decode(m.data, "diagnostic_msgs/msg/DiagnosticArray")
                 for m in reader.messages(["/diagnostics"])]
    messages = [s.message for a in diag_msgs for s in a.status if s.name.startswith("observer: ")]
    assert any(re.match(r"stale: no measurement for \d\.\d\d s, predicting open loop", m)
               for m in messages)
    assert any("model file changed on disk" in m for m in messages)


def test_restarted_simulator_bad_inputs_and_sigterm(ros, tmp_path):
    """
    Check the observer through a restarted simulator, bad inputs and SIGTERM.

    The three tanks (with inputs), the real plant_simulator_node publishing /clock time
    (stamps from SIM_TIME_ORIGIN), SIGTERM'd mid-run and started again: the observer
    re-initialises on the jump back (time_jump_reset), predicts while the simulator is down,
    and skips the bad inputs this test injects. The simulator warns about an incompatible
    subscriber.
    """
    config = REPO / "config/three_tank_exp2.yaml"
    cfg = load_config(config)
    common = ["--params-file", str(config), *RELIABLE]
    sim_args = ["-p", "simulator.publish_clock:=true", "-p", "simulator.rate_factor:=20.0",
                "-p", "simulator.wait_for_subscribers:=3", "-p", "simulator.wait_timeout:=60.0"]
    bag = tmp_path / "bag"
    _start_recorder(ros, bag, *common)
    diag = Diagnostics(ros)
    ros.node.add_topic("measured_output")
    ros.node.add_topic("input")
    # Case 6, simulator side: a subscriber wanting history the simulator does not keep.
    latched_sub = ros.node.create_subscription(
        JointState, "measured_output", lambda m: None,
        QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                   durability=DurabilityPolicy.TRANSIENT_LOCAL))
    bad_inputs = ros.node.create_publisher(JointState, "input", QoSProfile(
        depth=100, reliability=ReliabilityPolicy.RELIABLE))
    ros.start("observer_node", *common, "-p", "observer.diagnostics_period:=0.2", tag="observer")
    observer = ros.procs["observer"][0]
    ros.spin_until(lambda: bad_inputs.get_subscription_count() >= 3  # observer, recorder, us
                   and ros.node.count_publishers("estimated_state") >= 1
                   and diag.latest().get("accepted") == "0" or observer.poll() is not None,
                   60, "the observer and the recorder")
    assert observer.poll() is None, ros.logs()
    ros.start("plant_simulator_node", *common, *sim_args, "-p", "simulation.horizon:=0.0",
              tag="sim1")
    ros.spin_until(lambda: ros.node.count("estimated_state") >= 100, 60, "estimates from sim1")

    # Case 1 on the input topic: bad inputs between the simulator's good ones.
    sent = []
    kinds = {"non_finite": [[math.nan, 0.0], [math.inf, 0.0], [0.0, -math.inf]],
             "wrong_length": [[1e-4]], "wrong_names": [[1e-4, 0.0]]}
    for i in range(4):
        for reason, vectors in kinds.items():
            for v in vectors:
                names = ["p1", "p2"] if reason == "wrong_names" else cfg.plant.input_names
                msg = to_joint_state(1000.0 + i, names, np.asarray(v))
                bad_inputs.publish(msg)
                sent.append(_key(msg.header.stamp.sec, msg.header.stamp.nanosec, msg.name,
                                 msg.position))
    n_bad = len(sent)
    ros.spin_until(lambda: diag.latest().get("rejected_on.input") == str(n_bad), 20,
                   "the bad inputs in diagnostics")
    values = diag.latest()
    assert values["rejected.non_finite"] == "12" and values["rejected.wrong_length"] == "4"
    assert values["rejected.wrong_names"] == "4" and values["rejected_on.measured_output"] == "0"
    log = ros.log("observer")
    for reason in kinds:
        assert f"skipped a message on input ({reason})" in log, (reason, log)
    est = np.stack([v for _, v in ros.node.samples["estimated_state"]])
    assert np.isfinite(est).all()

    # Case 7, simulator: SIGTERM mid-run; case 5: started again, stamps back to the start.
    code, seconds = _sigterm(ros, "sim1")
    print(f"plant_simulator_node SIGTERM: exit {code} after {seconds:.3f} s")
    assert code == 0 and seconds < 1.0, (code, seconds, ros.log("sim1"))
    assert ("incompatible QoS on /measured_output: a subscription does not match this publisher "
            "(policy DURABILITY; this publisher offers reliable, volatile") in ros.log("sim1")
    n_before = ros.node.count("estimated_state")
    last_stamp = ros.node.samples["measured_output"][-1][0]
    ros.start("plant_simulator_node", *common, *sim_args, "-p", "simulation.horizon:=20.0",
              tag="sim2")
    assert ros.wait_exit("sim2", 60) == 0, ros.log("sim2")
    ros.spin_until(lambda: diag.latest().get("event.time_jump_reset") == "1", 20,
                   "the time jump in diagnostics")
    # While sim1 was gone and sim2 starting, the observer predicted (dt = 0.1 s here).
    est = ros.node.samples["estimated_state"]
    restart = [i for i, (t, _) in enumerate(est) if i >= n_before and t == SIM_TIME_ORIGIN]
    assert restart, "no estimate at the restarted simulator's first stamp"
    assert est[restart[0]][1].tolist() == cfg.xhat0  # re-initialised
    # Measured from the observer's own last measurement (its log), not this test's: the
    # SIGTERM'd simulator's last sample can reach the observer and not this collector (a
    # clean-clone CI run: gaps up to 5.1 s from the collector's last, 5.0 from the observer's).
    last_stamp = min([v for v in map(float, re.findall(
        r"after t = (\d+\.\d+) s: predicting open loop", ros.log("observer")))
        if v >= last_stamp - 1e-6] or [last_stamp])
    predicted = [t for t, _ in est[n_before:restart[0]] if t > last_stamp + 0.05]
    assert predicted, "no predicted estimates while the simulator was down"
    gaps = np.array(predicted) - last_stamp
    assert np.abs(gaps / 0.1 - np.round(gaps / 0.1)).max() < 1e-3
    assert gaps.max() <= cfg["observer.max_gap"] + 1e-6  # and none beyond max_gap
    log = ros.log("observer")
    assert f"time_jump_reset at t = {SIM_TIME_ORIGIN:.3f} s" in log
    assert all(np.isfinite(v).all() for _, v in est)
    print(f"simulator restart: {len(predicted)} predicted estimates while it was down "
          f"(up to {gaps.max():.1f} s of sensor time after its last sample at t = "
          f"{last_stamp:.1f} s), then time_jump_reset; {n_bad} bad inputs rejected")
    ros.spin_until(lambda: ros.node.count("estimated_state") >= n_before + len(predicted) + 201
                   or time.monotonic() - ros.node.last_arrival > 1.0, 20, "sim2's estimates")
    assert observer.poll() is None, log

    code, seconds = _sigterm(ros, "observer")
    print(f"observer_node (three tanks) SIGTERM: exit {code} after {seconds:.3f} s")
    assert code == 0 and seconds < 1.0, (code, seconds, ros.log("observer"))
    code, _ = _sigterm(ros, "recorder")
    assert code == 0, ros.log("recorder")
    ros.node.destroy_subscription(latched_sub)

    reader = BagReader([bag])
    assert reader.problems == []
    in_bag = _bag_keys(reader, "/input")
    assert all(key in in_bag for key in sent), "a bad input this test sent is missing from the bag"
    # The simulators' samples: the bag has every one this test's collector got (both
    # subscribed before sim1 started, reliable).
    got = ros.node.samples["measured_output"]
    assert reader.topics["/measured_output"].count == len(got), (
        reader.topics["/measured_output"].count, len(got))
    stamps = [m.publish_time for m in reader.messages(["/measured_output"])]
    assert stamps.count(int(SIM_TIME_ORIGIN * 1e9)) == 2  # the two simulators' first samples
