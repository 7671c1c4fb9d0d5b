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

"""Plants defined outside the core, loaded as plugins ('helper_plants:Name') by the tests."""
import torch

from nn_smo_ros.core import Plant


class DampedOscillator(Plant):
    """A linear plant ``x1' = x2, x2' = -w^2 x1 - 2 z w x2``, ``y = x1``."""

    name = "damped_oscillator"
    state_names = ("position", "velocity")
    output_names = ("position",)
    default_params = {"w": 1.0, "z": 0.1}
    output_variants = {"position": [[1.0, 0.0]]}
    default_output = "position"
    x0 = (1.0, 0.0)
    xhat0 = (0.0, 0.0)
    x0_range = ((-1.0, -1.0), (1.0, 1.0))
    xhat0_range = ((-1.5, -1.5), (1.5, 1.5))

    def drift(self, x):
        w, z = self.params["w"], self.params["z"]
        return torch.stack((x[:, 1], -w * w * x[:, 0] - 2 * z * w * x[:, 1]), dim=-1)


class FullyMeasuredOscillator(DampedOscillator):
    """The damped oscillator with both states measured (m = 2)."""

    name = "fully_measured_oscillator"
    output_names = ("position", "velocity")
    output_variants = {"both": [[1.0, 0.0], [0.0, 1.0]]}
    default_output = "both"


class PendulumWithAngleSensor(Plant):
    """A pendulum with a nonlinear output ``y = sin(theta)`` (Jacobian by autograd)."""

    name = "pendulum_sin"
    state_names = ("theta", "omega")
    output_names = ("sin_theta",)
    x0 = (0.5, 0.0)
    xhat0 = (0.0, 0.0)
    x0_range = ((-1.0, -1.0), (1.0, 1.0))
    xhat0_range = ((-1.0, -1.0), (1.0, 1.0))

    def drift(self, x):
        return torch.stack((x[:, 1], -torch.sin(x[:, 0]) - 0.2 * x[:, 1]), dim=-1)

    def output(self, x):
        return torch.sin(x[:, :1])


class NoOutput(Plant):
    """Malformed on purpose: it never defines its output."""

    name = "no_output"
    state_names = ("a",)
    output_names = ("a",)
    x0 = (0.0,)
    xhat0 = (0.0,)
    x0_range = ((0.0,), (1.0,))
    xhat0_range = ((0.0,), (1.0,))

    def drift(self, x):
        return -x


class NotAPlant:
    """Not a Plant subclass."""


class DrivenPendulum(Plant):
    """
    A damped pendulum driven by a torque.

    ``theta' = omega, omega' = -sin theta - 0.2 omega + u``, ``y = theta``.
    """

    name = "driven_pendulum"
    state_names = ("theta", "omega")
    output_names = ("theta",)
    input_names = ("torque",)
    output_variants = {"theta": [[1.0, 0.0]]}
    default_output = "theta"
    x0 = (0.5, 0.0)
    xhat0 = (0.0, 0.0)
    x0_range = ((-1.0, -1.0), (1.0, 1.0))
    xhat0_range = ((-1.0, -1.0), (1.0, 1.0))

    def input_matrix_values(self):
        return [[0.0], [1.0]]

    def drift(self, x):
        return torch.stack((x[:, 1], -torch.sin(x[:, 0]) - 0.2 * x[:, 1]), dim=-1)
