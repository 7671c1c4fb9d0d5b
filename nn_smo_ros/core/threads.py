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
How many threads torch may use inside one operation (intra-op), set by every entry point.

The observer's tensors are tiny: a batch of a few states. A second intra-op thread never
helped a process alone (a training of system 3 took the same time with one or two), but
two processes side by side with two OpenMP threads each on two cores made the same
training 15x slower (92 s against 6 s): spinning threads fighting for the cores. Nodes run
beside each other and beside a trainer, the test suite runs two workers, the bench
shards: so every entry point (node runner, CLI, bench) calls this, and a library import
never does.
"""
from __future__ import annotations

import os
import sys


def use_one_intra_op_thread() -> None:
    """
    Give torch one intra-op thread, unless ``OMP_NUM_THREADS`` is set (then torch's reading).

    Works whether or not torch is loaded yet, and without loading it (``bag_recorder``
    needs no torch): the variable is set for a later import and for child processes.
    """
    if os.environ.get("OMP_NUM_THREADS"):
        return  # the user's choice (torch reads it at import)
    os.environ["OMP_NUM_THREADS"] = "1"
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(1)
