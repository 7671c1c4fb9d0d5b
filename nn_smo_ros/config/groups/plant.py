"""``plant.*``: The plant: which system, and which output is measured."""
from __future__ import annotations

from typing import Tuple

from ..schema import ParamSpec
from ..schema import parameter as _p

PARAMETERS: Tuple[ParamSpec, ...] = (
    _p("plant.name", "str", "sin_cos_oscillator",
       "Registered plant name, or a plugin plant 'package.module:ClassName'"),
    _p("plant.output", "str", "",
       "Output variant of the plant (e.g. 'x1' or 'x1+x2'); '' = its default"),
)
