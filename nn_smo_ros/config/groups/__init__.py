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

"""The parameter groups, one module each, in the order the reference lists them."""
from __future__ import annotations

from typing import Dict, List, Sequence, Tuple

from ..schema import ParamSpec
from . import (bag, evaluation, fleet, gain_network, input_signal, observer, plant, player,
               qos, recorder, simulation, simulator, training)

_MODULES = (plant, simulation, input_signal, observer, fleet, qos, simulator, gain_network,
            training, bag, recorder, player, evaluation)
#: Every parameter shared by the nodes and the tools, group by group.
PARAMETERS: Tuple[ParamSpec, ...] = tuple(spec for m in _MODULES for spec in m.PARAMETERS)
#: What each group configures: the first line of its module's docstring.
GROUP_DESCRIPTIONS: Dict[str, str] = {
    m.PARAMETERS[0].name.split(".")[0]:
        m.__doc__.strip().splitlines()[0].split(": ", 1)[1].rstrip('"')
    for m in _MODULES}
SPECS: Dict[str, ParamSpec] = {s.name: s for s in PARAMETERS}
#: Each group's typed values (a frozen dataclass, one field per parameter), where it has
#: one: ``plant.*`` is read through ``Config.plant``, the model it builds.
GROUP_PARAMETERS: Dict[str, type] = {
    m.PARAMETERS[0].name.split(".")[0]: getattr(m, name) for m in _MODULES
    for name in dir(m) if name.endswith("Parameters") and name[0].isupper()}
PLANT_PARAM_PREFIX = "plant.params."
#: The simulated plant's own coefficients (the truth), where they differ from the model's.
TRUTH_PARAM_PREFIX = "simulation.plant_params."

#: What each node declares: groups ('observer': every observer.* parameter) or single
#: names. A parameter file shared by several nodes (``/**:``) may hold the others: a
#: node ignores them (the offline tools read everything).
NODE_PARAMETERS: Dict[str, Tuple[str, ...]] = {
    "observer_node": ("plant", "simulation.dt", "observer", "qos"),
    "fleet_observer_node": ("plant", "simulation.dt", "observer", "qos", "fleet"),
    "plant_simulator_node": ("plant", "simulation", "simulator", "input", "qos"),
    "bag_recorder": ("recorder", "qos"),
    "bag_player": ("player",),
}


def selected_specs(selection: Sequence[str]) -> List[ParamSpec]:
    """Return the specs a selection of groups and names (:data:`NODE_PARAMETERS`) covers."""
    unknown = [k for k in selection if k not in SPECS and not any(
        s.name.startswith(k + ".") for s in PARAMETERS)]
    if unknown:
        raise ValueError(f"no parameter or group {unknown}")
    return [s for s in PARAMETERS
            if s.name in selection or s.name.split(".")[0] in selection]
