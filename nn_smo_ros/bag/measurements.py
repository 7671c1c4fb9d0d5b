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
Measurements out of bags: the named-vector topics of the plant as arrays.

The bag's own ``ros2msg`` schemas decode the messages (``mcap_ros2``), so a bag from any
writer is read without rclpy. Each topic is checked before anything is extracted: it must
exist and be a ``sensor_msgs/msg/JointState``; bad samples (non-finite values, wrong
length or names) are counted and skipped, never silently used.
"""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np
from mcap_ros2.decoder import DecoderFactory

from .rosbag2 import BagError, BagReader, RawMessage

JOINT_STATE = "sensor_msgs/msg/JointState"


@dataclass
class TopicSamples:
    """Samples of one named-vector topic: stamps (s), values, and what was skipped."""

    topic: str
    t: np.ndarray
    values: np.ndarray
    skipped: Counter = field(default_factory=Counter)
    unstamped: int = 0

    def describe(self) -> str:
        text = f"{self.topic}: {self.t.size} samples"
        if self.skipped:
            text += " (skipped " + ", ".join(f"{n} {why}" for why, n in sorted(
                self.skipped.items())) + ")"
        if self.unstamped:
            text += " (never stamped: receive times used)"
        return text


class Decoder:
    """Decode :class:`RawMessage` s with the schema stored in the bag (cached per schema)."""

    def __init__(self) -> None:
        self._factory = DecoderFactory()
        self._cache: Dict[Tuple[int, str], object] = {}

    def __call__(self, msg: RawMessage):
        key = (id(msg.schema), msg.channel.message_encoding)
        decode = self._cache.get(key)
        if decode is None:
            if msg.schema is None or not msg.schema.data:
                raise BagError(f"topic '{msg.topic}' has no message definition in the bag; "
                               "cannot decode it without ROS")
            decode = self._factory.decoder_for(msg.channel.message_encoding, msg.schema)
            if decode is None:
                raise BagError(f"topic '{msg.topic}': no decoder for encoding "
                               f"'{msg.channel.message_encoding}' / schema encoding "
                               f"'{msg.schema.encoding}' (expected cdr / ros2msg)")
            self._cache[key] = decode
        return decode(msg.data)


def check_topic(reader: BagReader, topic: str, role: str) -> None:
    """:class:`BagError` unless ``topic`` is in the bag as a JointState."""
    info = reader.topics.get(topic)
    if info is None:
        raise BagError(f"the bag has no {role} topic '{topic}'; it has: "
                       f"{reader.describe_topics()} (set the topic with the option or the YAML)")
    if info.type != JOINT_STATE:
        raise BagError(f"{role} topic '{topic}' is {info.type}; expected {JOINT_STATE} "
                       "(a stamped, named vector)")


def read_named_vectors(reader: BagReader, topic: str, names: Sequence[str],
                       decoder: Optional[Decoder] = None) -> TopicSamples:
    """
    Stamps and values of a JointState topic whose ``position`` holds ``names``.

    The sample time is ``header.stamp`` (the log time if no message of the topic has a
    stamp: a driver that never stamps). Messages
    with non-finite values, the wrong number of values or other names are skipped and
    counted by reason.
    """
    decoder = decoder or Decoder()
    t: List[float] = []
    log_times: List[float] = []
    values: List[np.ndarray] = []
    skipped: Counter = Counter()
    unstamped = 0
    for raw in reader.messages([topic]):
        try:
            msg = decoder(raw)
        except BagError:
            raise
        except Exception:  # noqa: BLE001 - a message its own schema cannot decode
            skipped["undecodable"] += 1
            continue
        v = np.asarray(msg.position, dtype=np.float64)
        if v.shape[0] != len(names):
            skipped["wrong_length"] += 1
            continue
        if msg.name and list(msg.name) != list(names):
            skipped["wrong_names"] += 1
            continue
        if not np.all(np.isfinite(v)):
            skipped["non_finite"] += 1
            continue
        t.append(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)
        log_times.append(raw.log_time * 1e-9)
        values.append(v)
    arr = np.stack(values) if values else np.zeros((0, len(names)))
    stamps = np.asarray(t)
    if stamps.size and not stamps.any():  # a driver that never stamps: use receive times
        stamps, unstamped = np.asarray(log_times), stamps.size
    return TopicSamples(topic, stamps, arr, skipped, unstamped)


@dataclass
class Recording:
    """A plant's recorded output, input and (optionally) true state."""

    output: TopicSamples
    input: Optional[TopicSamples]
    state: Optional[TopicSamples]
    problems: List[str]

    def describe(self) -> str:
        parts = [self.output.describe()]
        if self.input is not None:
            parts.append(self.input.describe())
        if self.state is not None:
            parts.append(self.state.describe() + " (ground truth: evaluation only)")
        return "\n".join(f"  {p}" for p in parts)


def read_recording(reader: BagReader, output_names: Sequence[str], input_names: Sequence[str],
                   state_names: Sequence[str], output_topic: str, input_topic: str,
                   state_topic: str = "") -> Recording:
    """
    Read the plant's topics out of a bag, checked first (see :func:`check_topic`).

    ``input_topic`` is required when the plant has inputs; ``state_topic`` is optional
    (used when present). Raises :class:`BagError` when the output has no usable sample.
    """
    check_topic(reader, output_topic, "measured output")
    if input_names:
        check_topic(reader, input_topic, "input")
    decoder = Decoder()
    output = read_named_vectors(reader, output_topic, output_names, decoder)
    if output.t.size < 2:
        raise BagError(f"measured output topic '{output_topic}' has {output.t.size} usable "
                       f"sample(s) of {list(output_names)}; {output.describe()}")
    inputs = read_named_vectors(reader, input_topic, input_names, decoder) if input_names else None
    if inputs is not None and inputs.t.size == 0:
        raise BagError(f"input topic '{input_topic}' has no usable sample of "
                       f"{list(input_names)}; {inputs.describe()}")
    state = None
    if (state_topic and state_topic in reader.topics
            and reader.topics[state_topic].type == JOINT_STATE):
        state = read_named_vectors(reader, state_topic, state_names, decoder)
        if state.t.size < 2:
            state = None
    return Recording(output, inputs, state, [p.describe() for p in reader.problems])
