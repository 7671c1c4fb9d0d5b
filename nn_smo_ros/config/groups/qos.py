"""``qos.*``: The nodes' DDS quality of service."""
from __future__ import annotations

from typing import Tuple

from ..schema import ParamSpec
from ..schema import parameter as _p

PARAMETERS: Tuple[ParamSpec, ...] = (
    _p("qos.reliability", "str", "best_effort",
       "Reliability of the measurement topics (sensor-data style by default)",
       choices=("best_effort", "reliable")),
    _p("qos.depth", "int", 10, "History depth of the measurement topics", low=1, high=10000),
)
