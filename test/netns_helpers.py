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
import subprocess
import sys
from pathlib import Path
from typing import Optional, Set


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
