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

"""The ament_python package: package.xml, colcon build layout, pip install layout."""
import os
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent
# As in a checkout: the research bench and the benchmarks beside the package, not in it.
PACKAGE_FILES = ["package.xml", "setup.py", "setup.cfg", "LICENSE", "resource", "nn_smo_ros",
                 "config", "models", "launch", "experiments", "benchmarks"]
#: What `ros2 pkg executables nn_smo_ros` lists: the nodes and the user tools, nothing of the
#: research bench (experiments/, run from a checkout).
EXECUTABLES = {"nn_smo_train", "nn_smo_evaluate", "nn_smo_demo", "observer_node",
               "plant_simulator_node", "fleet_observer_node", "bag_recorder", "bag_player"}


def _copy_package(dest: Path) -> Path:
    dest.mkdir(parents=True)
    for name in PACKAGE_FILES:
        src = REPO / name
        if src.is_dir():
            shutil.copytree(src, dest / name, ignore=shutil.ignore_patterns("__pycache__"))
        elif src.exists():
            shutil.copy2(src, dest / name)
    return dest


def test_package_xml():
    root = ET.parse(REPO / "package.xml").getroot()
    assert root.tag == "package" and root.get("format") == "3"
    assert root.findtext("name") == "nn_smo_ros"
    email = root.find("maintainer").get("email")
    assert re.fullmatch(r"[^@\s]+@[^@\s]+\.[a-z]{2,}", email)  # colcon ignores invalid ones
    deps = {e.text for e in root if e.tag in ("exec_depend", "depend")}
    assert {"rclpy", "std_msgs", "sensor_msgs", "diagnostic_msgs", "std_srvs", "python3-numpy",
            "python3-yaml"} <= deps
    assert "python3-pytest" in {e.text for e in root.iter("test_depend")}
    assert root.find("export/build_type").text == "ament_python"
    setup_cfg = (REPO / "setup.cfg").read_text()
    assert "script_dir=$base/lib/nn_smo_ros" in setup_cfg
    assert "install_scripts=$base/lib/nn_smo_ros" in setup_cfg
    assert "tests_require" not in (REPO / "setup.py").read_text()


