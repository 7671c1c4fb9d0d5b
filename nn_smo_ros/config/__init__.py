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
Configuration: one parameter schema for the ROS nodes and the command-line tools.

Configuration files are ROS 2 parameter files (``config/*.yaml``)::

    /**:
      ros__parameters:
        plant:
          name: sin_cos_oscillator
          output: x1
        observer:
          k0: 5.0

Nested keys become dotted parameter names (``plant.name``), exactly as ``--ros-args
--params-file`` reads them, so the nodes and ``nn_smo_train`` read the same file. Every
parameter is declared in :data:`PARAMETERS` with its type, default, description and
range; unknown keys and out-of-range values are refused with a message that names them.
Plant parameters (``plant.params.<name>``) are checked against the chosen plant.

The package: :mod:`.schema` (:class:`ParamSpec`, :class:`ConfigError`), :mod:`.groups`
(one module of parameters per group, and which nodes declare which), :mod:`.settings`
(:class:`Config`: validated values and the builders of the core's settings), :mod:`.files`
(parameter files, the installed share/ directory).
"""
from .files import (PACKAGE, flatten, load_config, parse_override, read_parameter_file,
                    resolve_share_file, share_directories)
from .groups import (GROUP_DESCRIPTIONS, NODE_PARAMETERS, PARAMETERS, PLANT_PARAM_PREFIX, SPECS,
                     TRUTH_PARAM_PREFIX, selected_specs)
from .schema import ConfigError, ParamSpec, parameter
from .settings import Config

__all__ = ["Config", "ConfigError", "GROUP_DESCRIPTIONS", "NODE_PARAMETERS", "PACKAGE",
           "PARAMETERS", "PLANT_PARAM_PREFIX", "ParamSpec", "SPECS", "TRUTH_PARAM_PREFIX",
           "flatten", "load_config", "parameter", "parse_override", "read_parameter_file",
           "resolve_share_file", "selected_specs", "share_directories"]
