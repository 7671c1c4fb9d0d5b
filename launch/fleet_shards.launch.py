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
Split one fleet over several ``fleet_observer_node`` processes (``fleet.shard: i/N``).

    ros2 launch nn_smo_ros fleet_shards.launch.py config:=sin_cos_oscillator.yaml \
        shards:=2 count:=1000

Each process observes every N-th plant (round robin over the fleet's list), so each plant
has exactly one observer; run the launch on one host, or one shard per host with the
same list (DDS carries the plants' topics to their shard).
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from nn_smo_ros.launch_support import CONFIG_HELP, DEFAULT_CONFIG, fleet_shard_specs, launch_nodes


def _nodes(context):
    specs = fleet_shard_specs(LaunchConfiguration("config").perform(context),
                              int(LaunchConfiguration("shards").perform(context)),
                              int(LaunchConfiguration("count").perform(context)))
    return launch_nodes(Node, specs)


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument("config", default_value=DEFAULT_CONFIG, description=CONFIG_HELP),
        DeclareLaunchArgument("shards", default_value="2",
                              description="fleet_observer_node processes to split the fleet"),
        DeclareLaunchArgument("count", default_value="0",
                              description="plants /plant0 ... (0: the file's fleet.namespaces "
                                          "or fleet.count)"),
        OpaqueFunction(function=_nodes),
    ])
