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
The copyright check, as ROS 2 packages carry it (ament_python's template).

Every Python file opens with a copyright line and the Apache-2.0 notice (package.xml's
license, LICENSE's text). ament_copyright checks it where it is installed (a ROS 2
install: ros-jazzy-ament-copyright; it is not on PyPI); the same notice is checked here
line by line everywhere, so a new file without it fails on this machine too.
"""
import re
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
PATHS = ["nn_smo_ros", "experiments", "benchmarks", "test", "launch", "setup.py"]
NOTICE = [
    "#",
    '# Licensed under the Apache License, Version 2.0 (the "License");',
    "# you may not use this file except in compliance with the License.",
    "# You may obtain a copy of the License at",
    "#",
    "#     http://www.apache.org/licenses/LICENSE-2.0",
    "#",
    "# Unless required by applicable law or agreed to in writing, software",
    '# distributed under the License is distributed on an "AS IS" BASIS,',
    "# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.",
    "# See the License for the specific language governing permissions and",
    "# limitations under the License.",
]


def _python_files():
    listed = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard",
                             "--", *PATHS], cwd=REPO, capture_output=True, text=True)
    if listed.returncode != 0:  # not a git checkout (an sdist): every file under PATHS
        found = [REPO / "setup.py"]
        for name in PATHS[:-1]:
            found += sorted((REPO / name).rglob("*.py"))
        return found
    return [REPO / f for f in listed.stdout.split() if f.endswith(".py")]


def notice_problem(path: Path):
    """Return what is wrong with ``path``'s copyright notice, or None."""
    lines = path.read_text(encoding="utf-8").splitlines()
    if lines and lines[0].startswith("#!"):
        lines = lines[1:]
    if not lines or not re.fullmatch(r"# Copyright \d{4}(-\d{4})? \S.*", lines[0]):
        return "no '# Copyright <year> <holder>' first line"
    if lines[1:1 + len(NOTICE)] != NOTICE:
        return "no Apache-2.0 notice after the copyright line"
    return None


@pytest.mark.copyright
@pytest.mark.linter
def test_copyright_notice_in_every_python_file():
    files = _python_files()
    assert len(files) > 100  # the package, the bench, the benchmarks and the tests
    problems = [f"{p.relative_to(REPO)}: {why}" for p in files if (why := notice_problem(p))]
    assert not problems, "\n".join(problems)


@pytest.mark.copyright
@pytest.mark.linter
def test_ament_copyright(monkeypatch):
    main = pytest.importorskip(
        "ament_copyright.main", reason="ament_copyright is not installed (not on PyPI; on "
        "Jazzy: ros-jazzy-ament-copyright)").main
    monkeypatch.chdir(REPO)
    assert main(argv=PATHS) == 0, "Found errors"


def test_the_notice_check_refuses_a_file_without_it(tmp_path):
    good = tmp_path / "good.py"
    good.write_text("#!/usr/bin/env python3\n# Copyright 2026 someone\n" + "\n".join(NOTICE)
                    + "\n\n\"\"\"Doc.\"\"\"\n")
    assert notice_problem(good) is None
    bare = tmp_path / "bare.py"
    bare.write_text('"""Doc."""\n')
    assert "Copyright" in notice_problem(bare)
    cut = tmp_path / "cut.py"
    cut.write_text("# Copyright 2026 someone\n" + "\n".join(NOTICE[:4]) + "\n")
    assert "Apache-2.0 notice" in notice_problem(cut)
