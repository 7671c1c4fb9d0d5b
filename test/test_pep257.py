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
The ament pep257 check, as ROS 2 packages carry it (ament_python's template).

Over the whole package: nn_smo_ros/, experiments/, benchmarks/, test/, launch/ and
setup.py, with ament's convention (summary line on the second line of a multi-line
docstring, imperative mood, sections closed by a blank line).
"""
import pytest

from test_copyright import PATHS, REPO


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257(monkeypatch):
    main = pytest.importorskip(
        "ament_pep257.main", reason="ament_pep257 is not installed (scripts/setup.sh "
        "installs it; on Jazzy: ros-jazzy-ament-pep257)").main
    monkeypatch.chdir(REPO)
    assert main(argv=PATHS) == 0, "Found code style errors / warnings"