@pytest.mark.slow
def test_colcon_build_layout(tmp_path):
    colcon = BIN / "colcon"
    if not colcon.exists():
        pytest.fail("colcon is not installed in this environment; run scripts/setup.sh")
    _copy_package(tmp_path / "ws/src/nn_smo_ros")
    env = {**os.environ, "PATH": f"{BIN}:{os.environ['PATH']}"}
    r = subprocess.run([str(colcon), "build"], cwd=tmp_path / "ws", env=env, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    install = tmp_path / "ws/install/nn_smo_ros"
    assert EXECUTABLES == {p.name for p in (install / "lib/nn_smo_ros").iterdir()}
    assert (install / "share/ament_index/resource_index/packages/nn_smo_ros").is_file()
    assert (install / "share/nn_smo_ros/package.xml").is_file()
    assert "Apache License" in (install / "share/nn_smo_ros/LICENSE").read_text()
    shipped = {p.name for p in (REPO / "config").glob("*.yaml")}
    assert shipped == {p.name for p in (install / "share/nn_smo_ros/config").iterdir()}
    # The installed executable runs (as `ros2 run nn_smo_ros nn_smo_train` would start it).
    site = next((install / "lib").glob("python3*/site-packages"))
    r = subprocess.run([sys.executable, str(install / "lib/nn_smo_ros/nn_smo_train"), "--help"],
                       env={**env, "PYTHONPATH": str(site)}, capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0 and "nn_smo_train" in r.stdout, r.stderr


@pytest.mark.slow
def test_pip_install_layout(tmp_path):
    """
    What `pip install .` installs: the wheel's console scripts and share/ data files.

    (A wheel rather than a real install, which would replace this environment's own copy.)
    """
    src = _copy_package(tmp_path / "src")
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps",
                        "--no-build-isolation", "-w", str(tmp_path / "wheels"), str(src)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    wheel = zipfile.ZipFile(next((tmp_path / "wheels").glob("nn_smo_ros-*.whl")))
    names = wheel.namelist()
    data = "nn_smo_ros-0.1.0.data/data/"
    assert data + "share/nn_smo_ros/package.xml" in names
    assert data + "share/ament_index/resource_index/packages/nn_smo_ros" in names
    assert data + "share/nn_smo_ros/config/sin_cos_oscillator.yaml" in names
    entry_points = wheel.read("nn_smo_ros-0.1.0.dist-info/entry_points.txt").decode()
    scripts = {line.split(" = ")[0] for line in entry_points.splitlines() if " = " in line}
    assert scripts == EXECUTABLES and "experiments/__init__.py" not in names
    assert EXECUTABLES <= {p.name for p in BIN.iterdir()}  # and this environment has them


def test_core_imports_neither_rclpy_nor_mcap():
    code = ("import sys, nn_smo_ros.core, nn_smo_ros.experiment, nn_smo_ros.config; "
            "bad = [m for m in sys.modules if m.split('.')[0] in ('rclpy', 'mcap', 'mcap_ros2')]; "
            "assert not bad, bad")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr


def test_launch_file_and_its_logic():
    from nn_smo_ros.config import ConfigError
    from nn_smo_ros.launch_support import launch_nodes, node_specs
    launch_file = (REPO / "launch/nn_smo_ros.launch.py").read_text()
    assert "node_specs(" in launch_file and "generate_launch_description" in launch_file
    specs = node_specs("three_tank_exp2.yaml", rate_factor=10.0)
    assert [(s.executable, s.name) for s in specs] == [("observer_node", "observer"),
                                                       ("plant_simulator_node", "plant_simulator")]
    assert specs[0].params_file == (REPO / "config/three_tank_exp2.yaml").resolve()
    assert specs[1].parameters == {"simulator.rate_factor": 10.0}
    assert len(node_specs(with_simulator=False)) == 1
    # What the launch files hand to launch_ros (not on PyPI): a Node action per spec.
    actions = launch_nodes(lambda **kwargs: kwargs, specs)
    assert actions[1] == {"package": "nn_smo_ros", "executable": "plant_simulator_node",
                          "name": "plant_simulator", "output": "screen",
                          "parameters": [str(specs[1].params_file),
                                         {"simulator.rate_factor": 10.0}]}
    for name in ("nn_smo_ros", "fleet_shards"):
        assert "launch_nodes(Node, specs)" in (REPO / f"launch/{name}.launch.py").read_text()
    setup_py = (REPO / "setup.py").read_text()
    for s in specs:
        assert f'"{s.executable} = nn_smo_ros.' in setup_py
    with pytest.raises(ConfigError, match="cannot find 'nope.yaml'"):
        node_specs("nope.yaml")


def test_readme_opens_with_title_paragraph_and_the_two_quick_start_commands():
    """
    Check that the README opens with its title, a paragraph and the two quick-start commands.

    The README: its title, one paragraph, then '## Quick start' with the set-up-and-run
    command and the test command, which are exactly what .ci/run runs.
    """
    text = (REPO / "README.md").read_text()
    blocks = text.split("\n\n")
    assert blocks[0] == "# nn_smo_ros" and not blocks[1].startswith(("#", "```"))
    assert blocks[2] == "## Quick start" and blocks[3].startswith("```bash\n")
    commands = [line.split("  #")[0].strip() for line in blocks[3].splitlines()[1:-1]]
    r = subprocess.run(["bash", str(REPO / ".ci/run"), "--print-commands"], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines() == commands
    assert commands[0].startswith("bash scripts/setup.sh && ") and "pytest" in commands[1]
    assert (REPO / "scripts/setup.sh").is_file()
    # Every relative link of the README and of docs/index.md points to a file of the tree.
    for page in (REPO / "README.md", REPO / "docs/index.md"):
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", page.read_text()):
            if not target.startswith(("http:", "https:")):
                assert (page.parent / target).exists(), (page.name, target)


#: docs/ is read on GitHub and cloned with every checkout: issue 19's budget for it.
DOCS_BUDGET_BYTES = 3_000_000


def test_docs_stay_within_their_budget_and_show_every_figure():
    # The committed files (git's list where there is one: a checkout also holds ignored
    # results under docs/), each figure named by a page.
    listed = subprocess.run(["git", "ls-files", "docs"], cwd=REPO, capture_output=True,
                            text=True)
    files = ([REPO / f for f in listed.stdout.splitlines()] if listed.returncode == 0
             else (REPO / "docs").rglob("*"))
    files = [p for p in files if p.is_file()]  # not one deleted and not yet committed
    assert files, "no docs/ files found"
    sizes = sorted(((p.stat().st_size, p.relative_to(REPO).as_posix()) for p in files),
                   reverse=True)
    total = sum(s for s, _ in sizes)
    assert total <= DOCS_BUDGET_BYTES, (
        f"docs/ holds {total / 1e6:.2f} MB, over its {DOCS_BUDGET_BYTES / 1e6:g} MB budget; "
        f"the largest: {sizes[:5]}")
    pages = {p: p.read_text() for p in files if p.suffix == ".md"}
    pages[REPO / "README.md"] = (REPO / "README.md").read_text()

    def named(path, page, text):  # as a link's or an image's whole target, not a suffix
        rel = re.escape(Path(os.path.relpath(path, page.parent)).as_posix())
        return re.search(rf"(?<![\w.-]){rel}(?![\w.-])", text) is not None

    unshown = [p.relative_to(REPO).as_posix() for p in files if p.suffix in (".png", ".svg")
               and not any(named(p, page, text) for page, text in pages.items())]
    assert not unshown, f"figures no page shows: {unshown}"
