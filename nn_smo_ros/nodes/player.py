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
``bag_player``: publish a bag's messages with their recorded timing (``ros2 bag play``).

Plays bag directories or bare ``.mcap`` files (any rosbag2 writer), in log-time order,
republishing the stored serialized messages unchanged with the QoS they were offered
with. Options (the ``player.*`` parameters): a rate factor, looping, a topic selection,
remapping ``from:=to``, ``/clock`` at a given rate, a start delay, and waiting for
subscribers.

Start policy: nothing is played until every played topic has its subscribers
(``player.wait_for_subscribers``, 1 by default, per topic by ``player.wait_for_topics``
'TOPIC=N'), logged with the nodes that listen, then ``player.delay`` (0.5 s) more so that
the subscribers match the player too. ``ros2 bag play`` starts at once (its ``--delay``
only adds a pause): a subscriber that has not matched yet loses the start of the bag,
which for an observer is the transient; its ``--wait-for-all-acked`` waits for reliable
acknowledgements after each message, which helps once subscribers have matched, not
before.

A damaged file is played up to its last readable record, with a warning that says how far
that was. The node exits when the bag has been played (unless looping) and
its reliable subscribers have acknowledged the last messages (at most 5 s per topic).

As ``ros2 bag play``: a bag with any topic serialized otherwise than ``cdr`` is refused
whole (exit status 2, naming the topics and their formats), and type names written the
older way, ``pkg/Type``, are played as ``pkg/msg/Type``.

Usage::

    bag_player my_bag [-r 2.0] [-l] [--topics /a /b] [--remap /a:=/b] [--clock 100]
               [--wait-for-subscribers N] [--wait-for-topics /a=2] [--delay S]
"""
from __future__ import annotations

import argparse
import sys
import time
from typing import Dict, List, Optional

from builtin_interfaces.msg import Time
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from ..bag.rosbag2 import BagError, BagReader
from ..config import ConfigError
from .interfaces import import_message_type
from .parameters import declare_config
from .qos_events import endpoint_nodes, wait_for_acknowledgements
from .runner import cli_overrides, run_node


def playback_qos(offered: List[Dict]) -> QoSProfile:
    """Return the QoS to republish with: the recorded publishers' reliability and durability."""
    first = offered[0] if offered else {}
    reliable = str(first.get("reliability", "reliable")).lower() in ("reliable", "1")
    latched = str(first.get("durability", "volatile")).lower() in ("transient_local", "1")
    depth = max(int(first.get("depth", 0) or 0), 100)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def parse_remaps(rules: List[str]) -> Dict[str, str]:
    """``['/a:=/b']`` -> ``{'/a': '/b'}``; ConfigError on a malformed rule."""
    out = {}
    for rule in rules:
        src, sep, dst = rule.partition(":=")
        if not sep or not src or not dst:
            raise ConfigError(f"player.remap entry '{rule}': expected 'from:=to'")
        out[src] = dst
    return out


