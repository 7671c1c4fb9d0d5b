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

"""What every benchmark records about where it ran, how it saves a figure, what it runs."""
from __future__ import annotations

import os
import platform
import sys
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path


def machine() -> dict:
    """
    Return the machine and versions, for the JSON reports.

    No rclpy import: the training benchmark also runs where there is no ROS.
    """
    import numpy
    import torch
    rclpy_version = "unknown"  # no metadata on a colcon / apt install
    for dist in ("ros-rclpy", "rclpy"):  # the PyPI wheel first: a stale rclpy egg-info may linger
        try:
            rclpy_version = f"{version(dist)} ({dist})"
            break
        except PackageNotFoundError:
            continue
    cpu = "unknown"
    try:
        cpu = next(line.split(":", 1)[1].strip() for line in
                   Path("/proc/cpuinfo").read_text().splitlines() if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return {"platform": platform.platform(), "cpu": cpu, "cpus": os.cpu_count(),
            "python": sys.version.split()[0], "torch": torch.__version__,
            "numpy": numpy.__version__, "rclpy": rclpy_version,
            "rmw": os.environ.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp (default)"),
            "load_average_at_start": list(os.getloadavg()),
            "python_loop_1e6_ms": python_loop_ms()}


def python_loop_ms(n: int = 10**6) -> float:
    """
    Return the best of 3 wall times (ms) of a bare Python loop of ``n`` additions.

    The machine's speed at the time of a run, as a yardstick: this shared VM's varies up to
    3x between sessions (CPU steal), so per-tick figures in µs compare within one run, or
    between runs at the same yardstick.
    """
    import time
    best = float("inf")
    for _ in range(3):
        start, total = time.perf_counter(), 0
        for i in range(n):
            total += i
        best = min(best, time.perf_counter() - start)
    return 1e3 * best


def save_figure(fig, ax, path: Path, title: str) -> Path:
    """Title, grid, legend, tight layout; write ``path`` (PNG) and close the figure."""
    import matplotlib.pyplot as plt
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    from nn_smo_ros.plotting import write_png  # the package's compact palette PNG
    write_png(fig, path)
    plt.close(fig)
    return path


def shipped_gain_network(config: Path):
    """
    Return a configuration run with its shipped gain network, and that network.

    The configurations run the learned Riccati gain (``models/<observer.model>``); their
    gain networks are ``models/gain_network/<observer.model>``, run as they were trained
    (their mode, SMC gains and integrator). Returns ``(Config, module)``.
    """
    from nn_smo_ros.config import load_config
    from nn_smo_ros.core.model_file import load_model
    from nn_smo_ros.experiment import run_as_trained
    cfg = load_config(config)
    name = Path(cfg.observer.model).name  # the tanks' configurations name gain_network/ already
    path = Path(__file__).resolve().parent.parent / "models" / "gain_network" / name
    module, metadata = load_model(path)
    return run_as_trained(cfg, metadata).with_overrides({"observer.model": str(path)}), module
