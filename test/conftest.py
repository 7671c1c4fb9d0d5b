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
Test-wide setup: DDS stays on loopback, each test process has its own ROS domain.

This runs before any test module imports rclpy.
"""
import os
import sys
from pathlib import Path

# Network rule: DDS discovery on loopback only, and a domain id of this process's own so
# that parallel test runs never hear each other (valid ids: 0-101 on Linux).
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ["ROS_DOMAIN_ID"] = str(1 + os.getpid() % 100)
_WORKER = os.environ.get("PYTEST_XDIST_WORKER", "")  # 'gw0', 'gw1' under pytest -n N
if _WORKER:
    # Workers of one run must never share a domain (PIDs 100 apart would): a block of four
    # ids per run, from its run id, one per worker.
    _RUN = int(os.environ.get("PYTEST_XDIST_TESTRUNUID", "0")[:8] or "0", 16)
    os.environ["ROS_DOMAIN_ID"] = str(1 + 4 * (_RUN % 25) + int(_WORKER[2:]) % 4)
os.environ.pop("ROS_STATIC_PEERS", None)
# One intra-op thread per process, for this one and every process it starts (the env is
# inherited; torch reads it at import, which has not happened yet). Under ``-n 2`` two
# workers with two OpenMP threads each on two cores made a small training 15x slower
# (92 s against 6 s), spinning threads fighting for the cores; the tensors are too small
# for a second thread to help a process alone.
os.environ["OMP_NUM_THREADS"] = "1"
os.environ["MKL_NUM_THREADS"] = "1"

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "test"))  # helper plants for plugin tests
sys.path.insert(1, str(REPO))  # the research bench (experiments/), run from the checkout


#: Test groups (markers, ``-m unit`` etc.), by file: every file not named here is ``unit``.
GROUPS = {
    "integration": ("test_nodes.py", "test_faults.py", "test_field_robustness.py",
                    "test_fleet.py", "test_two_host.py", "test_fleet_two_host.py",
                    "test_package.py", "test_cli.py",
                    "test_reproduction.py", "test_tools_safety.py", "test_retrain_v2.py"),
    "interop": ("test_bag.py", "test_bag_nodes.py"),
    "perf": ("test_soak.py", "test_training_benchmark.py", "test_tick_cost_benchmark.py",
             "test_latency_benchmark.py", "test_benchmark_runs.py"),
}
_GROUP_OF = {name: group for group, names in GROUPS.items() for name in names}


def pytest_collection_modifyitems(config, items):
    """
    Mark each test with its group.

    Then ``pytest -m unit`` runs the fast in-process ones and ``-m "integration or interop"``
    the ones with real processes and bags.
    """
    import pytest
    for item in items:
        group = _GROUP_OF.get(item.path.name, "unit")
        item.add_marker(getattr(pytest.mark, group))
        if item.get_closest_marker("ros"):
            # Under pytest -n 2 --dist loadgroup (README): the tests that run real-time nodes
            # run one after another on one worker, never beside each other (two sets of
            # nodes on two cores starve each other's timers); in-process tests fill the
            # other worker.
            item.add_marker(pytest.mark.xdist_group("realtime"))
