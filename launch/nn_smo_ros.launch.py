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
Start the observer (and, by default, the plant simulator) with a YAML configuration.

    ros2 launch nn_smo_ros nn_smo_ros.launch.py config:=three_tank_exp2.yaml simulator:=false
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from nn_smo_ros.launch_support import CONFIG_HELP, DEFAULT_CONFIG, launch_nodes, node_specs


def _nodes(context):
    specs = node_specs(LaunchConfiguration("config").perform(context),
                       LaunchConfiguration("simulator").perform(context).lower() == "true",
                       float(LaunchConfiguration("rate_factor").perform(context)))
    return launch_nodes(Node, specs)


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument("config", default_value=DEFAULT_CONFIG, description=CONFIG_HELP),
        DeclareLaunchArgument("simulator", default_value="true",
                              description="also start plant_simulator_node"),
        DeclareLaunchArgument("rate_factor", default_value="1.0",
                              description="simulated seconds per wall second"),
        OpaqueFunction(function=_nodes),
    ])
