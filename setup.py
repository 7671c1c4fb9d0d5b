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

"""ament_python package nn_smo_ros (builds with colcon and with pip)."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "nn_smo_ros"

setup(
    name=PACKAGE,
    version="0.1.0",
    # The research bench (experiments/) and the benchmarks run from a checkout: not installed.
    packages=find_packages(exclude=["test", "test.*", "experiments", "experiments.*",
                                    "benchmarks", "benchmarks.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml", "LICENSE"]),
        (f"share/{PACKAGE}/config", sorted(glob("config/*.yaml"))),
        # Each model with its documented held-out evaluation (<model>_eval.json): the
        # learned Riccati gains the configurations run (observer.mode riccati).
        (f"share/{PACKAGE}/models", sorted(glob("models/*.pt") + glob("models/*_eval.json"))),
        # The gain networks (observer.mode nn / nn_smc) and the paper's set-up.
        *((f"share/{PACKAGE}/models/{folder}",
           sorted(glob(f"models/{folder}/*.pt") + glob(f"models/{folder}/*_eval.json")))
          for folder in ("gain_network", "paper")),
        (f"share/{PACKAGE}/launch", sorted(glob("launch/*.py"))),
    ],
    python_requires=">=3.10",
    install_requires=[
        "setuptools",
        "numpy",
        "pyyaml",
        # Pinned: an unpinned torch pulls a multi-GB CUDA build.
        "torch==2.13.0",
        "mcap",
        "mcap-ros2-support",
        "matplotlib",
        # The learned Riccati gain's few constants are fitted by SciPy's L-BFGS-B, whose
        # line search survives a trial step that diverges (torch's strong-Wolfe stalls).
        "scipy",
    ],
    # rosbags: an independent rosbag2 reader/writer for the interoperability tests;
    # filterpy: an independent EKF/UKF the baselines are checked against step by step.
    extras_require={"test": ["pytest", "rosbags", "filterpy"]},
    zip_safe=True,
    maintainer="nn_smo_ros maintainers",
    maintainer_email="maintainers@nn-smo-ros.dev",
    description="Neural-network-gain sliding-mode observers (software sensors) for ROS 2",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "nn_smo_train = nn_smo_ros.cli.train:main",
            "nn_smo_evaluate = nn_smo_ros.cli.evaluate:main",
            "nn_smo_demo = nn_smo_ros.cli.demo:main",
            "plant_simulator_node = nn_smo_ros.nodes.plant_simulator:main",
            "observer_node = nn_smo_ros.nodes.observer:main",
            "fleet_observer_node = nn_smo_ros.nodes.fleet_observer:main",
            "bag_recorder = nn_smo_ros.nodes.recorder:main",
            "bag_player = nn_smo_ros.nodes.player:main",
        ],
    },
)
