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
Incompatible-QoS warnings for the nodes' publishers and subscriptions.

DDS silently refuses to connect a publisher and a subscription whose QoS do not match
(a best-effort publisher and a reliable subscription, a transient-local subscription and
a volatile publisher, ...): no message flows and nothing fails. rclpy reports it as an
event on either side; these callbacks turn it into a warning that names the topic, the
policy and what this side offers or requests, and count it per topic (the observer shows
the counts in ``/diagnostics``).
"""
from __future__ import annotations

from collections import Counter
from typing import Callable, Iterable, Optional

from rclpy.duration import Duration
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import QoSPolicyKind, QoSProfile


def policy_name(kind) -> str:
    """``RELIABILITY``, ``DURABILITY``, ... for an event's ``last_policy_kind``."""
    try:
        return QoSPolicyKind(int(kind)).name
    except ValueError:
        return f"policy #{int(kind)}"


def _describe(qos: QoSProfile) -> str:
    return (f"{qos.reliability.name.lower()}, {qos.durability.name.lower()}, "
            f"{qos.history.name.lower()} {qos.depth}")


def _warn(node: Node, counts: Counter, topic: str, qos: QoSProfile, side: str, event) -> None:
    counts[topic] += max(int(event.total_count_change), 1)
    other = "subscription" if side == "publisher" else "publisher"
    verb = "offers" if side == "publisher" else "requests"
    node.get_logger().warn(
        f"incompatible QoS on {topic}: a {other} does not match this {side} "
        f"(policy {policy_name(event.last_policy_kind)}; this {side} {verb} "
        f"{_describe(qos)}); no messages flow between them "
        f"({event.total_count} incompatible so far)")


def endpoint_nodes(infos) -> list:
    """
    Return the sorted '/namespace/node' names of the endpoints in ``infos``, for logs.

    ``infos`` as rclpy's ``get_publishers_info_by_topic`` /
    ``get_subscriptions_info_by_topic`` return them.
    """
    return sorted(f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in infos)


def publisher_callbacks(node: Node, topic: str, qos: QoSProfile,
                        counts: Optional[Counter] = None) -> PublisherEventCallbacks:
    """Event callbacks for a publisher of ``topic`` with ``qos``: warn and count in ``counts``."""
    counts = Counter() if counts is None else counts
    name = node.resolve_topic_name(topic)  # as the graph sees it (namespace, remapping)
    return PublisherEventCallbacks(
        incompatible_qos=lambda event: _warn(node, counts, name, qos, "publisher", event))


def subscription_callbacks(node: Node, topic: str, qos: QoSProfile,
                           counts: Optional[Counter] = None,
                           matched: Optional[Callable[[str, int], None]] = None
                           ) -> SubscriptionEventCallbacks:
    """
    Return event callbacks for a subscription to ``topic`` with ``qos``.

    They warn and count in ``counts``, and call ``matched(topic, publishers)`` whenever the
    number of matched publishers changes (the DDS matched event: at once, not on a graph
    poll).
    """
    counts = Counter() if counts is None else counts
    name = node.resolve_topic_name(topic)  # as the graph sees it (namespace, remapping)
    return SubscriptionEventCallbacks(
        incompatible_qos=lambda event: _warn(node, counts, name, qos, "subscription", event),
        matched=None if matched is None else (
            lambda event: matched(name, int(event.current_count))))


def wait_for_acknowledgements(publishers: Iterable[Publisher], timeout_s: float,
                              warn: Callable[[str], None]) -> None:
    """
    Before a node exits, let its reliable subscribers acknowledge what was published.

    A DDS writer destroyed with samples not yet acknowledged drops them (a recorder lost
    the last samples of a run under load). Waits at most ``timeout_s`` per publisher and
    warns, naming the topic, for each one not acknowledged by then.
    """
    for pub in publishers:
        if not pub.wait_for_all_acked(Duration(nanoseconds=int(timeout_s * 1e9))):
            warn(f"{pub.topic_name}: not every subscriber acknowledged the last messages "
                 f"within {timeout_s} s; exiting anyway")
