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

"""Declare the package's parameter schema on a node and read it back as a validated Config."""
from __future__ import annotations

from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType)
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter

from ..config import (NODE_PARAMETERS, PARAMETERS, PLANT_PARAM_PREFIX, TRUTH_PARAM_PREFIX, Config,
                      ConfigError, ParamSpec, selected_specs)

_TYPES = {
    "bool": (ParameterType.PARAMETER_BOOL, Parameter.Type.BOOL),
    "int": (ParameterType.PARAMETER_INTEGER, Parameter.Type.INTEGER),
    "float": (ParameterType.PARAMETER_DOUBLE, Parameter.Type.DOUBLE),
    "str": (ParameterType.PARAMETER_STRING, Parameter.Type.STRING),
    "float[]": (ParameterType.PARAMETER_DOUBLE_ARRAY, Parameter.Type.DOUBLE_ARRAY),
    "str[]": (ParameterType.PARAMETER_STRING_ARRAY, Parameter.Type.STRING_ARRAY),
}
_INT_MAX = 2 ** 31 - 1
#: Parameters that ROS itself declares or reads (rclpy acts on their changes, not we).
ROS_OWN_PARAMETERS = ("use_sim_time", "start_type_description_service")


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """ROS descriptor of a declared parameter: type, description, range, choices."""
    msg_type, _ = _TYPES[spec.kind]
    extra = f"one of {list(spec.choices)}" if spec.choices else ""
    d = ParameterDescriptor(name=spec.name, type=msg_type, description=spec.description,
                            additional_constraints=extra)
    if spec.kind == "float" and (spec.low is not None or spec.high is not None):
        d.floating_point_range = [FloatingPointRange(
            from_value=float(spec.low if spec.low is not None else -1e308),
            to_value=float(spec.high if spec.high is not None else 1e308), step=0.0)]
    if spec.kind == "int" and (spec.low is not None or spec.high is not None):
        d.integer_range = [IntegerRange(
            from_value=int(spec.low if spec.low is not None else -_INT_MAX),
            to_value=int(spec.high if spec.high is not None else _INT_MAX), step=0)]
    return d


def declare_config(node: Node, executable: str) -> Config:
    """
    Declare the parameters ``executable`` uses on ``node``; return the Config.

    The parameters are :data:`NODE_PARAMETERS`, and the plant's own if it uses the plant.

    Unknown parameters in the node's overrides (a typo in the YAML) and values of the wrong
    type or out of range raise :class:`ConfigError` naming the parameter. Parameters of
    the schema that this executable does not use (``training.*`` in a file shared with the
    tools) are left undeclared: ROS ignores them.
    """
    selection = NODE_PARAMETERS[executable]
    specs = selected_specs(selection)
    # rclpy keeps the --params-file / -p values here until they are declared.
    overrides: Dict[str, Parameter] = dict(getattr(node, "_parameter_overrides", {}))
    known = {s.name for s in PARAMETERS}
    unknown = [k for k in overrides if k not in known
               and not k.startswith((PLANT_PARAM_PREFIX, TRUTH_PARAM_PREFIX))
               and k not in ROS_OWN_PARAMETERS and not k.startswith("qos_overrides.")]
    if unknown:
        Config({k: overrides[k].value for k in unknown})  # raises with suggestions
    values: Dict[str, Any] = {}
    for spec in specs:
        _, py_type = _TYPES[spec.kind]
        default = (spec.default if spec.kind not in ("float[]", "str[]") or spec.default
                   else py_type)
        try:
            param = node.declare_parameter(spec.name, default, descriptor(spec))
        except InvalidParameterTypeException as err:
            raise ConfigError(f"parameter '{spec.name}': expected type {spec.kind} "
                              f"(write 1.0, not 1, for a float): {err}") from None
        except InvalidParameterValueException as err:
            raise ConfigError(f"parameter '{spec.name}': {err}") from None
        value = param.value
        values[spec.name] = spec.default if value is None else (
            list(value) if spec.kind.endswith("[]") else value)
    for name, param in overrides.items():
        if (name.startswith(PLANT_PARAM_PREFIX) and "plant" in selection
                or name.startswith(TRUTH_PARAM_PREFIX) and "simulation" in selection):
            node.declare_parameter(name, param.value, ParameterDescriptor(
                name=name, type=ParameterType.PARAMETER_DOUBLE,
                description="Plant parameter (see the plant's default_params)"
                if name.startswith(PLANT_PARAM_PREFIX) else
                "The simulated plant's own coefficient (the truth; default: plant.params)"))
            values[name] = param.value
    return Config(values, source=f"parameters of node '{node.get_name()}'",
                  declared=[spec.name for spec in specs])


def runtime_update(cfg: Config, params: List[Parameter], runtime: Sequence[str],
                   check: Callable[[Config], Any] = lambda cfg: None
                   ) -> Tuple[Optional[Config], str]:
    """
    Validate a set-parameters request against ``cfg``: ``(new Config, '')`` or ``(None, why)``.

    Only names in ``runtime`` may change while the node runs; ROS's own parameters
    (``use_sim_time``: rclpy's time source acts on it) pass untouched. ``check(new)`` may
    refuse the result by raising :class:`ConfigError`; a request that changes none of
    ``runtime`` is not checked.
    """
    changes = {}
    for p in params:
        if p.name in ROS_OWN_PARAMETERS:
            continue
        if p.name not in runtime:
            return None, (f"'{p.name}' cannot change at run time (restart the node); these "
                          f"can: {list(runtime)}")
        changes[p.name] = p.value
    if not changes:
        return cfg, ""
    try:
        new = cfg.with_overrides(changes)
        check(new)
        return new, ""
    except ConfigError as err:
        return None, str(err)
