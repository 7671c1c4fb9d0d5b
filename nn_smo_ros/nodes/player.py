"""``bag_player``: publish a bag's messages with their recorded timing (``ros2 bag play``).

Plays bag directories or bare ``.mcap`` files (any rosbag2 writer), in log-time order,
republishing the stored serialized messages unchanged with the QoS they were offered
with. Options (the ``player.*`` parameters): a rate factor, looping, a topic selection,
remapping ``from:=to``, ``/clock`` at a given rate, a start delay and waiting for
subscribers. A damaged file is played up to its last readable record, with a warning that
says how far that was. The node exits when the bag has been played (unless looping) and
its reliable subscribers have acknowledged the last messages (at most 5 s per topic).

Usage::

    bag_player my_bag [-r 2.0] [-l] [--topics /a /b] [--remap /a:=/b] [--clock 100]
"""
from __future__ import annotations

import argparse
import sys
import time
from typing import Dict, List, Optional

from builtin_interfaces.msg import Time
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from ..bag.rosbag2 import BagError, BagReader
from ..config import ConfigError
from .interfaces import import_message_type
from .parameters import declare_config
from .runner import cli_overrides, run_node


def playback_qos(offered: List[Dict]) -> QoSProfile:
    """The QoS to republish with: the recorded publishers' reliability and durability."""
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
        cfg = declare_config(self)
        self.cfg = cfg
        if not cfg["player.bag"]:
            raise ConfigError("no bag to play: give one (bag_player BAG, or player.bag)")
        try:
            self.reader = BagReader(cfg["player.bag"])
        except BagError as err:
            raise ConfigError(str(err)) from None
        for problem in self.reader.problems:
            self.get_logger().warn(f"playing what is readable: {problem.describe()}")
        remap = parse_remaps(cfg["player.remap"])
        selected = cfg["player.topics"]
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
            raise ConfigError(f"nothing to play in {cfg['player.bag']} "
                              f"({self.reader.describe_topics()})")
        self.rate = cfg["player.rate"]
        self.loop = cfg["player.loop"]
        self.clock_pub = self.create_publisher(Clock, "/clock", 10) if cfg["player.clock"] else None
        self.clock_period_ns = int(1e9 / cfg["player.clock"]) if cfg["player.clock"] else 0
        self.published = 0
        self.loops = 0
        self.finished = False
        self._started_at = time.monotonic()
        self._subscribed_at: Optional[float] = None
        self._origin: Optional[float] = None
        self._index = 0
        self._next_clock = 0
        self.create_timer(0.001, self._tick)
        span = (self.messages[-1].log_time - self.messages[0].log_time) * 1e-9
        self.get_logger().info(
            f"playing {len(self.messages)} messages ({span:.2f} s of log time) on "
            f"{', '.join(remap.get(n, n) for n in self.publishers_by_topic)} at {self.rate}x"
            + (", looping" if self.loop else ""))

    def _ready(self) -> bool:
        """Subscribers there (or given up on), then ``player.delay`` more."""
        now = time.monotonic()
        if self._subscribed_at is None:
            wanted = self.cfg["player.wait_for_subscribers"]
            if wanted > 0 and not all(p.get_subscription_count() >= wanted
                                      for p in self.publishers_by_topic.values()):
                if now - self._started_at <= self.cfg["player.wait_timeout"]:
                    return False
                self.get_logger().warn("not every topic has its subscribers after "
                                       f"{self.cfg['player.wait_timeout']} s; playing anyway")
            self._subscribed_at = now
        # A publisher sees a subscriber before that subscriber has matched it, and a
        # volatile subscriber misses what came before: the delay lets both sides match.
        return now - self._subscribed_at >= self.cfg["player.delay"]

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
        """Before exiting, let reliable subscribers acknowledge what was published: the node
        is destroyed right after ``finished``, and samples still in flight then are lost
        (a CI run under load saw the last few of 201 never arrive)."""
        for topic, pub in self.publishers_by_topic.items():
            if not pub.wait_for_all_acked(Duration(seconds=timeout_s)):
                self.get_logger().warn(f"{topic}: not every subscriber acknowledged the last "
                                       f"messages within {timeout_s} s; exiting anyway")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="bag_player", description=__doc__.splitlines()[0])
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
                        help="start once each topic has N subscribers (player.wait_for_subscribers)")
    return parser


def main(args: Optional[List[str]] = None) -> int:
    """Console-script entry point."""
    argv = sys.argv[1:] if args is None else list(args)
    ros_args = cli_overrides(build_parser(), argv, {
        "bag": "player.bag", "rate": "player.rate", "loop": "player.loop",
        "topics": "player.topics", "remap": "player.remap", "clock": "player.clock",
        "delay": "player.delay", "wait_for_subscribers": "player.wait_for_subscribers"})
    return run_node(BagPlayerNode, "bag_player", ros_args)


if __name__ == "__main__":
    sys.exit(main())
