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
The ROS-free core of nn_smo_ros: plants, observer, gain network, training, metrics.

Nothing here imports rclpy or mcap; the nodes and bag tools are thin adapters around it.
The names below load their module (and torch) on first use, so that a tool that needs only
:mod:`.choices` or :mod:`.diagnostics` (``bag_recorder``, validating a parameter file)
starts without torch.
"""
import importlib
from pathlib import Path

_EXPORTS = {
    "gain_network": ("FEATURES", "GainNetwork"),
    "integrators": ("INTEGRATORS", "euler_step", "get_integrator", "rk4_step"),
    "metrics": ("convergence_time", "estimation_metrics"),
    "model_file": ("ModelFileError", "ModelMismatchError", "build_metadata", "check_model",
                   "gain_network_from_model", "load_model", "model_mismatches", "save_model"),
    "observer": ("MODES", "Observer", "ObserverError", "ObserverSettings"),
    "riccati": ("RiccatiGain", "RiccatiObserver", "UnscentedRiccatiObserver", "riccati_observer"),
    "signals": ("InputSignal", "SignalError"),
    "simulation": ("PlantSimulator", "Trajectories", "sample_box", "simulate"),
    "systems": ("PLANTS", "Plant", "PlantError", "available_plants", "make_plant",
                "register_plant", "resolve_plant_class"),
    "training": ("TrainingData", "TrainingResult", "TrainingSettings", "train_gain_network"),
}
_MODULE_OF = {name: module for module, names in _EXPORTS.items() for name in names}

__all__ = [name for names in _EXPORTS.values() for name in names]


def __getattr__(name):
    """Load the submodule that defines ``name``, or is ``name`` (PEP 562), on first use."""
    module = _MODULE_OF.get(name)
    if module is None:
        if name.startswith("_") or not (Path(__file__).parent / f"{name}.py").is_file():
            raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
        return importlib.import_module(f".{name}", __name__)
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
