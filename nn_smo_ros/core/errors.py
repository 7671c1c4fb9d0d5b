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
The core's refusals that a torch-free tool must catch or name, importable without torch.

:mod:`.model_file` and :mod:`.online` raise them (and export them under their own names);
``bag_recorder`` and the node runner catch them without loading torch.
"""


class ModelFileError(ValueError):
    """A model file that is missing, unreadable, or not a gain-network model."""


class ModelMismatchError(ModelFileError):
    """A model file trained for another plant, output, dt or integrator."""


#: Why a measurement or input was refused (counted by the node, shown in diagnostics).
REJECT_REASONS = ("non_finite", "wrong_length", "wrong_names", "stamp_invalid",
                  "stamp_repeated", "stamp_backwards", "stamp_too_close", "stamp_far_future",
                  "stamp_outlier", "multiple_publishers")


class Rejected(ValueError):
    """A measurement that was not used; ``reason`` is one of :data:`REJECT_REASONS`."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f"{reason}: {detail}")
        self.reason = reason
        self.detail = detail
