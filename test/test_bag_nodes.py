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
bag_recorder and bag_player as real processes on loopback DDS.

Also the whole record -> retrain -> replay loop.
"""
import json
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosbags.rosbag2 import Reader as RosbagsReader
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from bag_helpers import decode, simulated_topics, write_rosbags_bag
from nn_smo_ros.bag import BagReader
from nn_smo_ros.bag.measurements import read_named_vectors
from nn_smo_ros.config import load_config
from nn_smo_ros.nodes.collector import ros_environment
from nn_smo_ros.nodes.messages import to_joint_state
from nn_smo_ros.nodes.plant_simulator import SIM_TIME_ORIGIN
from ros_harness import REPO, RosHarness

pytestmark = pytest.mark.ros
BIN = Path(sys.executable).parent
CONFIG = REPO / "config" / "sin_cos_oscillator.yaml"
RELIABLE = ["-p", "qos.reliability:=reliable", "-p", "qos.depth:=200"]


@pytest.fixture()
def ros(tmp_path):
    # Reliable: every publisher here is reliable, and nothing may be dropped on the way in.
    harness = RosHarness(tmp_path, ["true_state", "estimated_state"], reliable=True)
    yield harness
    harness.close()


def _q(value) -> str:
    return json.dumps(value)  # a quoted ROS parameter value


def _publish_vectors(ros, topic: str, count: int):
    """Publish ``count`` JointStates (reliable) once a subscriber listens; returns them."""
    pub = ros.node.create_publisher(JointState, topic, QoSProfile(
        depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    # Matched on this (the writer's) side is enough: the writer is reliable and keeps every
    # sample, so it sends again whatever the reader, not yet matched on its side, ignored.
    ros.spin_until(lambda: pub.get_subscription_count() >= 1, 20, f"a subscriber of {topic}")
    sent = []
    for k in range(count):
        msg = to_joint_state(10.0 + 0.01 * k, ["a", "b"], np.array([k, -0.5 * k]))
        pub.publish(msg)
        sent.append((msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec, [k, -0.5 * k]))
        if k % 50 == 0:
            ros.executor.spin_once(timeout_sec=0.001)
    return sent


def _wait_bag_has(ros, bag: Path, topics, stamp: float, timeout: float = 30.0) -> None:
    """
    Wait until the bag holds a message stamped ``stamp`` (s) or later on each of ``topics``.

    The bag is the one being written: a recorder stopped while it lags loses what it has not
    taken yet (it syncs its open chunk every recorder.flush_period, 1 s). Read every 0.5 s.
    """
    ns, state = int(round(stamp * 1e9)), {"next": 0.0}

    def done():
        if time.monotonic() < state["next"]:
            return False
        state["next"] = time.monotonic() + 0.5
        last = {}
        for m in BagReader([bag]).messages(topics):
            last[m.topic] = max(last.get(m.topic, 0), m.publish_time)
        return all(last.get(t, 0) >= ns for t in topics)
    ros.spin_until(done, timeout, f"the recorder to have t = {stamp} s on {topics}")


def _start_recorder(ros, bag: Path, topics, tag="recorder", *extra):
    ros.start("bag_recorder", "-p", f"recorder.output:={_q(str(bag))}",
              "-p", f"recorder.topics:={_q(topics)}", *extra, tag=tag)
    ros.spin_until(lambda: (bag / "metadata.yaml").is_file(), 20, "the recorder to create the bag")


def test_recorder_sigterm_finishes_a_bag_every_reader_agrees_on(ros, tmp_path):
    bag = tmp_path / "clean"
    _start_recorder(ros, bag, ["/vectors"])
    sent = _publish_vectors(ros, "/vectors", 500)
    _wait_bag_has(ros, bag, ["/vectors"], sent[-1][0] * 1e-9)  # the recorder drained them
    proc = ros.procs["recorder"][0]
    start = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(5) == 0, ros.logs()
    assert time.monotonic() - start < 1.5  # a clean exit within about a second
    assert "closed: 500 messages" in ros.log("recorder")
    reader = BagReader([bag])
    assert reader.problems == []
    ours = [decode(m.data) for m in reader.messages(["/vectors"])]
    expected_stamps = [s for s, _ in sent]
    assert [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in ours] == expected_stamps
    assert [list(m.position) for m in ours] == [v for _, v in sent]
    # publish time = header stamp; log time = receive time, after it was sent
    stored = list(reader.messages(["/vectors"]))
    assert [m.publish_time for m in stored] == expected_stamps
    with open(bag / "clean_0.mcap", "rb") as f:  # mcap's reader, mcap_ros2's decoder
        decoded = [(ch.topic, list(m.position)) for _, ch, _, m in
                   make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages()]
    assert decoded == [("/vectors", v) for _, v in sent]
    with RosbagsReader(bag) as other:
        assert other.message_count == 500
        conn = [c for c in other.connections if c.topic == "/vectors"][0]
        assert conn.msgtype == "sensor_msgs/msg/JointState"
        assert conn.ext.offered_qos_profiles[0].reliability.name == "RELIABLE"
        theirs = [list(decode(d, c.msgtype).position) for c, _, d in other.messages()]
    assert theirs == [v for _, v in sent]
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["message_count"] == 500
    topic = meta["topics_with_message_count"][0]["topic_metadata"]
    assert topic["type_description_hash"].startswith("RIHS01_")


def test_sigkilled_recorder_leaves_a_bag_readable_up_to_its_last_chunk(ros, tmp_path):
    bag = tmp_path / "killed"
    _start_recorder(ros, bag, ["/vectors"], "recorder", "-p", "recorder.flush_period:=0.2")
    sent = _publish_vectors(ros, "/vectors", 300)
    _wait_bag_has(ros, bag, ["/vectors"], sent[-1][0] * 1e-9)  # all flushed, then the kill
    proc = ros.procs["recorder"][0]
    proc.send_signal(signal.SIGKILL)
    proc.wait(5)
    reader = BagReader([bag])
    [problem] = reader.problems
    assert "no footer" in problem.reason or "cut off" in problem.reason
    got = [list(decode(m.data).position) for m in reader.messages(["/vectors"])]
    assert got == [v for _, v in sent]  # all flushed before the kill: nothing lost
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["message_count"] <= 300
    r = subprocess.run([str(BIN / "nn_smo_train"), "--bag", str(bag), "--output",
                        str(tmp_path / "m.pt"), "--output-topic", "/vectors"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "killed_0.mcap" in r.stderr and problem.reason in r.stderr
    assert not (tmp_path / "m.pt").exists()


def test_player_keeps_timing_content_remapping_and_clock(ros, tmp_path):
    cfg = load_config(CONFIG)
    topics = simulated_topics(cfg, [0.3, 0.4], horizon=2.0)
    bag = write_rosbags_bag(tmp_path / "theirs", topics)  # another writer's bag
    ros.node.add_topic("/replayed")
    arrivals = []
    ros.node.create_subscription(JointState, "/replayed", lambda m: arrivals.append(
        time.monotonic()), QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    clocks = []
    ros.node.create_subscription(Clock, "/clock", lambda m: clocks.append(
        m.clock.sec + m.clock.nanosec * 1e-9), 100)
    ros.start("bag_player", "-p", f"player.bag:={_q([str(bag)])}", "-p", "player.rate:=2.0",
              "-p", f"player.topics:={_q(['/measured_output'])}",
              "-p", f"player.remap:={_q(['/measured_output:=/replayed'])}",
              # Two readers of /replayed here (the collector and the timing one): wait for both.
              "-p", "player.clock:=50.0", "-p", "player.wait_for_subscribers:=2",
              "-p", "player.delay:=0.5", tag="player")
    assert ros.wait_exit("player", 60) == 0, ros.logs()
    # Both readers of /replayed (the collector and the timing one) must have had the last
    # message: their callbacks run one after the other, and a CI run under load once saw
    # the collector's 201st with the timing reader still at 200.
    ros.spin_until(lambda: ros.node.count("/replayed") >= 201 and len(arrivals) >= 201, 15,
                   "the last replayed messages")
    got = ros.node.samples["/replayed"]
    assert len(got) == 201 and ros.node.count("true_state") == 0  # only the selected topic
    np.testing.assert_allclose([t for t, _ in got], topics["/measured_output"]["t"], atol=1e-9)
    np.testing.assert_array_equal(np.stack([v for _, v in got]),
                                  topics["/measured_output"]["values"])
    # 2 s of log time at 2x: about 1 s between the first and the last message.
    assert len(arrivals) == 201 and 0.8 < arrivals[-1] - arrivals[0] < 1.5, \
        arrivals[-1] - arrivals[0]
    # /clock follows the bag's log time (t0 = 100 s in the helper), at 2x.
    assert len(clocks) > 10 and clocks == sorted(clocks)
    # (the last tick may run up to a timer period past the last message)
    assert 100.0 <= clocks[0] < 100.1 and 101.9 < clocks[-1] <= 102.1
    assert "at 2.0x" in ros.log("player")


def test_player_loops_and_plays_a_bare_mcap(ros, tmp_path):
    cfg = load_config(CONFIG)
    bag = write_rosbags_bag(tmp_path / "short", simulated_topics(cfg, [0.3, 0.4], horizon=0.5))
    [mcap_file] = list(bag.glob("*.mcap"))
    # Only /true_state has a subscriber here (this test's): a topic nobody listens to
    # would hold the player back (player.wait_for_subscribers, 1 by default).
    ros.start("bag_player", "-p", f"player.bag:={_q([str(mcap_file)])}", "-p", "player.loop:=true",
              "-p", "player.rate:=5.0", "-p", f"player.topics:={_q(['/true_state'])}",
              tag="player")
    ros.spin_until(lambda: ros.node.count("true_state") >= 3 * 51, 60, "three loops")
    stamps = [t for t, _ in ros.node.samples["true_state"]]
    assert min(np.diff(stamps)) < 0  # it started over
    assert ros.procs["player"][0].poll() is None  # looping: still running


def test_replay_into_an_observer_loses_none_of_its_start(ros, tmp_path):
    """
    Check that a bag replayed into observer_node loses none of its start.

    The observer gets every measurement from the first one (issue 21: it once missed the
    first 1.6 s, the transient).

    This test's node listens to /measured_output too, as a recorder would: a player that
    counted subscribers over all topics, or one per topic, could start before the observer
    matched. It waits for the observer's own word that it is ready and has matched this
    test's reader, and the player for two subscribers on /measured_output.
    """
    cfg = load_config(CONFIG)
    topics = simulated_topics(cfg, [0.3, -0.2], horizon=4.0)
    for topic in topics.values():
        topic["t"] = topic["t"] + 1.0  # stamped from 1 s: a stamp of 0 is ROS's "not set"
    bag = write_rosbags_bag(tmp_path / "run", topics)
    played = len(topics["/measured_output"]["t"])
    env = ros_environment()
    r = subprocess.run([str(BIN / "bag_player"), str(bag), "--wait-for-topics", "/nowhere=1"],
                       env=env, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "player.wait_for_topics entry '/nowhere=1'" in r.stderr, r.stderr
    ros.node.add_topic("measured_output")
    _, diag = ros.start_observer("--params-file", str(CONFIG), *RELIABLE)
    ros.start("bag_player", "-p", f"player.bag:={_q([str(bag)])}", "-p", "player.rate:=2.0",
              "-p", f"player.topics:={_q(['/measured_output', '/true_state'])}",
              "-p", f"player.wait_for_topics:={_q(['/measured_output=2'])}", tag="player")
    assert ros.wait_exit("player", 60) == 0, ros.logs()
    assert "subscribers: /measured_output 2 (" in ros.log("player")
    ros.spin_until(lambda: int(diag.latest().get("accepted", 0)) >= played, 20,
                   f"the observer to accept all {played} measurements")
    assert diag.latest()["accepted"] == str(played) and diag.latest()["rejected_total"] == "0"
    ros.spin_until(lambda: ros.node.count("measured_output") >= played
                   and ros.node.count("true_state") >= played, 20, "the replayed topics")
    first = min(t for t, _ in ros.node.samples["estimated_state"])
    assert first == pytest.approx(topics["/measured_output"]["t"][0], abs=1e-9)


@pytest.mark.slow
def test_record_retrain_replay_converges(ros, tmp_path):
    """The loop of the README: record a run, retrain from that bag alone, replay another."""
    common = ["--params-file", str(CONFIG), *RELIABLE]
    # 1. Record simulator + observer for 60 s of simulated time.
    bag_a = tmp_path / "bag_a"
    ros.start("bag_recorder", *common, "-p", f"recorder.output:={_q(str(bag_a))}", tag="rec_a")
    ros.spin_until(lambda: (bag_a / "metadata.yaml").is_file(), 20, "the recorder")
    ros.start_observed_plant([*common, "-p", "simulation.horizon:=60.0"], simulator_args=[
        "-p", "simulator.rate_factor:=4.0", "-p", "simulator.wait_for_subscribers:=3"])
    assert ros.wait_exit("plant_simulator_node", 120) == 0, ros.logs()
    _wait_bag_has(ros, bag_a, ["/measured_output"], SIM_TIME_ORIGIN + 60.0)
    ros.procs["rec_a"][0].send_signal(signal.SIGINT)
    assert ros.wait_exit("rec_a", 10) == 0
    reader = BagReader([bag_a])
    # The recorder's side of DDS discovery can lag the simulator's by up to one participant
    # announcement period (3 s here) and miss the start; what it has must be gapless.
    y = read_named_vectors(reader, "/measured_output", ["x1"])
    assert y.t.size >= 0.7 * 6001, ros.log("rec_a")
    assert np.diff(y.t).max() < 0.015 and not y.skipped
    # 2. Retrain from that bag alone (measured output only; no true state reaches training).
    model = tmp_path / "retrained.pt"
    r = subprocess.run([str(BIN / "nn_smo_train"), "--config", str(CONFIG), "--bag", str(bag_a),
                        "--output", str(model), "--figures", str(tmp_path / "fig"), "--quiet",
                        # a gain network (run in mode nn below): seconds, where the
                        # Riccati design's budget is minutes (tested from bags in test_bag)
                        "--set", "training.design=gain_network",
                        "--set", "training.adam_steps=30", "--set", "training.lbfgs_steps=2",
                        # 5 s segments: training costs as the segment's length, not their
                        # number (the batch is nearly free), half of the configured 10 s
                        "--set", "training.horizon=3.0"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert re.search(r"\d+ training and \d+ validation segment\(s\) of 301 samples", r.stderr), \
        r.stderr
    assert (tmp_path / "fig/retrained_bag_estimate.png").is_file()
    # 3. Another run from other initial conditions, recorded without the observer.
    ros.stop_all()
    bag_b = tmp_path / "bag_b"
    ros.start("bag_recorder", *common, "-p", f"recorder.output:={_q(str(bag_b))}",
              "-p", f"recorder.topics:={_q(['/measured_output', '/input', '/true_state'])}",
              tag="rec_b")
    ros.spin_until(lambda: (bag_b / "metadata.yaml").is_file(), 20, "the recorder")
    ros.start("plant_simulator_node", *common, "-p", "simulation.horizon:=20.0",
              "-p", "simulation.x0:=[-0.6, 0.7]", "-p", "simulator.rate_factor:=5.0",
              # the recorder, and this test's node (still subscribed from step 1)
              "-p", "simulator.wait_for_subscribers:=2", tag="sim_b")
    assert ros.wait_exit("sim_b", 60) == 0
    _wait_bag_has(ros, bag_b, ["/measured_output", "/true_state"], SIM_TIME_ORIGIN + 20.0)
    ros.procs["rec_b"][0].send_signal(signal.SIGINT)
    assert ros.wait_exit("rec_b", 10) == 0
    # 4. The observer node with the retrained model, fed by the player.
    ros.node.clear()
    # A deep history: when this test process falls behind on two busy cores, the observer
    # keeps the estimates it has not acknowledged yet instead of overwriting them. Ready
    # as the observer itself sees it: subscribed, and this test's reader matched.
    _, diag = ros.start_observer(*common, "-p", f"observer.model:={_q(str(model))}",
                                 "-p", "observer.mode:=nn", "-p", "qos.depth:=4000")
    # Recorded at 5x real time: 0.25x plays it at 1.25x (125 measurements/s). This test's
    # node still subscribes to /measured_output (from step 1): the player must wait for
    # the observer as the second subscriber there.
    ros.start("bag_player", "-p", f"player.bag:={_q([str(bag_b)])}", "-p", "player.rate:=0.25",
              "-p", f"player.topics:={_q(['/measured_output', '/true_state'])}",
              "-p", f"player.wait_for_topics:={_q(['/measured_output=2'])}", tag="player")
    # The player keeps the recording's log-time pacing: 4 s of wall time for 20 s at 5x on
    # an idle machine, 17 s when CI's cores were busy (68 s to play at 0.25x).
    log_times = [m.log_time for m in BagReader([bag_b]).messages(["/measured_output"])]
    playing = (log_times[-1] - log_times[0]) * 1e-9 / 0.25
    assert ros.wait_exit("player", 60 + playing) == 0, ros.logs()
    played = BagReader([bag_b]).topics["/measured_output"].count
    ros.spin_until(lambda: int(diag.latest().get("accepted", 0)) >= played, 20,
                   f"the observer to accept all {played} measurements")
    true_count = BagReader([bag_b]).topics["/true_state"].count

    def missing():
        """Offsets (s) of the played true states that have no estimate at their stamp."""
        truth = sorted(s for s, _ in ros.node.samples["true_state"])
        estimated = {round(s, 6) for s, _ in ros.node.samples["estimated_state"]}
        return [round(s - truth[0], 2) for s in truth if round(s, 6) not in estimated]
    try:  # every estimate of the replay, and every true state, has arrived
        ros.spin_until(lambda: ros.node.count("true_state") >= true_count and not missing(),
                       20, "an estimate at every true state's stamp")
    except AssertionError:
        pass  # reported below, with what is missing
    gaps = missing()
    assert ros.node.count("true_state") == true_count and not gaps, (
        f"missing estimates at t = {gaps[:5]} ... {gaps[-5:]}; bag: "
        f"{BagReader([bag_b]).describe_topics()}; received {ros.node.count('true_state')} "
        f"true, {ros.node.count('estimated_state')} estimated\n" + ros.logs())
    t, x, xhat = ros.node.aligned("true_state", "estimated_state")
    t = t - t[0]
    err = np.linalg.norm(x - xhat, axis=1)
    assert err[0] > 0.5  # xhat0 = [1, 2] starts far off
    # Stated in the README: within 0.1 from t = 10 s on.
    assert err[t >= 10.0].max() < 0.1, err[t >= 10.0].max()


def test_bad_bag_or_taken_output_exits_2_with_the_reason(tmp_path):
    env = ros_environment()
    r = subprocess.run([str(BIN / "bag_player"), str(tmp_path / "missing")], env=env,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and f"bag '{tmp_path / 'missing'}' does not exist" in r.stderr
    taken = tmp_path / "taken"
    taken.mkdir()
    (taken / "keep.txt").write_text("precious")
    r = subprocess.run([str(BIN / "bag_recorder"), "-o", str(taken)], env=env,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "already exists; refusing to overwrite" in r.stderr
    assert (taken / "keep.txt").read_text() == "precious"


@pytest.mark.parametrize("formats,selected", [
    ({"/measured_output": "wrong_format", "/true_state": "wrong_format"}, []),
    # One topic fine and selected: ros2 bag play still refuses the bag, at open.
    ({"/measured_output": "wrong_format", "/true_state": "cdr"}, ["/true_state"]),
], ids=["every_topic", "an_unselected_topic"])
def test_player_refuses_a_bag_not_serialized_as_cdr(ros, tmp_path, formats, selected):
    """
    Check that the player refuses a bag not serialized as CDR.

    As ``ros2 bag play`` does ("Could not find converter for format wrong_format"): bytes of
    another serialization format are not republished as if they were CDR.
    """
    topics = simulated_topics(load_config(CONFIG), [0.3, 0.4], horizon=0.2)
    for name, fmt in formats.items():
        topics[name]["format"] = fmt
    bag = write_rosbags_bag(tmp_path / "foreign", topics)
    chosen = ["-p", f"player.topics:={_q(selected)}"] if selected else []
    ros.start("bag_player", "-p", f"player.bag:={_q([str(bag)])}", *chosen,
              "-p", "player.wait_for_subscribers:=0", tag="player")
    assert ros.wait_exit("player", 60) == 2, ros.logs()
    log = ros.log("player")
    assert "topic '/measured_output' is serialized as 'wrong_format'" in log, log
    assert ("/true_state' is serialized" in log) == (formats["/true_state"] != "cdr"), log
    assert "only 'cdr' is supported" in log, log
    assert ros.node.count("true_state") == 0  # nothing was played


def test_player_plays_type_names_written_without_msg(ros, tmp_path):
    """
    Check that a type written 'sensor_msgs/JointState' is played as sensor_msgs/msg/JointState.

    That is the older form of the type name, which ros2 bag play plays.
    """
    from bag_helpers import joint_state_cdr
    from nn_smo_ros.bag.rosbag2 import BagWriter, qos_profile_dict
    bag = tmp_path / "old_type_name"
    values = [[0.1 * k, -0.2 * k] for k in range(30)]
    with BagWriter(bag) as writer:
        writer.add_topic("/true_state", "sensor_msgs/JointState",
                         [qos_profile_dict(reliability="reliable")])
        for k, v in enumerate(values):
            writer.write("/true_state", joint_state_cdr(0.01 * k, ["x1", "x2"], v),
                         int((100.0 + 0.01 * k) * 1e9))
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["topics_with_message_count"][0]["topic_metadata"]["type"] \
        == "sensor_msgs/JointState"
    ros.start("bag_player", "-p", f"player.bag:={_q([str(bag)])}",
              "-p", "player.wait_for_subscribers:=1", "-p", "player.delay:=0.5", tag="player")
    assert ros.wait_exit("player", 60) == 0, ros.logs()
    ros.spin_until(lambda: ros.node.count("true_state") >= len(values), 15,
                   "the played messages")
    assert [list(v) for _, v in ros.node.samples["true_state"]] == values


def test_the_simulator_waits_at_its_horizon_until_a_stalled_recorder_has_it_all(ros, tmp_path):
    """
    The end of a run is not lost to a recorder that lags (simulator.drain_timeout).

    A DDS writer destroyed with samples not yet acknowledged drops them: on a loaded
    machine a recorder lost the last 13 of 1 101 samples when the simulator exited. Here the
    recorder is stopped (SIGSTOP) while 801 samples go out, more than the 512 that a shared-
    memory port queues for a reader that does not read, so that some must be sent again;
    the simulator reaches its horizon and waits, and once the recorder runs again it gets
    every sample to the last (with simulator.drain_timeout:=0 the end was lost).
    """
    bag = tmp_path / "stalled"
    deep = ["-p", "qos.reliability:=reliable", "-p", "qos.depth:=1000"]  # keeps all 801
    _start_recorder(ros, bag, ["/measured_output"], "recorder", *deep)
    recorder = ros.procs["recorder"][0]
    # This test's node listens to measured_output too, and the simulator starts only once
    # both readers matched it: in CI the node's true_state reader once matched too late,
    # and the whole run went by unseen. At 4x real time the 801 samples take 2 s.
    ros.node.add_topic("measured_output")
    simulator = ros.start("plant_simulator_node", "--params-file", str(CONFIG), *deep,
                          "-p", "simulation.horizon:=8.0", "-p", "simulator.rate_factor:=4.0",
                          "-p", "simulator.wait_for_subscribers:=2")
    ros.spin_until(lambda: ros.node.count("measured_output") >= 1, 30,
                   "the simulator's first sample")
    recorder.send_signal(signal.SIGSTOP)
    try:
        ros.spin_until(lambda: "horizon of 8.0 s reached" in ros.log("plant_simulator_node"),
                       30, "the simulator's horizon")
        assert simulator.poll() is None, ros.logs()  # waiting for the recorder's acks
    finally:
        recorder.send_signal(signal.SIGCONT)
    assert ros.wait_exit("plant_simulator_node", 30) == 0, ros.logs()
    assert "not every subscriber acknowledged" not in ros.log("plant_simulator_node")
    _wait_bag_has(ros, bag, ["/measured_output"], SIM_TIME_ORIGIN + 8.0)
    recorder.send_signal(signal.SIGINT)
    assert ros.wait_exit("recorder", 10) == 0
    y = read_named_vectors(BagReader([bag]), "/measured_output", ["x1"])
    assert y.t[-1] == pytest.approx(SIM_TIME_ORIGIN + 8.0) and np.diff(y.t).max() < 0.015
