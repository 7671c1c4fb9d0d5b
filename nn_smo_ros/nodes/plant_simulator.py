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
``plant_simulator_node``: integrates a plant and publishes its measured output and input.

Publishes at every tick (``simulation.dt`` of simulated time):

* ``measured_output`` (sensor_msgs/JointState): ``y = h(x) + noise``
* ``input`` (sensor_msgs/JointState): the input ``u`` applied over the coming step
* ``true_state`` (sensor_msgs/JointState): ``x``, for evaluation only
* ``/clock`` (rosgraph_msgs/Clock) when ``simulator.publish_clock`` is true

All three share the sample time as ``header.stamp``. ``simulator.rate_factor`` runs it
faster (or slower) than real time; with ``/clock`` published, ``use_sim_time`` consumers
follow it. Stamps are the wall time at the start plus the simulated time when it runs at
real time or slower without ``/clock``, else the simulated time from 1 s (a stamp of 0
means "not set" in ROS; a time base
faster than the wall clock would run ahead of every receiver's clock, and the observer
refuses stamps more than ``observer.future_tolerance`` ahead). It runs until stopped
(SIGINT/SIGTERM) by default; with ``simulation.horizon > 0`` (s of simulated time) it stops
and exits after the horizon, as the demo and the tests ask for.
"""
from __future__ import annotations

import sys
import time
from collections import Counter
from typing import List, Optional

import torch
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from ..config import Config
from ..core.simulation import PlantSimulator
from .messages import (INPUT, MEASURED_OUTPUT, TRUE_STATE, measurement_qos, seconds_to_stamp,
                       to_joint_state)
from .parameters import declare_config
from .qos_events import publisher_callbacks, wait_for_acknowledgements
from .runner import run_node


#: Stamp (s) of the first sample on simulated time: a stamp of 0 means "not set" in ROS,
#: and the observer refuses it (stamp_invalid).
SIM_TIME_ORIGIN = 1.0


class PlantSimulatorNode(Node):
    """
    Simulated plant publishing y, u and x (see the module docstring).

    Parameters
    ----------
    node_name : str
    cli_args : optional ROS arguments, for tests that build the node in-process

    """

    def __init__(self, node_name: str = "plant_simulator", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        self.cfg: Config = declare_config(self, "plant_simulator_node")
        cfg = self.cfg
        self.plant = cfg.truth_plant  # the model's, with simulation.plant_params
        self.signal = cfg.input_signal()
        self.dt = cfg.dt
        self.horizon = cfg.simulation.horizon
        qos = measurement_qos(cfg.qos.reliability, cfg.qos.depth)
        # A subscriber whose QoS cannot match (e.g. reliable against best effort) gets
        # nothing, silently: warn naming the topic and the policy, count per topic.
        self.qos_incompatible = Counter()
        self.pub_y, self.pub_u, self.pub_x = (
            self.create_publisher(JointState, topic, qos, event_callbacks=publisher_callbacks(
                self, topic, qos, self.qos_incompatible))
            for topic in (MEASURED_OUTPUT, INPUT, TRUE_STATE))
        self.pub_clock = (self.create_publisher(Clock, "/clock", 10)
                          if cfg.simulator.publish_clock else None)
        self.create_service(Trigger, "~/reset", self._on_reset)
        self._restart()
        self.finished = False
        self._waiting_since = time.monotonic()
        self.timer = self.create_timer(self.dt / cfg.simulator.rate_factor, self._tick)
        self.get_logger().info(
            f"simulating {self.plant!r} at dt = {self.dt} s, x0 = {cfg.x0}, "
            f"{cfg.simulator.rate_factor}x real time, "
            + (f"horizon {self.horizon} s" if self.horizon > 0
               else "until stopped (simulation.horizon = 0)"))

    def _restart(self) -> None:
        cfg = self.cfg
        self.sim = PlantSimulator(
            self.plant, torch.tensor([cfg.x0], dtype=torch.float64), self.dt,
            cfg.simulation.integrator, cfg.simulation.process_noise_std,
            cfg.simulation.measurement_noise_std, cfg.simulation.seed,
            cfg.simulation.substeps)
        self.k = 0
        self._reset_time_origin()

    def _reset_time_origin(self) -> None:
        # Stamps: simulated time from SIM_TIME_ORIGIN with /clock or faster than real time
        # (wall-based stamps would then run ahead of the wall clock: far-future to the
        # observer), else wall time at the start plus t_k.
        self.t_origin = (SIM_TIME_ORIGIN if self.pub_clock is not None
                         or self.cfg.simulator.rate_factor > 1.0
                         else self.get_clock().now().nanoseconds * 1e-9)

    def _on_reset(self, request, response):
        self._restart()
        self.finished = False
        response.success = True
        response.message = f"plant restarted from x0 = {self.cfg.x0}"
        return response

    def _ready(self) -> bool:
        wanted = self.cfg.simulator.wait_for_subscribers
        if wanted <= 0 or self.pub_y.get_subscription_count() >= wanted:
            return True
        if time.monotonic() - self._waiting_since > self.cfg.simulator.wait_timeout:
            self.get_logger().warn(f"only {self.pub_y.get_subscription_count()} of {wanted} "
                                   "subscribers after the wait timeout; starting anyway")
            self.cfg = self.cfg.with_overrides({"simulator.wait_for_subscribers": 0})
            self._restart()
            return True
        self._reset_time_origin()
        return False

    def _drain(self) -> None:
        """Let every reliable subscriber acknowledge the last samples (drain_timeout)."""
        timeout = self.cfg.simulator.drain_timeout
        if timeout > 0:
            wait_for_acknowledgements((self.pub_y, self.pub_u, self.pub_x), timeout,
                                      self.get_logger().warn)

    def _tick(self) -> None:
        if self.finished or not self._ready():
            return
        t_sim = self.k * self.dt
        if self.horizon > 0 and t_sim > self.horizon + 1e-9:
            self.get_logger().info(f"horizon of {self.horizon} s reached after {self.k} ticks")
            self._drain()
            self.finished = True
            return
        stamp_t = self.t_origin + t_sim
        if self.pub_clock is not None:
            self.pub_clock.publish(Clock(clock=seconds_to_stamp(stamp_t)))
        u = torch.as_tensor(self.signal(t_sim), dtype=torch.float64)
        y = self.sim.measure()[0].numpy()
        self.pub_x.publish(to_joint_state(stamp_t, self.plant.state_names, self.sim.x[0].numpy()))
        self.pub_u.publish(to_joint_state(stamp_t, self.plant.input_names, u.numpy()))
        self.pub_y.publish(to_joint_state(stamp_t, self.plant.output_names, y))
        self.sim.step(u if self.plant.p else None)
        self.k += 1


def main(args: Optional[List[str]] = None) -> int:
    """Console-script entry point: ``plant_simulator_node [--ros-args ...]``."""
    return run_node(PlantSimulatorNode, "plant_simulator", args)


if __name__ == "__main__":
    sys.exit(main())
