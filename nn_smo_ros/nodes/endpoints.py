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
The topics of one observed plant: what it reads, and the estimates it publishes.

:class:`MeasurementSubscriptions` (``measured_output``, and ``input`` for a plant with
inputs, under the publisher policy) serves ``observer_node``; :class:`EstimatePublishers`
(``estimated_state``, ``estimated_output``, ``output_error``) serves it and
``fleet_observer_node`` (one set per plant of the fleet).
"""
from __future__ import annotations

from collections import Counter
from typing import TYPE_CHECKING, Callable, Dict, Iterator, Optional, Sequence

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState

from ..core.online import PublisherPolicy
from .messages import (ESTIMATED_OUTPUT, ESTIMATED_STATE, INPUT, MEASURED_OUTPUT, OUTPUT_ERROR,
                       estimate_qos, measurement_qos, to_joint_state)
from .qos_events import endpoint_nodes, publisher_callbacks, subscription_callbacks

if TYPE_CHECKING:
    from ..core.systems import Plant


class EstimatePublishers:
    """
    Publishers of x̂, ŷ and s = y − ŷ of one plant.

    sensor_msgs/JointState, named as the plant's states and outputs, under ``prefix`` (a
    plant's namespace, or '' for the node's own). QoS: :func:`~.messages.estimate_qos` of
    ``depth``; incompatible requests are warned and counted per topic in
    ``qos_incompatible``.
    """

    def __init__(self, node: Node, plant: Plant, depth: int, qos_incompatible: Counter,
                 prefix: str = "") -> None:
        qos = estimate_qos(depth)
        topics = [f"{prefix}/{t}" if prefix else t
                  for t in (ESTIMATED_STATE, ESTIMATED_OUTPUT, OUTPUT_ERROR)]
        self.publishers = [node.create_publisher(JointState, topic, qos, event_callbacks=(
            publisher_callbacks(node, topic, qos, qos_incompatible))) for topic in topics]
        self.names = (plant.state_names, plant.output_names, plant.output_names)
        # One message per topic, filled again at each publish: rclpy serialises it in
        # publish(), and building a JointState costs ten times refilling one (14 against
        # 1.5 µs here).
        self.messages = [to_joint_state(0.0, names, np.zeros(len(names)))
                         for names in self.names]

    def publish(self, header, values: Sequence[np.ndarray], stamp=None) -> None:
        """
        Publish ``values`` = (x̂ (n,), ŷ (m,)[, s (m,)]), stamped ``stamp`` or the header's.

        The frame is the header's (the measurement's). A topic nobody listens to costs
        nothing: no message is filled or serialised.
        """
        for pub, out, v in zip(self.publishers, self.messages, values):
            if pub.get_subscription_count() == 0:
                continue
            out.header.stamp = stamp or header.stamp
            if out.header.frame_id != header.frame_id:
                out.header.frame_id = header.frame_id
            out.position = np.asarray(v, dtype=np.float64).reshape(-1).tolist()
            pub.publish(out)

    def subscriber_counts(self) -> Dict[str, str]:
        """``subscribers.<topic>``: matched readers of each estimate topic, for diagnostics."""
        return {f"subscribers.{pub.topic_name.lstrip('/')}": str(pub.get_subscription_count())
                for pub in self.publishers}


class MeasurementSubscriptions:
    """
    The subscriptions to ``measured_output`` and (where the plant has inputs) ``input``.

    QoS: :func:`~.messages.measurement_qos` of ``reliability`` and ``depth``. The DDS
    matched events keep :attr:`policy` (a :class:`~nn_smo_ros.core.online.PublisherPolicy`,
    ``exclusive`` or not) told how many publishers each topic has; ``warn`` logs what it
    says. Incompatible QoS is warned and counted per topic in ``qos_incompatible``.
    """

    def __init__(self, node: Node, plant: "Plant", reliability: str, depth: int,
                 exclusive: bool, qos_incompatible: Counter, on_measurement: Callable,
                 on_input: Optional[Callable], warn: Callable[[str], None]) -> None:
        self.node, self.warn = node, warn
        self.policy = PublisherPolicy(exclusive, self.publisher_names)
        qos = measurement_qos(reliability, depth)
        wanted = [(MEASURED_OUTPUT, on_measurement)] + ([(INPUT, on_input)] if plant.p else [])
        self.subscriptions = [node.create_subscription(
            JointState, topic, callback, qos, event_callbacks=subscription_callbacks(
                node, topic, qos, qos_incompatible, self._matched))
            for topic, callback in wanted]
        self.topics = [topic for topic, _ in wanted]
        self.resolved = [sub.topic_name for sub in self.subscriptions]  # resolved once
        self._resolved_of = dict(zip(self.topics, self.resolved))  # looked up per message

    def _matched(self, topic: str, count: int) -> None:
        warning = self.policy.matched(topic, count)
        if warning:
            self.warn(warning)

    def publisher_names(self, topic: str) -> str:
        """Return the nodes publishing on ``topic``, for logs and diagnostics."""
        return ", ".join(endpoint_nodes(self.node.get_publishers_info_by_topic(topic))) or \
            "not discovered yet"

    def take_pending(self, topic: str) -> Iterator[JointState]:
        """
        Take the messages on ``topic`` that DDS has received and no callback has had yet.

        Taken here, they are not delivered again (the executor then finds none to take),
        as rclpy's own executor takes them (``handle.take_message``).
        """
        sub = self.subscriptions[self.topics.index(topic)]
        while True:
            with sub.handle:
                taken = sub.handle.take_message(sub.msg_type, sub.raw)
            if taken is None:
                return
            yield taken[0]

    def refusal(self, topic: str) -> Optional[str]:
        """Why a message on ``topic`` (MEASURED_OUTPUT or INPUT) is refused, or None."""
        return self.policy.refusal(self._resolved_of[topic])

    def publisher_counts(self) -> Dict[str, str]:
        """``publishers.<topic>``: matched writers of each input topic, for diagnostics."""
        return {f"publishers.{topic.lstrip('/')}": str(self.node.count_publishers(topic))
                for topic in self.resolved}
