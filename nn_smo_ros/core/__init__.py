"""The ROS-free core of nn_smo_ros: plants, observer, gain network, training, metrics.

Nothing here imports rclpy or mcap; the nodes and bag tools are thin adapters around it.
"""
from .gain_network import FEATURES, GainNetwork
from .integrators import INTEGRATORS, euler_step, get_integrator, rk4_step
from .metrics import convergence_time, estimation_metrics
from .model_file import (ModelFileError, ModelMismatchError, build_metadata, check_model,
                         gain_network_from_model, load_model, model_mismatches, save_model)
from .observer import MODES, Observer, ObserverError, ObserverSettings
from .signals import InputSignal, SignalError
from .simulation import PlantSimulator, Trajectories, sample_box, simulate
from .systems import (PLANTS, Plant, PlantError, available_plants, make_plant, register_plant,
                      resolve_plant_class)
from .training import TrainingData, TrainingResult, TrainingSettings, train_gain_network

__all__ = [
    "FEATURES", "GainNetwork", "INTEGRATORS", "euler_step", "get_integrator", "rk4_step",
    "convergence_time", "estimation_metrics", "ModelFileError", "ModelMismatchError",
    "build_metadata", "check_model", "gain_network_from_model", "load_model",
    "model_mismatches", "save_model", "MODES", "Observer", "ObserverError", "ObserverSettings",
    "InputSignal", "SignalError", "PlantSimulator", "Trajectories", "sample_box", "simulate",
    "PLANTS", "Plant", "PlantError", "available_plants", "make_plant", "register_plant",
    "resolve_plant_class", "TrainingData", "TrainingResult", "TrainingSettings",
    "train_gain_network",
]
