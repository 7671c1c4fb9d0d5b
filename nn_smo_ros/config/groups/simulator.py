"""``simulator.*``: plant_simulator_node's pacing and start-up."""
from __future__ import annotations

from typing import Tuple

from ..schema import ParamSpec
from ..schema import parameter as _p

PARAMETERS: Tuple[ParamSpec, ...] = (
    _p("simulator.rate_factor", "float", 1.0,
       "Simulated seconds per wall-clock second (1 = real time)", low=1e-3, high=1e4),
    _p("simulator.publish_clock", "bool", False,
       "Publish /clock with the simulated time (for use_sim_time consumers)"),
    _p("simulator.wait_for_subscribers", "int", 0,
       "Start only once this many subscribers listen to measured_output", low=0),
    _p("simulator.wait_timeout", "float", 10.0,
       "Give up waiting for subscribers after this long (s) and start anyway", low=0.0),
)
