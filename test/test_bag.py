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
rosbag2 MCAP bags without ROS.

Our writer read back by independent readers, bags of another writer read by ours,
damaged files, and the bag trainer's checks.
"""
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader as RosbagsReader

from bag_helpers import JOINT_STATE, decode, joint_state_cdr, simulated_topics, write_rosbags_bag
from nn_smo_ros.bag import BagError, BagReader, BagWriter, message_definition, qos_profile_dict
from nn_smo_ros.bag.measurements import check_topic, read_named_vectors, read_recording
from nn_smo_ros.config import load_config
from nn_smo_ros.core.recorded import RecordedRun, hold, segments, to_uniform_grid
from nn_smo_ros.experiment import recorded_training_data

REPO = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent
SYSTEM3 = load_config(REPO / "config" / "sin_cos_oscillator.yaml")
TANKS = load_config(REPO / "config" / "three_tank_exp2.yaml")
# A gain network (mode nn): the Riccati design's own budget is minutes, these are seconds.
TINY = ["--set", "training.design=gain_network", "--set", "observer.mode=nn",
        "--set", "training.adam_steps=3",
        "--set", "training.lbfgs_steps=0",
        "--set", "training.horizon=2.0", "--quiet"]


def _write_ours(path, n=300, max_bytes=0, chunk_bytes=4096):
    writer = BagWriter(path, max_bytes=max_bytes, chunk_bytes=chunk_bytes)
    writer.add_topic("/measured_output", JOINT_STATE,
                     [qos_profile_dict(reliability="best_effort")])
    writer.add_topic("/true_state", JOINT_STATE, [qos_profile_dict()])
    sent = []
    for k in range(n):
        t = 5.0 + 0.01 * k
        for topic, names, values in (("/measured_output", ["x1"], [np.sin(t)]),
                                     ("/true_state", ["x1", "x2"], [np.sin(t), np.cos(t)])):
            data = joint_state_cdr(t, names, values)
            ns = int(round(t * 1e9))
            writer.write(topic, data, ns + 1000, ns)
            sent.append((topic, data))
    writer.close()
    return sent


def test_message_definition_appends_dependencies_the_rosbag2_way():
    text = message_definition("sensor_msgs/msg/JointState")
    blocks = text.split("=" * 80 + "\n")
    assert [b.splitlines()[0] for b in blocks[1:]] == [
        "MSG: std_msgs/msg/Header", "MSG: builtin_interfaces/msg/Time"]
    assert "std_msgs/Header header" in blocks[0] and "float64[] position" in blocks[0]
    with pytest.raises(BagError, match="no message definition for 'nope_msgs/msg/Thing'"):
        message_definition("nope_msgs/msg/Thing")


def test_our_bag_reads_back_identically_with_mcap_ros2_and_rosbags(tmp_path):
    bag = tmp_path / "ours"
    sent = _write_ours(bag, n=300, max_bytes=20000)
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    assert len(meta["relative_file_paths"]) > 1  # split by size
    assert meta["message_count"] == len(sent) == sum(f["message_count"] for f in meta["files"])
    counts = {t["topic_metadata"]["name"]: t["message_count"]
              for t in meta["topics_with_message_count"]}
    assert counts == {"/measured_output": 300, "/true_state": 300}
    assert meta["duration"]["nanoseconds"] == int(round(2.99 * 1e9))
    topic_meta = meta["topics_with_message_count"][0]["topic_metadata"]
    assert topic_meta["offered_qos_profiles"][0]["reliability"] == "best_effort"

    # 1. mcap's own reader with mcap_ros2's decoder, file by file.
    decoded_mcap = []
    for name in meta["relative_file_paths"]:
        with open(bag / name, "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            assert reader.get_header().profile == "ros2"
            summary = reader.get_summary()
            assert summary.chunk_indexes and summary.statistics.message_count > 0
            assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
            assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
            for _, channel, message, msg in reader.iter_decoded_messages(log_time_order=True):
                decoded_mcap.append((channel.topic, list(msg.position),
                                     msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec,
                                     message.publish_time))
    # 2. rosbags, through the bag directory and its metadata.yaml.
    decoded_rosbags = []
    with RosbagsReader(bag) as reader:
        assert reader.message_count == len(sent)
        assert {c.topic: c.msgcount for c in reader.connections} == counts
        for conn, _, data in reader.messages():
            msg = decode(data, conn.msgtype)
            decoded_rosbags.append((conn.topic, list(msg.position)))
    expected = [(topic, list(decode(data).position)) for topic, data in sent]
    assert [d[:2] for d in decoded_mcap] == expected
    assert decoded_rosbags == expected
    assert all(stamp == publish for _, _, stamp, publish in decoded_mcap)  # header stamp
    # 3. ours: the stored bytes, unchanged.
    assert [(m.topic, m.data) for m in BagReader([bag]).messages()] == sent


def test_writer_splits_by_duration(tmp_path):
    writer = BagWriter(tmp_path / "d", max_duration_s=1.0)
    writer.add_topic("/v", JOINT_STATE)
    for k in range(350):  # 3.5 s at 100 Hz
        writer.write("/v", joint_state_cdr(0.01 * k, ["a"], [k]), 10**9 + k * 10**7)
    writer.close()
    meta = yaml.safe_load(
        (tmp_path / "d/metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["relative_file_paths"] == [f"d_{i}.mcap" for i in range(4)]
    assert [f["message_count"] for f in meta["files"]] == [100, 100, 100, 50]
    assert all(f["duration"]["nanoseconds"] < 10**9 for f in meta["files"])
    values = [decode(m.data).position[0] for m in BagReader([tmp_path / "d"]).messages()]
    assert values == list(range(350))


def test_writer_refuses_an_existing_path(tmp_path):
    bag = tmp_path / "taken"
    bag.mkdir()
    (bag / "keep.txt").write_text("precious")
    with pytest.raises(BagError, match="already exists"):
        BagWriter(bag)
    assert (bag / "keep.txt").read_text() == "precious"


def test_bag_of_another_writer_trains_a_model(tmp_path):
    topics = simulated_topics(SYSTEM3, [0.8, -0.5], horizon=8.0, jitter=0.002)
    bag = write_rosbags_bag(tmp_path / "theirs", topics)
    reader = BagReader([bag])
    assert reader.problems == []
    assert reader.topics["/measured_output"].count == topics["/measured_output"]["t"].size
    model = tmp_path / "from_bag.pt"
    r = subprocess.run([str(BIN / "nn_smo_train"), "--config",
                        str(REPO / "config/sin_cos_oscillator.yaml"), "--bag", str(bag),
                        "--output", str(model), "--figures", str(tmp_path / "fig"), *TINY],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "y was linearly interpolated" in r.stderr  # the jittered stamps were resampled
    assert "2 training and 1 validation segment(s) of 201 samples" in r.stderr
    # Drawn: a blank axes is 2.0 KB at the figures' 80 dpi, a loss curve about 4.
    assert model.is_file() and (tmp_path / "fig/from_bag_loss.png").stat().st_size > 2500
    # The bag has the true state: an evaluation report and the estimate figure.
    assert "evaluation against the recorded true state" in r.stdout
    assert (tmp_path / "fig/from_bag_bag_estimate.png").stat().st_size > 5000
    from nn_smo_ros.core.model_file import load_model
    _, metadata = load_model(model)
    # Two bags train together: their segments add up.
    other = write_rosbags_bag(tmp_path / "theirs2", simulated_topics(SYSTEM3, [-0.3, 0.9], 8.0))
    r = subprocess.run([str(BIN / "nn_smo_train"), "--config",
                        str(REPO / "config/sin_cos_oscillator.yaml"),
                        "--bag", str(bag), str(other),
                        "--output", str(tmp_path / "two.pt"), "--figures", str(tmp_path / "fig"),
                        *TINY], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stderr.count("1 piece(s)") == 2  # one run per bag, never interleaved
    assert "5 training and 1 validation segment(s)" in r.stderr
    assert metadata["training"]["data_source"]["kind"] == "bag"
    assert metadata["training"]["data_source"]["resampled"] is True


def test_a_bag_trains_the_learned_riccati_gain_as_simulation_does(tmp_path):
    """``nn_smo_train --bag`` with ``training.design=riccati`` (issue 17): the same path."""
    bag = write_rosbags_bag(tmp_path / "theirs",
                            simulated_topics(SYSTEM3, [0.8, -0.5], horizon=8.0))
    model = tmp_path / "riccati_from_bag.pt"
    r = subprocess.run([str(BIN / "nn_smo_train"), "--config",
                        str(REPO / "config/sin_cos_oscillator.yaml"), "--bag", str(bag),
                        "--output", str(model), "--figures", str(tmp_path / "fig"), *TINY,
                        "--set", "training.design=riccati", "--set", "training.riccati_seeds=1",
                        "--set", "evaluation.transient=2.0"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "training the learned Riccati gain" in r.stderr
    assert "2 training and 1 validation segment(s) of 201 samples" in r.stderr
    assert "evaluation against the recorded true state" in r.stdout  # run as the file runs
    assert (tmp_path / "fig/riccati_from_bag_bag_estimate.png").stat().st_size > 5000
    from nn_smo_ros.core.model_file import RICCATI_FORMAT, load_model_file
    meta = load_model_file(model).metadata
    assert meta["format"] == RICCATI_FORMAT
    assert meta["training"]["data_source"]["kind"] == "bag"
    assert meta["training"]["trajectories"] == 2


def test_inputs_are_zero_order_held_onto_the_output_grid():
    t_u = np.array([0.0, 1.0, 2.5])
    u = np.array([[1.0], [2.0], [3.0]])
    held, before = hold(t_u, u, np.array([-0.5, 0.0, 0.99, 1.0, 2.0, 3.0]))
    assert held[:, 0].tolist() == [1.0, 1.0, 1.0, 2.0, 2.0, 3.0] and before == 1
    # Three tanks (p = 2): inputs from their own topic, at a lower rate than the output.
    topics = simulated_topics(TANKS, [0.5, 0.3, 0.1], horizon=40.0)
    spec = topics["/input"]
    tu, vals = spec["t"], spec["values"]
    change = np.nonzero(np.any(np.diff(vals, axis=0) != 0, axis=1))[0] + 1
    keep = np.unique(np.concatenate([[0], change]))  # only the changes were sent
    run = RecordedRun(topics["/measured_output"]["t"], topics["/measured_output"]["values"],
                      tu[keep], vals[keep])
    data = recorded_training_data(TANKS.with_overrides({"training.horizon": 10.0}), [run])
    assert data.train.u.shape[1:] == (101, 2)
    np.testing.assert_array_equal(data.train.u[0].numpy(), vals[:101])


def test_uniform_grid_resamples_jitter_and_cuts_at_dropouts():
    dt = 0.01
    t = np.arange(0, 3.0 + 1e-9, dt)
    t = np.delete(t, np.arange(100, 150))  # a 0.5 s dropout
    jittered = t + np.random.default_rng(0).uniform(-0.002, 0.002, t.shape)
    y = (2.0 * jittered + 1.0)[:, None]  # linear: interpolation is exact
    pieces, report = to_uniform_grid(jittered, y, np.zeros(0), np.zeros((0, 0)), dt)
    assert report.resampled and report.pieces == 2 and len(report.gaps) == 1
    for piece in pieces:
        np.testing.assert_allclose(np.diff(piece.t), dt, atol=1e-12)
        np.testing.assert_allclose(piece.y[:, 0], 2.0 * piece.t + 1.0, atol=1e-9)
        assert piece.u.shape == (piece.t.size, 0)
    assert "cut at gap(s)" in report.describe()
    assert [s.t.size for s in segments(pieces, 50)] == [50, 50, 50, 50, 50]
    # On-grid stamps are used as they are.
    pieces, report = to_uniform_grid(np.arange(10) * dt, np.arange(10.0)[:, None], [], [], dt)
    assert not report.resampled and pieces[0].y[:, 0].tolist() == list(range(10))


def test_missing_topic_lists_what_the_bag_has(tmp_path):
    topics = simulated_topics(SYSTEM3, [0.8, -0.5], horizon=1.0)
    bag = write_rosbags_bag(tmp_path / "b",
                            {"/y": topics["/measured_output"],
                             "/chatter": {"type": "std_msgs/msg/String", "count": 4}})
    with pytest.raises(BagError) as err:
        read_recording(BagReader([bag]), ["x1"], [], ["x1", "x2"], "/measured_output", "/input")
    text = str(err.value)
    assert "no measured output topic '/measured_output'" in text
    assert "/chatter (std_msgs/msg/String, 4 messages)" in text
    assert "/y (sensor_msgs/msg/JointState, 101 messages)" in text


def test_wrong_type_names_the_expected_one(tmp_path):
    bag = write_rosbags_bag(tmp_path / "b", {"/measured_output": {"type": "std_msgs/msg/String",
                                                                  "count": 5}})
    with pytest.raises(BagError,
                       match="is std_msgs/msg/String; expected sensor_msgs/msg/JointState"):
        read_recording(BagReader([bag]), ["x1"], [], [], "/measured_output", "/input")


def test_nan_samples_are_dropped_and_counted(tmp_path):
    topics = simulated_topics(SYSTEM3, [0.8, -0.5], horizon=1.0, nan_at=[3, 4, 50])
    topics["/measured_output"]["values"][7] = np.inf
    bag = write_rosbags_bag(tmp_path / "b", topics)
    samples = read_named_vectors(BagReader([bag]), "/measured_output", ["x1"])
    assert samples.t.size == 101 - 4 and dict(samples.skipped) == {"non_finite": 4}
    assert np.all(np.isfinite(samples.values))
    wrong = read_named_vectors(BagReader([bag]), "/measured_output", ["q"])
    assert wrong.t.size == 0 and wrong.skipped["wrong_names"] == 101


def test_cut_off_bag_is_refused_naming_the_file_and_keeps_the_old_model(tmp_path):
    bag = tmp_path / "cut"
    _write_ours(bag, n=400, chunk_bytes=8192)
    mcap_file = bag / "cut_0.mcap"
    full = mcap_file.stat().st_size
    with open(mcap_file, "r+b") as f:  # cut inside a chunk, as a crash would
        f.truncate(int(full * 0.6))
    reader = BagReader([bag])
    [problem] = reader.problems
    assert problem.file == mcap_file and 0 < problem.bytes_read <= int(full * 0.6)
    assert 0 < problem.messages_read < 800 and "cut off" in problem.reason
    # Every message that was read is intact (decodes, in order).
    stamps = [decode(m.data).header.stamp.sec for m in reader.messages(["/true_state"])]
    assert stamps == sorted(stamps) and len(stamps) > 50
    model = tmp_path / "model.pt"
    model.write_bytes(b"the model from yesterday")
    r = subprocess.run([str(BIN / "nn_smo_train"), "--bag", str(bag), "--output", str(model),
                        *TINY], capture_output=True, text=True, timeout=300)
    assert r.returncode == 2
    assert str(mcap_file) in r.stderr and f"of {int(full * 0.6)} bytes" in r.stderr
    assert "Traceback" not in r.stderr
    assert model.read_bytes() == b"the model from yesterday"
    # Asked to, it trains on the readable part.
    r = subprocess.run([str(BIN / "nn_smo_train"), "--bag", str(bag), "--output", str(model),
                        "--accept-damaged", "--figures", str(tmp_path), *TINY],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "using the readable part only" in r.stderr
    assert model.read_bytes() != b"the model from yesterday"


def test_corrupt_bytes_are_reported_not_decoded(tmp_path):
    bag = tmp_path / "bad"
    _write_ours(bag, n=400, chunk_bytes=8192)
    mcap_file = bag / "bad_0.mcap"
    data = bytearray(mcap_file.read_bytes())
    middle = len(data) // 2
    data[middle:middle + 64] = b"\xff" * 64
    mcap_file.write_bytes(bytes(data))
    reader = BagReader([mcap_file])  # a bare .mcap
    [problem] = reader.problems
    assert "corrupt" in problem.reason and problem.bytes_read < middle
    assert all(len(decode(m.data).position) in (1, 2) for m in reader.messages())


def test_not_a_bag(tmp_path):
    with pytest.raises(BagError, match="does not exist"):
        BagReader([tmp_path / "nothing"])
    (tmp_path / "notes.txt").write_text("x")
    with pytest.raises(BagError, match="not an MCAP file"):
        BagReader([tmp_path / "notes.txt"])
    (tmp_path / "empty").mkdir()
    with pytest.raises(BagError, match="holds no .mcap file"):
        BagReader([tmp_path / "empty"])
    shutil.rmtree(tmp_path / "empty")


def test_reader_takes_both_forms_of_type_names_and_flags_other_serialization(tmp_path):
    """
    Check that both forms of type names are read and other serializations are flagged.

    'sensor_msgs/JointState' (the older form, in a bag's schema and metadata) is read as
    sensor_msgs/msg/JointState, so the bag trainer takes it; a topic serialized otherwise
    than CDR is named by :meth:`BagReader.require_serialization`.
    """
    bag = tmp_path / "old_names"
    with BagWriter(bag) as writer:
        writer.add_topic("/measured_output", "sensor_msgs/JointState", [qos_profile_dict()])
        for k in range(5):
            writer.write("/measured_output", joint_state_cdr(0.01 * k, ["x1"], [0.5 * k]),
                         int(1e9 + 1e7 * k))
    reader = BagReader([bag])
    assert reader.topics["/measured_output"].type == JOINT_STATE
    assert {m.type for m in reader.messages()} == {JOINT_STATE}
    reader.require_serialization()  # cdr: nothing to say
    check_topic(reader, "/measured_output", "measured output")  # the bag trainer's check
    np.testing.assert_allclose(read_named_vectors(reader, "/measured_output", ["x1"]).values[:, 0],
                               [0.5 * k for k in range(5)])
    topics = simulated_topics(SYSTEM3, [0.8, -0.5], horizon=0.1)
    topics["/true_state"]["format"] = "wrong_format"
    foreign = BagReader([write_rosbags_bag(tmp_path / "foreign", topics)])
    with pytest.raises(BagError, match=r"^topic '/true_state' is serialized as 'wrong_format'; "
                                       r"only 'cdr' is supported"):
        foreign.require_serialization()


def test_the_bag_scorecard_ranks_observers_as_their_true_errors_do(tmp_path):
    """
    Check ``nn_smo_evaluate --bag``: scores from the measurements alone, checked on the truth.

    A noisy recording (σ = 0.05 on y) of system 3 with its true state: the shipped gain
    network (trained without noise) and an EKF tuned from the bag's measurements alone. The
    scorecard's prediction error must order them as their true state errors do, and a
    bag without the true state is scored all the same.
    """
    import json
    noisy = SYSTEM3.with_overrides({"simulation.measurement_noise_std": 0.05})
    topics = simulated_topics(noisy, [0.8, -0.5], horizon=15.0, seed=4)
    bag = write_rosbags_bag(tmp_path / "noisy", topics)
    card_path = tmp_path / "card.json"
    evaluate = [str(BIN / "nn_smo_evaluate"), "--config",
                str(REPO / "config/sin_cos_oscillator.yaml"), "--bag", str(bag)]
    r = subprocess.run([*evaluate, "--model", "gain_network/sin_cos_oscillator_x1.pt",
                        "--set", "observer.mode=nn", "--figures", str(tmp_path / "fig"),
                        "--json", str(card_path)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "| observer (nn) |" in r.stdout and "| EKF, tuned from the bag alone |" in r.stdout
    cards = json.loads(card_path.read_text())
    assert [c["name"] for c in cards] == ["observer (nn)", "EKF, tuned from the bag alone"]
    for c in cards:
        assert c["prediction_steps"] == 20 and 0.04 < c["innovation_rms"] < 1.0, c
        assert abs(c["innovation_mean"][0]) < 0.02 and c["true_rmse"] is not None, c
    observer, ekf = cards
    assert observer["nis"] is None  # a gain network has no covariance to normalise by
    # The EKF tuned from the bag alone: NIS_k = e_k² / S_k with S_k >= r, so its mean is at
    # most the innovations' mean square over r; the band lies about m = 1.
    nis = ekf["nis"]
    assert 0 < nis["mean"] <= 1.01 * ekf["innovation_rms"] ** 2 / ekf["params"]["r"], ekf
    assert nis["band_low"] < 1 < nis["band_high"]
    assert "NIS (95 % band)" in r.stdout
    by_prediction = sorted(cards, key=lambda c: c["prediction_rmse"])
    by_truth = sorted(cards, key=lambda c: c["true_rmse"])
    assert [c["name"] for c in by_prediction] == [c["name"] for c in by_truth], cards
    assert (tmp_path / "fig" / "sin_cos_oscillator_x1_scorecard.png").stat().st_size > 2500
    # The shipped learned Riccati gain carries a covariance too. Trained on noisier outputs
    # (σ = 0.075) than this bag's 0.05, it expects larger innovations than it meets: its
    # NIS lies below the band, and the scorecard says so.
    r = subprocess.run([*evaluate, "--figures", str(tmp_path / "fig_riccati"), "--json",
                        str(card_path)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and "| observer (riccati) |" in r.stdout, r.stderr
    riccati = json.loads(card_path.read_text())[0]
    assert 0 < riccati["nis"]["mean"] < riccati["nis"]["band_low"], riccati
    del topics["/true_state"]
    bare = write_rosbags_bag(tmp_path / "bare", topics)
    r = subprocess.run([str(BIN / "nn_smo_evaluate"), "--config",
                        str(REPO / "config/sin_cos_oscillator.yaml"), "--bag", str(bare),
                        "--figures", str(tmp_path / "fig2")], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0 and "| EKF, tuned from the bag alone |" in r.stdout, r.stderr
