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
Input signals ``u(t)``: zero, constant, the paper's square wave, sine, and recorded.

A signal maps a time ``t`` (s) to an input vector of shape ``(p,)``. Every trajectory of
a batch shares it, as in the paper's experiments.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np


class SignalError(ValueError):
    """An input-signal specification that cannot be used."""


@dataclass(frozen=True)
class InputSignal:
    """
    ``u(t)`` for a plant with ``p`` inputs.

    Parameters
    ----------
    kind : {'zero', 'constant', 'square', 'sine'}
        ``constant``: ``u = value``. ``square`` (the paper's three-tank experiment 2):
        ``u = u_max`` where ``sin(5 pi f t) > 0`` else ``u_min``. ``sine``:
        ``u = offset + amplitude sin(2 pi f t)``.
    p : int
        Number of inputs; scalars in the parameters are broadcast to all inputs.

    """

    kind: str = "zero"
    p: int = 0
    value: Sequence[float] = field(default_factory=lambda: [0.0])
    u_max: Sequence[float] = field(default_factory=lambda: [1.0])
    u_min: Sequence[float] = field(default_factory=lambda: [0.0])
    frequency: float = 1.0
    amplitude: Sequence[float] = field(default_factory=lambda: [1.0])
    offset: Sequence[float] = field(default_factory=lambda: [0.0])

    KINDS = ("zero", "constant", "square", "sine")

    def __post_init__(self) -> None:
        if self.kind not in self.KINDS:
            raise SignalError(f"unknown input signal '{self.kind}'; choose one of {self.KINDS}")
        for name in ("value", "u_max", "u_min", "amplitude", "offset"):
            v = list(getattr(self, name))
            if len(v) not in (1, self.p) and self.p:
                raise SignalError(f"input signal '{name}' has {len(v)} entries; expected 1 "
                                  f"(broadcast) or p = {self.p}")
        if self.frequency < 0 or not math.isfinite(self.frequency):
            raise SignalError("input signal frequency must be finite and >= 0, "
                              f"got {self.frequency}")

    def _vec(self, name: str) -> np.ndarray:
        v = np.asarray(getattr(self, name), dtype=np.float64)
        return np.broadcast_to(v, (self.p,)).copy() if self.p else np.zeros(0)

    def __call__(self, t: float) -> np.ndarray:
        """Input at time ``t`` (s), shape ``(p,)``."""
        return self.sample(np.asarray([t], dtype=np.float64))[0]

    def sample(self, t: np.ndarray) -> np.ndarray:
        """Return the inputs at times ``t`` of shape ``(N,)``, shape ``(N, p)``."""
        t = np.asarray(t, dtype=np.float64)[:, None]
        if self.p == 0:
            return np.zeros((t.shape[0], 0))
        if self.kind == "zero":
            return np.zeros((t.shape[0], self.p))
        if self.kind == "constant":
            return np.broadcast_to(self._vec("value"), (t.shape[0], self.p)).copy()
        if self.kind == "square":
            on = np.sin(5.0 * math.pi * self.frequency * t) > 0
            return np.where(on, self._vec("u_max"), self._vec("u_min"))
        return self._vec("offset") + self._vec("amplitude") * np.sin(
            2.0 * math.pi * self.frequency * t)
