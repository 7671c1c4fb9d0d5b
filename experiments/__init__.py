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
The research bench.

It holds the reproduction of the paper, the comparison against tuned classical observers
and the ablation ladder.

Run from a checkout (``python -m experiments.reproduce``, ``python -m experiments.compare``,
``python -m experiments.ablate``); it is not installed with the package. It builds on the
package's evaluation API (:mod:`nn_smo_ros.evaluation`, :mod:`nn_smo_ros.experiment`).
"""
