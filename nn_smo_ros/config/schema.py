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

"""The parameter schema's building blocks: :class:`ParamSpec` and :class:`ConfigError`."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Optional, Tuple


class ConfigError(ValueError):
    """A configuration file or value that cannot be used."""


@dataclass(frozen=True)
class ParamSpec:
    """
    One declared parameter.

    ``kind`` is one of 'bool', 'int', 'float', 'str', 'float[]', 'str[]' (ROS parameter
    types); ``choices`` restricts strings; ``low``/``high`` bound numbers (inclusive).
    """

    name: str
    kind: str
    default: Any
    description: str
    choices: Tuple[str, ...] = ()
    low: Optional[float] = None
    high: Optional[float] = None

    def check(self, value: Any) -> Any:
        """Return ``value`` converted to this parameter's type, or raise ConfigError."""
        def fail(expected: str) -> ConfigError:
            return ConfigError(f"parameter '{self.name}' = {value!r}: expected {expected}")

        kind = self.kind
        if kind == "bool":
            if not isinstance(value, bool):
                raise fail("true or false")
            return value
        if kind in ("int", "float"):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise fail(f"a number ({kind})")
            if kind == "int" and (isinstance(value, float) and not value.is_integer()):
                raise fail("an integer")
            v = int(value) if kind == "int" else float(value)
            if kind == "float" and not math.isfinite(v):
                raise fail("a finite number")
            self._range(v, fail)
            return v
        if kind == "str":
            if not isinstance(value, str):
                raise fail("a string")
            if self.choices and value not in self.choices:
                raise fail(f"one of {list(self.choices)}")
            return value
        if kind == "float[]":
            if not isinstance(value, (list, tuple)) or any(
                    isinstance(v, bool) or not isinstance(v, (int, float)) for v in value):
                raise fail("a list of numbers")
            out = [float(v) for v in value]
            if any(not math.isfinite(v) for v in out):
                raise fail("finite numbers")
            for v in out:
                self._range(v, fail)
            return out
        if kind == "str[]":
            if not isinstance(value, (list, tuple)) or any(not isinstance(v, str) for v in value):
                raise fail("a list of strings")
            bad = [v for v in value if self.choices and v not in self.choices]
            if bad:
                raise fail(f"entries from {list(self.choices)} (not {bad})")
            return list(value)
        raise AssertionError(kind)

    def _range(self, v: float, fail) -> None:
        if self.low is not None and v < self.low:
            raise fail(f">= {self.low}")
        if self.high is not None and v > self.high:
            raise fail(f"<= {self.high}")


def parameter(name, kind, default, description, **kw) -> ParamSpec:
    """Build a :class:`ParamSpec` (the group modules list theirs with it)."""
    return ParamSpec(name, kind, default, description, **kw)
