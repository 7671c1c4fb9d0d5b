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

"""What the tests of the two-namespace benchmarks share: whether they can run, and cleanup."""
import os
import signal
import subprocess
import sys
from pathlib import Path
from typing import Optional, Set, Tuple

import pytest

REPO = Path(__file__).resolve().parent.parent


def rig_unavailable(script: Path) -> Optional[str]:
    """Return why ``script`` (a benchmark with ``--check``) cannot run here, or None."""
    if os.geteuid() != 0:
        return "needs root for ip netns; run as root"
    proc = subprocess.run([sys.executable, str(script), "--check"], capture_output=True,
                          text=True, timeout=60)
    return None if proc.returncode == 0 else (proc.stdout + proc.stderr).strip()


def namespaces() -> Set[str]:
    """Return the names of the network namespaces that exist now."""
    out = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
    return {line.split()[0] for line in out.splitlines() if line.strip()}


def run_rig_benchmark(cmd, timeout: float) -> Tuple[subprocess.Popen, str]:
    """
    Run a rig benchmark ``cmd`` to its end; return the finished process and its output.

    Past ``timeout`` (s) it is stopped as a user would (SIGINT, on which it tears the rig
    down), killed if that fails too, and the test fails. Checks that the run left neither
    namespace nor link behind, whatever its exit status.
    """
    proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGINT)
        try:
            out, _ = proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, _ = proc.communicate()
        pytest.fail(f"{' '.join(map(str, cmd[1:2]))} did not finish in {timeout:g} s:\n{out}")
    ours = {f"nnsmo{proc.pid}a", f"nnsmo{proc.pid}b"}
    assert not ours & namespaces(), "the namespaces are still there"
    links = subprocess.run(["ip", "-o", "link", "show"], capture_output=True, text=True).stdout
    assert f"nnsmo{proc.pid}" not in links, "a veth/TAP of the run is left in the root namespace"
    return proc, out
