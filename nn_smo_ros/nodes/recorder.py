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
``bag_recorder``: record topics into a rosbag2 MCAP bag (what ``ros2 bag record -s mcap`` does).

By default it records the plant's and the observer's topics in its namespace
(``measured_output``, ``input``, ``true_state``, ``estimated_state``, ``estimated_output``,
``output_error``) and ``/diagnostics``; ``recorder.topics`` names others, and
``recorder.all_topics`` takes every topic it discovers. Topics are subscribed as they
appear, with a QoS that matches their publishers (the package's own topics, whose types
and QoS the configuration fixes, are subscribed at once, so that a plant started after the
recorder loses no first sample), and their serialized messages are
stored as received: receive time as log time, ``header.stamp`` as publish time where the
type starts with a header. The open chunk is synced every ``recorder.flush_period`` and
the bag is finished cleanly on SIGINT/SIGTERM.

Usage (flags are shorthands for the ``recorder.*`` parameters)::

    bag_recorder -o my_bag [--topics /a /b | -a] [-b BYTES] [-d SECONDS] [--ros-args ...]
"""
from __future__ import annotations

import argparse
import struct
import sys
import time
from collections import Counter
from typing import Dict, List, Optional

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ..bag.rosbag2 import BagError, BagWriter, qos_profile_dict
from ..config import ConfigError
from .interfaces import import_message_type, starts_with_header
from .messages import (ESTIMATED_OUTPUT, ESTIMATED_STATE, INPUT, MEASURED_OUTPUT, OUTPUT_ERROR,
                       TRUE_STATE, estimate_qos, measurement_qos)
from .parameters import declare_config
from .runner import cli_overrides, run_node

#: The plant's and the observer's topics: name -> (type, QoS kind). Recorded by default.
OWN_TOPICS = {
    **{t: ("sensor_msgs/msg/JointState", "measurement")
       for t in (MEASURED_OUTPUT, INPUT, TRUE_STATE)},
    **{t: ("sensor_msgs/msg/JointState", "estimate")
       for t in (ESTIMATED_STATE, ESTIMATED_OUTPUT, OUTPUT_ERROR)},
    "/diagnostics": ("diagnostic_msgs/msg/DiagnosticArray", "estimate"),
}
# Topics a recorder never takes with all_topics (the graph's own bookkeeping).
_SKIP = ("/rosout", "/parameter_events")


def _duration(d) -> Dict[str, int]:
    ns = d.nanoseconds
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def offered_qos(profile: QoSProfile) -> Dict:
    """Return a publisher's QoS as rosbag2 stores it in ``offered_qos_profiles``."""
    def name(policy) -> str:
        return policy.name.lower()

    return qos_profile_dict(
        history=name(profile.history), depth=profile.depth,
        reliability=name(profile.reliability), durability=name(profile.durability),
        liveliness=name(profile.liveliness), deadline=_duration(profile.deadline),
        lifespan=_duration(profile.lifespan),
        liveliness_lease_duration=_duration(profile.liveliness_lease_duration))


def header_stamp_ns(data: bytes) -> Optional[int]:
    """
    ``header.stamp`` of a CDR message whose first field is a std_msgs/Header, in ns.

    The stamp is the first thing after the 4-byte encapsulation header (int32 sec,
    uint32 nanosec), so it is read without deserializing the message.
    """
    if len(data) < 12:
        return None
    order = "<" if data[1] & 1 else ">"
    sec, nanosec = struct.unpack_from(order + "iI", data, 4)
    return sec * 1_000_000_000 + nanosec


