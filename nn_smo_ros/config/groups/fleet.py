"""``fleet.*``: fleet_observer_node: the plants it observes and its tick."""
from __future__ import annotations

from typing import Tuple

from ..schema import ParamSpec
from ..schema import parameter as _p

PARAMETERS: Tuple[ParamSpec, ...] = (
    _p("fleet.namespaces", "str[]", [],
       "Namespaces of the observed plants (each publishes <ns>/measured_output and "
       "<ns>/input; estimates go to <ns>/estimated_state ...); [] = fleet.count plants "
       "named /<fleet.prefix><i>"),
    _p("fleet.count", "int", 0, "Number of plants when fleet.namespaces is empty", low=0,
       high=100000),
    _p("fleet.prefix", "str", "plant", "Namespace prefix of the plants when counted"),
    _p("fleet.tick_period", "float", 0.0,
       "Period (s) of the batched step over every plant with a new measurement; 0 = the "
       "model's dt (adds up to one period of latency)", low=0.0),
)
