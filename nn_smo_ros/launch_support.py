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

"""What the launch file starts, in code the tests exercise (``launch`` is not on PyPI)."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List

from .config import load_config, resolve_share_file

DEFAULT_CONFIG = "sin_cos_oscillator.yaml"
#: The launch files' ``config`` argument.
CONFIG_HELP = "parameter file: a path or a name in share/nn_smo_ros/config"


@dataclass(frozen=True)
class NodeSpec:
    """One node of the launch: executable, node name, parameter file and overrides."""

    executable: str
    name: str
    params_file: Path
    parameters: Dict[str, object] = field(default_factory=dict)


def node_specs(config: str = DEFAULT_CONFIG, with_simulator: bool = True,
               rate_factor: float = 1.0) -> List[NodeSpec]:
    """
    Nodes to start for ``config`` (a path or a name under share/nn_smo_ros/config).

    The file is validated here, so a bad configuration fails the launch before any node
    starts.
    """
    path = resolve_share_file(config, "config").resolve()
    load_config(path)
    specs = [NodeSpec("observer_node", "observer", path)]
    if with_simulator:
        specs.append(NodeSpec("plant_simulator_node", "plant_simulator", path,
                              {"simulator.rate_factor": float(rate_factor)}))
    return specs


def fleet_shard_specs(config: str = DEFAULT_CONFIG, shards: int = 2,
                      count: int = 0) -> List[NodeSpec]:
    """
    Return ``shards`` ``fleet_observer_node`` processes that split one fleet between them.

    Shard ``i`` is named ``fleet_observer_<i>`` and gets ``fleet.shard: i/shards``
    (:mod:`.core.shards`); ``count`` > 0 sets ``fleet.count`` (otherwise the file's
    ``fleet.namespaces`` or ``fleet.count``). The file is validated first.
    """
    if shards < 1:
        raise ValueError(f"shards must be at least 1, got {shards}")
    path = resolve_share_file(config, "config").resolve()
    cfg = load_config(path)
    plants = count or len(cfg.fleet.namespaces) or cfg.fleet.count
    if plants < shards:
        raise ValueError(f"{shards} shards for a fleet of {plants} plants: set fleet.count "
                         "(the count argument) or fleet.namespaces, at least one plant a shard")
    extra = {"fleet.count": int(count)} if count else {}
    return [NodeSpec("fleet_observer_node", f"fleet_observer_{i}", path,
                     {**extra, "fleet.shard": f"{i}/{shards}"}) for i in range(shards)]


def launch_nodes(node_action, specs: List[NodeSpec]) -> list:
    """
    Return one launch action per spec, ``node_action`` being ``launch_ros.actions.Node``.

    Taken as an argument: ``launch`` is not on PyPI, and this module is tested without it.
    """
    return [node_action(package="nn_smo_ros", executable=s.executable, name=s.name,
                        output="screen", parameters=[str(s.params_file), s.parameters])
            for s in specs]