class BagRecorderNode(Node):
    """Records topics into a bag (see the module docstring)."""

    def __init__(self, node_name: str = "bag_recorder", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        self.writer: Optional[BagWriter] = None
        cfg = declare_config(self, "bag_recorder")
        self.cfg = cfg
        output = cfg.recorder.output or time.strftime("rosbag2_%Y_%m_%d-%H_%M_%S")
        explicit = cfg.recorder.topics
        self.all_topics = cfg.recorder.all_topics
        wanted = explicit if explicit else ([] if self.all_topics else list(OWN_TOPICS))
        self.wanted = {self.resolve_topic_name(t) for t in wanted}
        try:
            self.writer = BagWriter(output, cfg.recorder.max_bag_size,
                                    cfg.recorder.max_bag_duration, cfg.recorder.chunk_size)
        except BagError as err:
            raise ConfigError(str(err)) from None
        self.counts: Counter = Counter()
        self._subs: Dict[str, object] = {}
        self._refused: set = set()
        self._subscribe_known_topics()
        self.create_timer(cfg.recorder.discovery_period, self._discover)
        self.create_timer(cfg.recorder.flush_period, self.writer.flush)
        self._discover()
        self.get_logger().info(
            f"recording to {self.writer.path}: "
            + ("every topic" if self.all_topics and not explicit
               else ", ".join(sorted(self.wanted))))

    def _subscribe_known_topics(self) -> None:
        """Subscribe now to the wanted topics of the plant and the observer."""
        # Keep last: a burst larger than the history while this process lags is lost
        # (DDS overwrites the oldest unread sample), hence at least 1000, more on request.
        depth = max(1000, self.cfg.qos.depth)
        qos = {"measurement": measurement_qos(self.cfg.qos.reliability, depth),
               "estimate": estimate_qos(depth)}
        for topic, (type_name, kind) in OWN_TOPICS.items():
            name = self.resolve_topic_name(topic)
            if name in self.wanted:
                self._subscribe(name, type_name, qos[kind], [], "")

    def _subscribe(self, name: str, type_name: str, qos: QoSProfile, offered: List[Dict],
                   type_hash: str) -> None:
        try:
            msg_type = import_message_type(type_name)
            self.writer.add_topic(name, type_name, offered, type_hash)
        except (ImportError, BagError) as err:
            self._refuse(name, str(err))
            return
        self._subs[name] = self.create_subscription(
            msg_type, name, self._callback(name, starts_with_header(msg_type)), qos, raw=True)
        self.get_logger().info(f"subscribed to {name} ({type_name}, "
                               f"{qos.reliability.name.lower()})")

    def _discover(self) -> None:
        for name, types in self.get_topic_names_and_types():
            if name in self._subs and not self.writer.topics[name].qos:
                # Subscribed ahead: note what its publishers offer, once they appear.
                publishers = self.get_publishers_info_by_topic(name)
                if publishers:
                    topic = self.writer.topics[name]
                    topic.qos = [offered_qos(p.qos_profile) for p in publishers]
                    topic.type_hash = str(publishers[0].topic_type_hash)
                continue
            if name in self._subs or name in self._refused:
                continue
            if not (name in self.wanted or (self.all_topics and not self.cfg.recorder.topics
                                            and name not in _SKIP)):
                continue
            if len(types) != 1:
                self._refuse(name, f"it has several types {types}")
                continue
            type_name = types[0]
            publishers = self.get_publishers_info_by_topic(name)
            if not publishers:
                continue
            profiles = [p.qos_profile for p in publishers]
            # Like rosbag2: reliable/transient-local only if every publisher offers it, so
            # that the subscription matches them all.
            reliable = all(p.reliability == ReliabilityPolicy.RELIABLE for p in profiles)
            latched = all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in profiles)
            qos = QoSProfile(
                history=HistoryPolicy.KEEP_LAST, depth=1000,
                reliability=(ReliabilityPolicy.RELIABLE if reliable
                             else ReliabilityPolicy.BEST_EFFORT),
                durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                            else DurabilityPolicy.VOLATILE))
            self._subscribe(name, type_name, qos, [offered_qos(p) for p in profiles],
                            str(publishers[0].topic_type_hash))

    def _refuse(self, name: str, why: str) -> None:
        self._refused.add(name)
        self.get_logger().warn(f"not recording {name}: {why}")

    def _callback(self, topic: str, stamped: bool):
        writer, counts, clock = self.writer, self.counts, self.get_clock()

        def on_message(data: bytes) -> None:
            log_time = clock.now().nanoseconds
            publish_time = header_stamp_ns(data) if stamped else None
            writer.write(topic, data, log_time, publish_time)
            counts[topic] += 1
        return on_message

    def destroy_node(self) -> None:
        """Finish the bag, then the node."""
        if self.writer is not None and not self.writer.closed:
            self.writer.close()
            # Plain stderr: after SIGINT the context (and so /rosout) is already gone.
            print(f"[bag_recorder] bag {self.writer.path} closed: "
                  f"{self.writer.message_count} messages in "
                  f"{len(self.writer.files)} file(s); " + ", ".join(
                      f"{t} {n}" for t, n in sorted(self.counts.items())), file=sys.stderr)
        super().destroy_node()


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="bag_recorder",
                                     description=__doc__.strip().splitlines()[0])
    parser.add_argument("-o", "--output", help="bag directory to create (recorder.output)")
    parser.add_argument("--topics", nargs="+", help="topics to record (recorder.topics)")
    parser.add_argument("-a", "--all", action="store_true",
                        help="record every discovered topic (recorder.all_topics)")
    parser.add_argument("-b", "--max-bag-size", type=int,
                        help="split at this many bytes per file (recorder.max_bag_size)")
    parser.add_argument("-d", "--max-bag-duration", type=float,
                        help="split after this many seconds per file (recorder.max_bag_duration)")
    return parser


def main(args: Optional[List[str]] = None) -> int:
    """Console-script entry point."""
    argv = sys.argv[1:] if args is None else list(args)
    ros_args = cli_overrides(build_parser(), argv, {
        "output": "recorder.output", "topics": "recorder.topics", "all": "recorder.all_topics",
        "max_bag_size": "recorder.max_bag_size", "max_bag_duration": "recorder.max_bag_duration"})
    return run_node(BagRecorderNode, "bag_recorder", ros_args)


if __name__ == "__main__":
    sys.exit(main())