class BagPlayerNode(Node):
    """Publishes a bag (see the module docstring); ``finished`` once it has been played."""

    def __init__(self, node_name: str = "bag_player", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        cfg = declare_config(self, "bag_player")
        self.cfg = cfg
        if not cfg.player.bag:
            raise ConfigError("no bag to play: give one (bag_player BAG, or player.bag)")
        try:
            self.reader = BagReader(cfg.player.bag)
        except BagError as err:
            raise ConfigError(str(err)) from None
        for problem in self.reader.problems:
            self.get_logger().warn(f"playing what is readable: {problem.describe()}")
        try:
            # Before any topic selection: ros2 bag play refuses the whole bag at open.
            self.reader.require_serialization()
        except BagError as err:
            raise ConfigError(f"cannot play {', '.join(cfg.player.bag)}: {err}") from None
        remap = parse_remaps(cfg.player.remap)
        selected = cfg.player.topics
        missing = [t for t in selected if t not in self.reader.topics]
        if missing:
            raise ConfigError(f"player.topics {missing} are not in the bag; it has: "
                              f"{self.reader.describe_topics()}")
        names = selected or sorted(self.reader.topics)
        self.publishers_by_topic = {}
        for name in names:
            info = self.reader.topics[name]
            try:
                msg_type = import_message_type(info.type)
            except ImportError as err:
                self.get_logger().warn(f"not playing {name}: {err}")
                continue
            self.publishers_by_topic[name] = self.create_publisher(
                msg_type, remap.get(name, name), playback_qos(info.offered_qos))
        self.messages = [m for m in self.reader.messages(self.publishers_by_topic)]
        if not self.messages:
            raise ConfigError(f"nothing to play in {', '.join(cfg.player.bag)} "
                              f"({self.reader.describe_topics()})")
        self.rate = cfg.player.rate
        self.loop = cfg.player.loop
        self.clock_pub = (self.create_publisher(Clock, "/clock", 10) if cfg.player.clock
                          else None)
        self.clock_period_ns = int(1e9 / cfg.player.clock) if cfg.player.clock else 0
        self.published = 0
        self.loops = 0
        self.finished = False
        self._started_at = time.monotonic()
        self._subscribed_at: Optional[float] = None
        self._next_wait_log = 0.0
        self.wanted = self._wanted_subscribers()
        self._origin: Optional[float] = None
        self._index = 0
        self._next_clock = 0
        self.create_timer(0.001, self._tick)
        span = (self.messages[-1].log_time - self.messages[0].log_time) * 1e-9
        self.get_logger().info(
            f"playing {len(self.messages)} messages ({span:.2f} s of log time) on "
            f"{', '.join(remap.get(n, n) for n in self.publishers_by_topic)} at {self.rate}x"
            + (", looping" if self.loop else ""))

    def _wanted_subscribers(self) -> Dict[str, int]:
        """
        Return the subscribers each played topic needs before playing, by bag topic name.

        ``player.wait_for_subscribers``, overridden per topic by ``player.wait_for_topics``
        entries 'TOPIC=N' (TOPIC as in the bag or as remapped).
        """
        wanted = {name: self.cfg.player.wait_for_subscribers
                  for name in self.publishers_by_topic}
        published = {pub.topic_name: name for name, pub in self.publishers_by_topic.items()}
        for entry in self.cfg.player.wait_for_topics:
            topic, sep, count = entry.rpartition("=")
            name = topic if topic in wanted else published.get(topic)
            if not sep or not count.strip().isdigit() or name is None:
                raise ConfigError(
                    f"player.wait_for_topics entry '{entry}': expected 'TOPIC=N' with TOPIC one "
                    f"of the played topics {sorted(wanted)} (or their remapped names) and N a "
                    "count of subscribers")
            wanted[name] = int(count)
        return wanted

    def _subscribers(self, name: str) -> str:
        """'2 (observer, test_harness)': who listens to a played topic, for the log."""
        pub = self.publishers_by_topic[name]
        nodes = endpoint_nodes(self.get_subscriptions_info_by_topic(pub.topic_name))
        return f"{pub.get_subscription_count()}" + (f" ({', '.join(nodes)})" if nodes else "")

    def _ready(self) -> bool:
        """
        Return whether playing may start.

        True once every played topic has its subscribers (or the wait was given up on), then
        ``player.delay`` more.
        """
        now = time.monotonic()
        if self._subscribed_at is None:
            short = {name: (pub.get_subscription_count(), self.wanted[name])
                     for name, pub in self.publishers_by_topic.items()
                     if pub.get_subscription_count() < self.wanted[name]}
            if short:
                waited = now - self._started_at
                what = ", ".join(f"{self.publishers_by_topic[n].topic_name} {have} of {want}"
                                 for n, (have, want) in sorted(short.items()))
                timeout = self.cfg.player.wait_timeout
                if timeout <= 0 or waited <= timeout:
                    if now >= self._next_wait_log:
                        self._next_wait_log = now + 5.0
                        self.get_logger().info(f"waiting for subscribers: {what} (for "
                                               f"{waited:.0f} s; player.wait_for_subscribers / "
                                               "player.wait_for_topics)")
                    return False
                self.get_logger().warn(f"subscribers still missing after player.wait_timeout = "
                                       f"{timeout} s: {what}; playing anyway")
            self._subscribed_at = now
            self.get_logger().info("subscribers: " + "; ".join(
                f"{self.publishers_by_topic[n].topic_name} {self._subscribers(n)}"
                for n in sorted(self.publishers_by_topic)))
        # A publisher sees a subscriber before that subscriber has matched it, and a
        # volatile subscriber misses what came before: the delay lets both sides match.
        return now - self._subscribed_at >= self.cfg.player.delay

    def _tick(self) -> None:
        if self.finished:
            return
        if self._origin is None:
            if not self._ready():
                return
            self._origin = time.monotonic()
        first = self.messages[0].log_time
        # Bag time that is due now.
        due = first + int((time.monotonic() - self._origin) * self.rate * 1e9)
        if self.clock_pub is not None and due >= self._next_clock:
            self.clock_pub.publish(Clock(clock=Time(sec=due // 1_000_000_000,
                                                    nanosec=due % 1_000_000_000)))
            self._next_clock = due + self.clock_period_ns
        while self._index < len(self.messages) and self.messages[self._index].log_time <= due:
            msg = self.messages[self._index]
            self.publishers_by_topic[msg.topic].publish(msg.data)
            self.published += 1
            self._index += 1
        if self._index >= len(self.messages):
            self.loops += 1
            if self.loop:
                self._index = 0
                self._origin = time.monotonic()
                self._next_clock = 0
            else:
                self._wait_for_delivery()
                self.finished = True
                self.get_logger().info(f"played {self.published} messages")

    def _wait_for_delivery(self, timeout_s: float = 5.0) -> None:
        """
        Before exiting, let reliable subscribers acknowledge what was published.

        The node is destroyed right after ``finished``, and samples still in flight then are
        lost (a CI run under load saw the last few of 201 never arrive).
        """
        wait_for_acknowledgements(self.publishers_by_topic.values(), timeout_s,
                                  self.get_logger().warn)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="bag_player",
                                     description=__doc__.strip().splitlines()[0])
    parser.add_argument("bag", nargs="*", help="bag directories or .mcap files (player.bag)")
    parser.add_argument("-r", "--rate", type=float, help="rate factor (player.rate)")
    parser.add_argument("-l", "--loop", action="store_true", help="loop (player.loop)")
    parser.add_argument("--topics", nargs="+", help="topics to play (player.topics)")
    parser.add_argument("--remap", nargs="+", metavar="FROM:=TO",
                        help="rename topics (player.remap)")
    parser.add_argument("--clock", type=float, nargs="?", const=100.0, metavar="HZ",
                        help="publish /clock (default 100 Hz) (player.clock)")
    parser.add_argument("--delay", type=float, help="seconds before playing (player.delay)")
    parser.add_argument("--wait-for-subscribers", type=int, metavar="N",
                        help="start once each topic has N subscribers, default 1 "
                             "(player.wait_for_subscribers)")
    parser.add_argument("--wait-for-topics", nargs="+", metavar="TOPIC=N",
                        help="per-topic subscriber counts (player.wait_for_topics)")
    return parser


def main(args: Optional[List[str]] = None) -> int:
    """Console-script entry point."""
    argv = sys.argv[1:] if args is None else list(args)
    ros_args = cli_overrides(build_parser(), argv, {
        "bag": "player.bag", "rate": "player.rate", "loop": "player.loop",
        "topics": "player.topics", "remap": "player.remap", "clock": "player.clock",
        "delay": "player.delay", "wait_for_subscribers": "player.wait_for_subscribers",
        "wait_for_topics": "player.wait_for_topics"})
    return run_node(BagPlayerNode, "bag_player", ros_args)


if __name__ == "__main__":
    sys.exit(main())
