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
The ament flake8 check, as ROS 2 packages carry it (ament_python's template).

It runs over the whole package: nn_smo_ros/, experiments/, benchmarks/, test/, launch/
and setup.py.
"""
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8(monkeypatch):
    main_with_errors = pytest.importorskip(
        "ament_flake8.main", reason="ament_flake8 is not installed (scripts/setup.sh "
        "installs it; on Jazzy: ros-jazzy-ament-flake8)").main_with_errors
    # ament_flake8 checks the current directory; hidden folders (.venv) are left out, and
    # colcon's build/, install/ and log/ are named.
    monkeypatch.chdir(REPO)
    rc, errors = main_with_errors(argv=["--config", str(REPO / "test" / "flake8.ini"),
                                        "--exclude", "./build", "./install", "./log"])
    assert rc == 0, f"{len(errors)} flake8 errors:\n" + "\n".join(errors[:50])
