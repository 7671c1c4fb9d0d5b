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

r"""
A no-op relay: the observer node's message path without the observer (latency floor).

Subscribes ``measured_output`` (sensor_msgs/JointState) with exactly the QoS of
``observer_node``'s subscription (``qos.reliability``, keep last ``qos.depth``, volatile)
and, for each message, publishes one JointState on ``estimated_state`` with the
observer's estimate QoS (reliable, keep last ``qos.depth``): the header copied (so the
stamp and frame id are the measurement's), the plant's state names, and ``n`` values
(the measurement's, padded with zeros; nothing is computed). It declares the package's
whole parameter schema, so it takes the same ``--params-file`` and ``-p`` overrides as
``observer_node``, and runs under the same ``run_node`` loop (same executor, same spin),
so that the only difference from the observer is the observer's own work.

    .venv/bin/python benchmarks/relay_node.py --ros-args \
        --params-file config/sin_cos_oscillator.yaml \
        -p qos.reliability:=reliable -p qos.depth:=1000 [-r __ns:=/relay]

Used by ``benchmarks/latency.py`` as the baseline the observer is compared with.
"""
from __future__ import annotations

import sys
from typing import List, Optional

from rclpy.node import Node
from sensor_msgs.msg import JointState

from nn_smo_ros.nodes.messages import (ESTIMATED_STATE, MEASURED_OUTPUT, estimate_qos,
                                       measurement_qos)
from nn_smo_ros.nodes.parameters import declare_config
from nn_smo_ros.nodes.runner import run_node


class RelayNode(Node):
    """Republishes each measurement as a state-sized JointState (see the module docstring)."""

    def __init__(self, node_name: str = "relay", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        cfg = declare_config(self, "observer_node")  # observer_node's parameters and refusals
        plant = cfg.plant
        self.n = plant.n
        self.state_names = list(plant.state_names)
        self.relayed = 0
        self.create_subscription(JointState, MEASURED_OUTPUT, self._on_measurement,
                                 measurement_qos(cfg.qos.reliability, cfg.qos.depth))
        self.pub = self.create_publisher(JointState, ESTIMATED_STATE,
                                         estimate_qos(cfg.qos.depth))
        self.get_logger().info(
            f"relaying {MEASURED_OUTPUT} -> {ESTIMATED_STATE} ({self.n} values "
            f"{self.state_names}, qos {cfg.qos.reliability}, depth {cfg.qos.depth})")

    def _on_measurement(self, msg: JointState) -> None:
        out = JointState()
        out.header = msg.header
        out.name = self.state_names
        values = list(msg.position[:self.n])
        out.position = values + [0.0] * (self.n - len(values))
        self.pub.publish(out)
        self.relayed += 1


def main(args: Optional[List[str]] = None) -> int:
    """Entry point: ``python benchmarks/relay_node.py [--ros-args ...]``."""
    return run_node(RelayNode, "relay", args)


if __name__ == "__main__":
    sys.exit(main())
