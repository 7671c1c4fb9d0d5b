"""Configuration: one parameter schema for the ROS nodes and the command-line tools.

Configuration files are ROS 2 parameter files (``config/*.yaml``)::

    /**:
      ros__parameters:
        plant:
          name: sin_cos_oscillator
          output: x1
        observer:
          k0: 5.0

Nested keys become dotted parameter names (``plant.name``), exactly as ``--ros-args
--params-file`` reads them, so the nodes and ``nn_smo_train`` read the same file. Every
parameter is declared in :data:`PARAMETERS` with its type, default, description and
range; unknown keys and out-of-range values are refused with a message that names them.
Plant parameters (``plant.params.<name>``) are checked against the chosen plant.
"""
from __future__ import annotations

import difflib
import math
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple

import yaml

from .core.baselines import high_gain_chain
from .core.gain_network import FEATURES, OUTPUT_ACTIVATIONS, OUTPUT_INITS, STRUCTURES
from .core.integrators import INTEGRATORS
from .core.observer import MODES, ObserverSettings
from .core.saturation import EstimateBounds
from .core.signals import InputSignal
from .core.systems import Plant, make_plant
from .core.training import TrainingSettings

PACKAGE = "nn_smo_ros"


class ConfigError(ValueError):
    """A configuration file or value that cannot be used."""


@dataclass(frozen=True)
class ParamSpec:
    """One declared parameter.

    ``kind`` is one of 'bool', 'int', 'float', 'str', 'float[]', 'str[]' (ROS parameter
    types); ``choices`` restricts strings; ``low``/``high`` bound numbers (inclusive).
    """

    name: str
    kind: str
    default: Any
    description: str
    choices: Tuple[str, ...] = ()
    low: Optional[float] = None
    high: Optional[float] = None

    def check(self, value: Any) -> Any:
        """Return ``value`` converted to this parameter's type, or raise ConfigError."""
        def fail(expected: str) -> ConfigError:
            return ConfigError(f"parameter '{self.name}' = {value!r}: expected {expected}")

        kind = self.kind
        if kind == "bool":
            if not isinstance(value, bool):
                raise fail("true or false")
            return value
        if kind in ("int", "float"):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise fail(f"a number ({kind})")
            if kind == "int" and (isinstance(value, float) and not value.is_integer()):
                raise fail("an integer")
            v = int(value) if kind == "int" else float(value)
            if kind == "float" and not math.isfinite(v):
                raise fail("a finite number")
            self._range(v, fail)
            return v
        if kind == "str":
            if not isinstance(value, str):
                raise fail("a string")
            if self.choices and value not in self.choices:
                raise fail(f"one of {list(self.choices)}")
            return value
        if kind == "float[]":
            if not isinstance(value, (list, tuple)) or any(
                    isinstance(v, bool) or not isinstance(v, (int, float)) for v in value):
                raise fail("a list of numbers")
            out = [float(v) for v in value]
            if any(not math.isfinite(v) for v in out):
                raise fail("finite numbers")
            for v in out:
                self._range(v, fail)
            return out
        if kind == "str[]":
            if not isinstance(value, (list, tuple)) or any(not isinstance(v, str) for v in value):
                raise fail("a list of strings")
            bad = [v for v in value if self.choices and v not in self.choices]
            if bad:
                raise fail(f"entries from {list(self.choices)} (not {bad})")
            return list(value)
        raise AssertionError(kind)

    def _range(self, v: float, fail) -> None:
        if self.low is not None and v < self.low:
            raise fail(f">= {self.low}")
        if self.high is not None and v > self.high:
            raise fail(f"<= {self.high}")


def _p(name, kind, default, description, **kw) -> ParamSpec:
    return ParamSpec(name, kind, default, description, **kw)


#: Every parameter shared by the nodes and the tools. Node-specific ones (topics, QoS)
#: are declared by the nodes with the same machinery.
PARAMETERS: Tuple[ParamSpec, ...] = (
    _p("plant.name", "str", "sin_cos_oscillator",
       "Registered plant name, or a plugin plant 'package.module:ClassName'"),
    _p("plant.output", "str", "",
       "Output variant of the plant (e.g. 'x1' or 'x1+x2'); '' = its default"),
    # --- simulation ---
    _p("simulation.dt", "float", 0.01, "Sampling and integration step (s)", low=1e-6),
    _p("simulation.integrator", "str", "euler", "Plant integrator", choices=tuple(INTEGRATORS)),
    _p("simulation.substeps", "int", 1,
       "Plant integration steps per sample; > 1 makes the truth finer than the observer's "
       "one-step model (no 'inverse crime' in noise-free comparisons)", low=1, high=1000),
    # Only plant_simulator_node reads it (the tools use training.horizon and
    # evaluation.horizon): a simulator started by hand runs until it is stopped.
    _p("simulation.horizon", "float", 0.0,
       "plant_simulator_node stops and exits after this much simulated time (s); 0 = runs "
       "until stopped (SIGINT/SIGTERM)", low=0.0),
    _p("simulation.process_noise_std", "float", 0.0,
       "Process-noise intensity sigma_w: x += sigma_w sqrt(dt) N(0, I) each step", low=0.0),
    _p("simulation.measurement_noise_std", "float", 0.0,
       "Measurement-noise std sigma_v: y = h(x) + sigma_v N(0, I)", low=0.0),
    _p("simulation.seed", "int", 0, "Seed of the noise realisation", low=0),
    _p("simulation.x0", "float[]", [], "Initial plant state (n values); [] = the plant's default"),
    # --- input signal ---
    _p("input.kind", "str", "zero", "Input signal u(t)", choices=InputSignal.KINDS),
    _p("input.value", "float[]", [0.0], "Constant input (1 value broadcast, or p values)"),
    _p("input.u_max", "float[]", [1.0], "Square wave: u where sin(5 pi f t) > 0"),
    _p("input.u_min", "float[]", [0.0], "Square wave: u elsewhere"),
    _p("input.frequency", "float", 1.0, "Square wave f / sine frequency (Hz)", low=0.0),
    _p("input.amplitude", "float[]", [1.0], "Sine amplitude"),
    _p("input.offset", "float[]", [0.0], "Sine offset"),
    # --- observer ---
    _p("observer.mode", "str", "nn",
       "nn (gain network only: the best found, docs/results.md), nn_smc (the paper: gain "
       "network + adaptive SMC), constant_smc, constant, smc", choices=tuple(MODES)),
    # Upper bounds: a K0 or alpha beyond 1e4 is a typo, never a tuning (K0 dt > 2 is
    # already unstable at dt = 0.01; 1e300 diverged 271 times in 4 s on the tanks).
    _p("observer.k0", "float", 5.0, "SMC gain K0 in K = K0 + alpha ||s||^2 (1/s)", low=0.0,
       high=1e4),
    _p("observer.alpha", "float", 0.01, "SMC adaptation alpha in K = K0 + alpha ||s||^2",
       low=0.0, high=1e4),
    _p("observer.boundary_layer", "float", 1.0, "phi in tanh(s / phi); 1 = the paper", low=1e-9,
       high=1e6),
    _p("observer.integrator", "str", "rk4",
       "Integrator of the observer's model over a step (the correction is injected once per "
       "sample either way); 'euler' is the paper's", choices=tuple(INTEGRATORS)),
    _p("observer.constant_gain", "float[]", [],
       "n*m gain entries (row-major) for the constant* modes"),
    _p("observer.xhat0", "float[]", [], "Initial estimate (n values); [] = the plant's default"),
    _p("observer.divergence_bound", "float", 1e6,
       "An estimate beyond this magnitude (or non-finite) is reset and reported", low=1e-6,
       high=1e12),
    _p("observer.estimate_saturation", "bool", True,
       "Hold the estimate in a box after every step: observer.estimate_lower/upper, or, "
       "where those are [], the plant's declared state range (none for a plant that "
       "declares none); false = no box"),
    _p("observer.estimate_lower", "float[]", [],
       "Saturation of the estimate: after every step each x̂_i is held at or above this (n "
       "values; the remedy for high-gain peaking). The box should hold every state the "
       "plant can reach; [] = the plant's declared state range (observer.estimate_saturation)"),
    _p("observer.estimate_upper", "float[]", [],
       "Saturation of the estimate: upper bounds (n values), as observer.estimate_lower; "
       "[] = the plant's declared state range"),
    _p("observer.model", "str", "sin_cos_oscillator_x1.pt",
       "Gain-network model file: a path, or a file name under share/nn_smo_ros/models "
       "(the default: the default plant's shipped model)"),
    _p("observer.model_sha256", "str", "", "If set, the model file's SHA-256 must match"),
    _p("observer.fast_path", "bool", True,
       "Step on the NumPy fast path (weights read from the model file; used only if it "
       "agrees with the TorchScript module to 1e-6), else through torch"),
    _p("observer.max_gap", "float", 5.0,
       "A measurement gap up to this (s) is bridged by open-loop prediction", low=0.0),
    _p("observer.gap_policy", "str", "predict",
       "Beyond observer.max_gap: keep predicting ('predict') or re-initialise ('reset')",
       choices=("predict", "reset")),
    _p("observer.backward_reset", "float", 1.0,
       "A stamp this far (s) behind the last one re-initialises (bag loop, restarted plant); "
       "a smaller step back is refused", low=0.0),
    _p("observer.diagnostics_period", "float", 1.0, "Period of /diagnostics (s)", low=0.01),
    _p("observer.stale_after", "float", 0.5,
       "Diagnostics report 'stale' when no measurement arrived for this long (s)", low=0.0),
    _p("observer.predict_after", "float", 0.05,
       "With no measurement for this long (s), publish open-loop predicted estimates at the "
       "model rate until one arrives (at most observer.max_gap); 0 = never", low=0.0),
    _p("observer.future_tolerance", "float", 10.0,
       "A measurement stamped more than this (s) ahead of the node's clock (use_sim_time: "
       "/clock) is refused (stamp_far_future); 0 = no check", low=0.0),
    _p("observer.input_wait", "float", 0.01,
       "A measurement waits up to this long (s) for the input stamped at or after it, then "
       "is used with the input held at its stamp (counted: input_wait_expired); 0 = use the "
       "input held at its stamp at once (for inputs slower than the sensor, or sent on change)",
       low=0.0, high=10.0),
    _p("observer.time_jump", "float", 0.25,
       "A stamp this far (s, at least 5 dt) or more ahead of the last one, or "
       "observer.backward_reset behind it, is held until observer.time_jump_confirm "
       "measurements confirm it (a dropout's end or a new time base); otherwise it is "
       "refused as stamp_outlier", low=0.0),
    _p("observer.time_jump_confirm", "int", 5,
       "Consecutive measurements that confirm a time jump; 1 = act on the first", low=1,
       high=1000),
    _p("observer.publisher_policy", "str", "warn",
       "More than one publisher on measured_output or input: 'warn' (use every message, "
       "WARN in /diagnostics and the log, naming them) or 'exclusive' (refuse that topic's "
       "messages as multiple_publishers, ERROR, until one is left)",
       choices=("warn", "exclusive")),
    # --- ROS interfaces (nodes only) ---
    # --- fleet (fleet_observer_node: many plants of one system in one process) ---
    _p("fleet.namespaces", "str[]", [],
       "Namespaces of the observed plants (each publishes <ns>/measured_output and "
       "<ns>/input; estimates go to <ns>/estimated_state ...); [] = fleet.count plants "
       "named /<fleet.prefix><i>"),
    _p("fleet.count", "int", 0, "Number of plants when fleet.namespaces is empty", low=0,
       high=100000),
    _p("fleet.prefix", "str", "plant", "Namespace prefix of the plants when counted"),
    _p("fleet.tick_period", "float", 0.0,
       "Period (s) of the batched step over every plant with a new measurement; 0 = the "
       "model's dt (adds up to one period of latency)", low=0.0),
    _p("qos.reliability", "str", "best_effort",
       "Reliability of the measurement topics (sensor-data style by default)",
       choices=("best_effort", "reliable")),
    _p("qos.depth", "int", 10, "History depth of the measurement topics", low=1, high=10000),
    _p("simulator.rate_factor", "float", 1.0,
       "Simulated seconds per wall-clock second (1 = real time)", low=1e-3, high=1e4),
    _p("simulator.publish_clock", "bool", False,
       "Publish /clock with the simulated time (for use_sim_time consumers)"),
    _p("simulator.wait_for_subscribers", "int", 0,
       "Start only once this many subscribers listen to measured_output", low=0),
    _p("simulator.wait_timeout", "float", 10.0,
       "Give up waiting for subscribers after this long (s) and start anyway", low=0.0),
    # --- gain network ---
    _p("gain_network.features", "str[]", ["u", "y", "s", "xhat"],
       "Network inputs (the paper: [t, u, y]; u is dropped for autonomous plants)",
       choices=FEATURES),
    _p("gain_network.hidden_width", "int", 64, "Neurons per hidden layer", low=1),
    _p("gain_network.hidden_layers", "int", 2, "Hidden layers (tanh)", low=1),
    _p("gain_network.output_activation", "str", "linear", "Output layer activation",
       choices=OUTPUT_ACTIVATIONS),
    _p("gain_network.output_scale", "float", 1.0, "Scale of the network output", low=0.0),
    _p("gain_network.output_init", "str", "xavier",
       "Output layer's initial weights: xavier (the paper) or zero (training starts from "
       "the open-loop observer)", choices=OUTPUT_INITS),
    _p("gain_network.structure", "str", "free",
       "free: the network outputs every gain entry; high_gain (one output): it outputs "
       "log(theta / theta_init) of a high-gain gain [c1 theta, ..., cn theta^n] along the "
       "plant's derivative chain (output_activation tanh with output_scale a bounds it to "
       "theta_init * exp(+-a))", choices=STRUCTURES),
    _p("gain_network.theta_init", "float", 1.0,
       "High-gain theta (1/s) where the network outputs 0 (structure high_gain only)",
       low=1e-6),
    # --- training ---
    _p("training.trajectories", "int", 32, "Training initial conditions (x0, xhat0 pairs)", low=1),
    _p("training.validation_trajectories", "int", 8, "Validation initial conditions", low=0),
    _p("training.horizon", "float", 10.0, "Training horizon (s)", low=0.0),
    _p("training.sampling", "str", "lhs", "How initial conditions are drawn",
       choices=("lhs", "uniform")),
    _p("training.include_default_ic", "bool", True,
       "Also train on the plant's default (paper) initial conditions"),
    _p("training.x0_low", "float[]", [], "Lower corner of the plant IC box; [] = plant default"),
    _p("training.x0_high", "float[]", [], "Upper corner of the plant IC box; [] = plant default"),
    _p("training.xhat0_low", "float[]", [], "Lower corner of the observer IC box"),
    _p("training.xhat0_high", "float[]", [], "Upper corner of the observer IC box"),
    _p("training.seed", "int", 0, "Seed of IC sampling, network init and noise", low=0),
    _p("training.adam_steps", "int", 300, "Adam iterations", low=0),
    _p("training.adam_lr", "float", 3e-3, "Adam learning rate", low=0.0),
    _p("training.lbfgs_steps", "int", 20, "L-BFGS iterations after Adam", low=0),
    _p("training.weight_penalty", "float", 1e-3, "lambda of the weight penalty", low=0.0),
    _p("training.penalty_layers", "str", "all", "Layers whose weights are penalised",
       choices=("all", "hidden", "output")),
    _p("training.mse_d_weight", "float", 1.0, "Weight of MSE_d (correction size)", low=0.0),
    _p("training.mse_y_weight", "float", 1.0, "Weight of MSE_y (output error)", low=0.0),
    _p("training.correction_scale", "str", "step", "MSE_d on the per-step correction or its rate",
       choices=("step", "rate")),
    _p("training.ahead_horizon", "float", 0.5,
       "Add the output error of open-loop predictions this far ahead (s) of each estimate "
       "to the loss (MSE_a: it sees the unmeasured states; about a tenth of the plant's "
       "transient; at most the training horizon); 0 = off (the paper)", low=0.0),
    _p("training.ahead_weight", "float", 1.0, "Weight of MSE_a", low=0.0),
    _p("training.log_output_weight", "float", 0.0,
       "Weight of MSE_log, the output error in decades above log_output_floor (rewards a "
       "fast decay after the transient); 0 = off (the paper)", low=0.0),
    _p("training.log_output_floor", "float", 1e-8,
       "Output error (output units) below which MSE_log stops counting decades", low=1e-300),
    _p("training.late_output_weight", "float", 0.0,
       "Weight of MSE_late, the mean squared innovation y_k - yhat_k from late_start on "
       "(what a Kalman gain minimises at steady state, with noisy outputs); 0 = off (the paper)",
       low=0.0),
    _p("training.late_start", "float", 0.0,
       "Time (s) from the start of each training trajectory at which MSE_late starts",
       low=0.0),
    _p("training.truncate_every", "int", 0, "Truncated BPTT window (steps); 0 = full horizon",
       low=0),
    _p("training.grad_clip", "float", 0.0, "Gradient-norm clip; 0 = none", low=0.0),
    _p("training.output", "str", "",
       "Where nn_smo_train writes the model (overwriting a file there); '' = "
       "./<observer.model file name> in the working directory, never over an existing "
       "file (nn_smo_train --force to allow it)"),
    # --- bags: training from recordings, recorder, player ---
    _p("bag.output_topic", "str", "/measured_output",
       "Topic of the measured output in a bag (sensor_msgs/JointState)"),
    _p("bag.input_topic", "str", "/input", "Topic of the plant input in a bag (JointState)"),
    _p("bag.state_topic", "str", "/true_state",
       "Topic of the true state, if recorded (used for the evaluation report only)"),
    _p("bag.validation_fraction", "float", 0.2,
       "Share of a recording's training segments kept for validation", low=0.0, high=0.9),
    _p("bag.max_gap_steps", "float", 5.0,
       "A sensor silence longer than this many dt cuts a recording into separate pieces",
       low=1.0),
    _p("recorder.output", "str", "",
       "Bag directory to create; '' = rosbag2_YYYY_MM_DD-HH_MM_SS in the working directory"),
    _p("recorder.topics", "str[]", [],
       "Topics to record; [] = every topic of the plant and the observer"),
    _p("recorder.all_topics", "bool", False, "Record every topic discovered on the graph"),
    _p("recorder.max_bag_size", "int", 0,
       "Split the bag when a file reaches this many bytes; 0 = no", low=0),
    _p("recorder.max_bag_duration", "float", 0.0,
       "Split the bag after this many seconds per file; 0 = no", low=0.0),
    _p("recorder.chunk_size", "int", 1 << 20, "MCAP chunk size (bytes)", low=1024),
    _p("recorder.flush_period", "float", 1.0,
       "Close the open chunk and sync the file this often (s): a killed recorder loses at "
       "most this much", low=0.01),
    _p("recorder.discovery_period", "float", 0.2, "How often new topics are looked for (s)",
       low=0.01),
    _p("player.bag", "str[]", [], "Bag directories or .mcap files to play, in order"),
    _p("player.rate", "float", 1.0, "Playback rate factor (2 = twice as fast)",
       low=1e-3, high=1e4),
    _p("player.loop", "bool", False, "Play again from the start when the end is reached"),
    _p("player.topics", "str[]", [], "Topics to play; [] = all"),
    _p("player.remap", "str[]", [], "Topic remappings 'from:=to' (bag topic names)"),
    _p("player.clock", "float", 0.0, "Publish /clock with the bag time at this rate (Hz); 0 = no",
       low=0.0),
    _p("player.delay", "float", 0.5,
       "Wait this long (s) after every played topic has its subscribers, before the first "
       "message: a publisher sees a subscriber before that subscriber has matched the "
       "publisher, and a volatile subscriber misses what came before (ros2 bag play --delay)",
       low=0.0),
    _p("player.wait_for_subscribers", "int", 1,
       "Start only once every played topic has at least this many subscribers (0 = play at "
       "once, as ros2 bag play does); see player.wait_for_topics for per-topic counts",
       low=0),
    _p("player.wait_for_topics", "str[]", [],
       "Per-topic subscriber counts 'TOPIC=N' (the bag's name or the remapped one) that "
       "override player.wait_for_subscribers, e.g. '/measured_output=2' when a recorder "
       "and an observer must both listen"),
    _p("player.wait_timeout", "float", 0.0,
       "Give up waiting for subscribers after this long (s) and play anyway, with a warning "
       "naming the topics still short; 0 = wait until they come", low=0.0),
    # --- evaluation ---
    _p("evaluation.trajectories", "int", 50, "Held-out initial conditions", low=1),
    _p("evaluation.horizon", "float", 20.0, "Evaluation horizon (s)", low=0.0),
    _p("evaluation.seed", "int", 1000, "Seed of held-out ICs and noise (differs from training)",
       low=0),
    _p("evaluation.transient", "float", 5.0, "Start of the after-transient window (s)", low=0.0),
    _p("evaluation.threshold", "float", 0.05, "Error-norm bound for the convergence time",
       low=0.0),
    _p("evaluation.named_x0", "float[]", [],
       "Plant state of the named test condition (the paper's); [] = simulation.x0"),
    _p("evaluation.named_xhat0", "float[]", [],
       "Observer state of the named test condition; [] = observer.xhat0"),
)
SPECS: Dict[str, ParamSpec] = {s.name: s for s in PARAMETERS}
PLANT_PARAM_PREFIX = "plant.params."

#: What each node declares: groups ('observer': every observer.* parameter) or single
#: names. A parameter file shared by several nodes (``/**:``) may hold the others: a
#: node ignores them (the offline tools read everything).
NODE_PARAMETERS: Dict[str, Tuple[str, ...]] = {
    "observer_node": ("plant", "simulation.dt", "observer", "qos"),
    "fleet_observer_node": ("plant", "simulation.dt", "observer", "qos", "fleet"),
    "plant_simulator_node": ("plant", "simulation", "simulator", "input", "qos"),
    "bag_recorder": ("recorder", "qos"),
    "bag_player": ("player",),
}


def selected_specs(selection: Sequence[str]) -> List[ParamSpec]:
    """The specs a selection of groups and names (:data:`NODE_PARAMETERS`) covers."""
    unknown = [k for k in selection if k not in SPECS and not any(
        s.name.startswith(k + ".") for s in PARAMETERS)]
    if unknown:
        raise ValueError(f"no parameter or group {unknown}")
    return [s for s in PARAMETERS
            if s.name in selection or s.name.split(".")[0] in selection]


def flatten(tree: Mapping[str, Any], prefix: str = "") -> Dict[str, Any]:
    """Nested dict -> dotted keys, as ROS reads a parameter file."""
    out: Dict[str, Any] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten(value, name + "."))
        else:
            out[name] = value
    return out


def read_parameter_file(path: os.PathLike, node_name: str = "") -> Dict[str, Any]:
    """Dotted parameters from a ROS 2 parameter file.

    Sections ``/**`` (all nodes) are merged first, then the section of ``node_name``
    (with or without a leading slash), as ``--params-file`` does.
    """
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"configuration file '{path}' does not exist") from None
    except yaml.YAMLError as err:
        raise ConfigError(f"configuration file '{path}' is not valid YAML: {err}") from err
    if not isinstance(doc, dict):
        raise ConfigError(f"configuration file '{path}' must map node names to "
                          "'ros__parameters:' sections (e.g. '/**:')")
    merged: Dict[str, Any] = {}
    sections = [k for k in doc if k in ("/**", "**")]
    if node_name:
        sections += [k for k in doc if k.lstrip("/") == node_name.lstrip("/")]
    for key in sections:
        section = doc[key]
        if not isinstance(section, dict) or "ros__parameters" not in section:
            raise ConfigError(f"configuration file '{path}': section '{key}' "
                              "has no 'ros__parameters'")
        merged.update(flatten(section["ros__parameters"] or {}))
    if not sections:
        raise ConfigError(f"configuration file '{path}' has no '/**' section"
                          + (f" and no '{node_name}' section" if node_name else ""))
    return merged


def _suggest(name: str, known: Iterable[str]) -> str:
    close = difflib.get_close_matches(name, list(known), n=3)
    return f" (did you mean {', '.join(close)}?)" if close else ""


class Config:
    """Validated parameter values, with builders for the core's settings objects.

    Parameters
    ----------
    values : dotted name -> value; missing ones take their declared default
    extra_specs : further declared parameters (a node's own)
    source : where the values came from, for messages
    declared : the parameters a node declared (None: all); reading another is a
        programming error (ConfigError), so that a node cannot silently run on a
        default its parameter file meant to set
    """

    def __init__(self, values: Mapping[str, Any], extra_specs: Sequence[ParamSpec] = (),
                 source: str = "configuration",
                 declared: Optional[Sequence[str]] = None) -> None:
        self.source = source
        self.declared = None if declared is None else frozenset(declared)
        self.specs = {**SPECS, **{s.name: s for s in extra_specs}}
        self.values: Dict[str, Any] = {k: s.default for k, s in self.specs.items()}
        plant_params: Dict[str, float] = {}
        unknown = []
        for key, value in values.items():
            if key.startswith(PLANT_PARAM_PREFIX):
                plant_params[key[len(PLANT_PARAM_PREFIX):]] = value
            elif key in self.specs:
                self.values[key] = self.specs[key].check(value)
            elif key in ("use_sim_time",) or key.startswith("qos_overrides."):
                continue  # ROS's own parameters
            else:
                unknown.append(key)
        if unknown:
            raise ConfigError(f"{source}: unknown parameter(s) " + "; ".join(
                f"'{k}'{_suggest(k, self.specs)}" for k in unknown))
        for key, value in plant_params.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ConfigError(
                    f"{source}: plant parameter '{key}' = {value!r}: expected a number")
        self.plant_params = {k: float(v) for k, v in plant_params.items()}
        self._plant: Optional[Plant] = None
        self._cross_check()

    def declares(self, name: str) -> bool:
        """True if parameter ``name`` is part of this configuration (see ``declared``)."""
        return self.declared is None or name in self.declared or name not in SPECS

    def _cross_check(self) -> None:
        """The checks that span parameters, for those this configuration declares."""
        source = self.source
        if not self.declares("plant.name"):
            return
        self.plant  # build (and so validate) the plant now
        if not self.declares("observer.xhat0"):
            return
        try:
            bounds = EstimateBounds(*self.estimate_box(), self.plant.n, self.plant.state_names)
        except ValueError as err:
            raise ConfigError(f"{source}: {err}") from None
        outside = [f"{name} = {v}" for name, v, lo, hi in zip(
            self.plant.state_names, self.xhat0, bounds.lower, bounds.upper) if not lo <= v <= hi]
        if outside:
            raise ConfigError(f"{source}: the initial estimate observer.xhat0 lies outside the "
                              f"estimate's saturation box ({', '.join(outside)}; box "
                              f"{list(bounds.lower)} to {list(bounds.upper)})")
        if self.declares("training.horizon") and self["training.late_output_weight"] > 0 and \
                self["training.late_start"] >= self["training.horizon"]:
            raise ConfigError(f"{source}: training.late_start = {self['training.late_start']} s "
                              f"must be below training.horizon = {self['training.horizon']} s "
                              "(MSE_late would have no sample)")
        if self.declares("gain_network.structure") and \
                self["gain_network.structure"] == "high_gain" and self.plant.m != 1:
            raise ConfigError(f"{source}: gain_network.structure 'high_gain' needs a plant with "
                              f"one output; '{self.plant.name}' has m = {self.plant.m} "
                              f"{self.plant.output_names}")

    def __getitem__(self, name: str) -> Any:
        if not self.declares(name):
            raise ConfigError(f"{self.source}: '{name}' is not a parameter of this node (it "
                              "declares nn_smo_ros.config.NODE_PARAMETERS): a bug, please "
                              "report it")
        return self.values[name]

    def with_overrides(self, overrides: Mapping[str, Any]) -> "Config":
        """A copy with some values replaced (validated again)."""
        merged = {**self.values,
                  **{PLANT_PARAM_PREFIX + k: v for k, v in self.plant_params.items()},
                  **overrides}
        extra = [s for k, s in self.specs.items() if k not in SPECS]
        return Config(merged, extra, self.source, self.declared)

    # ---- builders --------------------------------------------------------------------
    @property
    def plant(self) -> Plant:
        """The configured plant (built once)."""
        if self._plant is None:
            try:
                self._plant = make_plant(self["plant.name"], self["plant.output"],
                                         self.plant_params)
            except ValueError as err:
                raise ConfigError(f"{self.source}: {err}") from err
        return self._plant

    def _vector(self, key: str, default: Sequence[float]) -> List[float]:
        value = list(self[key]) or list(default)
        n = self.plant.n
        if len(value) != n:
            raise ConfigError(f"{self.source}: parameter '{key}' has {len(value)} entries; "
                              f"plant '{self.plant.name}' has n = {n} states "
                              f"{self.plant.state_names}")
        return value

    @property
    def x0(self) -> List[float]:
        """Initial plant state."""
        return self._vector("simulation.x0", self.plant.x0)

    @property
    def xhat0(self) -> List[float]:
        """Initial observer state."""
        return self._vector("observer.xhat0", self.plant.xhat0)

    def named_condition(self) -> Tuple[List[float], List[float]]:
        """``(x0, xhat0)`` of the named test condition (the paper's, where it gives one)."""
        return (self._vector("evaluation.named_x0", self.x0),
                self._vector("evaluation.named_xhat0", self.xhat0))

    def ic_box(self, which: str) -> Tuple[List[float], List[float]]:
        """Training IC box for 'x0' or 'xhat0': (low, high)."""
        default = self.plant.x0_range if which == "x0" else self.plant.xhat0_range
        lo = self._vector(f"training.{which}_low", default[0])
        hi = self._vector(f"training.{which}_high", default[1])
        if any(a > b for a, b in zip(lo, hi)):
            raise ConfigError(f"{self.source}: training.{which}_low must be "
                              f"<= training.{which}_high")
        return lo, hi

    def input_signal(self) -> InputSignal:
        """The configured input signal for the plant's p inputs."""
        try:
            return InputSignal(kind=self["input.kind"], p=self.plant.p, value=self["input.value"],
                               u_max=self["input.u_max"], u_min=self["input.u_min"],
                               frequency=self["input.frequency"],
                               amplitude=self["input.amplitude"], offset=self["input.offset"])
        except ValueError as err:
            raise ConfigError(f"{self.source}: {err}") from err

    def estimate_box(self) -> Tuple[List[float], List[float]]:
        """The saturation box of the estimate, ``(lower, upper)`` (n values each, state
        units; both [] = no box): ``observer.estimate_lower/upper`` when set, else the
        plant's ``state_range``, unless ``observer.estimate_saturation`` is false."""
        lower, upper = list(self["observer.estimate_lower"]), list(self["observer.estimate_upper"])
        if not self["observer.estimate_saturation"]:
            if lower or upper:
                raise ConfigError(f"{self.source}: observer.estimate_saturation is false but "
                                  "observer.estimate_lower/upper are set: set one or the other")
            return [], []
        if not lower and not upper and self.plant.state_range is not None:
            return list(self.plant.state_range[0]), list(self.plant.state_range[1])
        return lower, upper

    def observer_settings(self, dt: Optional[float] = None) -> ObserverSettings:
        """Observer settings; ``dt`` defaults to ``simulation.dt``."""
        try:
            return ObserverSettings(
                dt=float(dt if dt is not None else self["simulation.dt"]),
                k0=self["observer.k0"], alpha=self["observer.alpha"],
                boundary_layer=self["observer.boundary_layer"],
                integrator=self["observer.integrator"], mode=self["observer.mode"],
                constant_gain=list(self["observer.constant_gain"]),
                divergence_bound=self["observer.divergence_bound"],
                estimate_lower=self.estimate_box()[0], estimate_upper=self.estimate_box()[1])
        except ValueError as err:
            raise ConfigError(f"{self.source}: {err}") from err

    def training_settings(self) -> TrainingSettings:
        """Optimiser and loss settings."""
        keys = ("adam_steps", "adam_lr", "lbfgs_steps", "weight_penalty", "penalty_layers",
                "mse_d_weight", "mse_y_weight", "correction_scale", "truncate_every",
                "ahead_weight", "log_output_weight", "log_output_floor", "late_output_weight",
                "late_start", "grad_clip", "seed")
        return TrainingSettings(
            **{k: self[f"training.{k}"] for k in keys},
            ahead_steps=int(round(self["training.ahead_horizon"] / self["simulation.dt"])))

    def gain_network_spec(self) -> Dict[str, Any]:
        """Keyword arguments of :class:`GainNetwork` (beyond n, m, p)."""
        return {"features": list(self["gain_network.features"]),
                "hidden_width": self["gain_network.hidden_width"],
                "hidden_layers": self["gain_network.hidden_layers"],
                "output_activation": self["gain_network.output_activation"],
                "output_scale": self["gain_network.output_scale"],
                "output_init": self["gain_network.output_init"],
                "structure": self["gain_network.structure"],
                "theta_init": self["gain_network.theta_init"],
                "chain": (high_gain_chain(self.plant)
                          if self["gain_network.structure"] == "high_gain" else [])}

    def model_output_path(self) -> Path:
        """Where the trainer writes its model: ``training.output``, else the file name of
        ``observer.model`` (or ``<plant>_<output>.pt``) in the working directory.

        Never under ``models/``: a trainer run in a checkout replaced a shipped model. The
        shipped ones are written only where the user names them (``--output models/...``).
        """
        if self["training.output"]:
            return Path(self["training.output"])
        if self["observer.model"]:  # the file name the observer of this configuration loads
            return Path(Path(self["observer.model"]).name)
        plant = self.plant
        default = f"{plant.name}{'_' + plant.output_variant if plant.output_variant else ''}.pt"
        return Path(default.replace("+", "_plus_"))


def load_config(path: Optional[os.PathLike], node_name: str = "",
                overrides: Optional[Mapping[str, Any]] = None,
                extra_specs: Sequence[ParamSpec] = ()) -> Config:
    """Read and validate a parameter file (or defaults only, when ``path`` is None)."""
    values = read_parameter_file(path, node_name) if path else {}
    values.update(overrides or {})
    return Config(values, extra_specs, source=str(path) if path else "defaults")


def parse_override(text: str) -> Tuple[str, Any]:
    """``name=value`` from the command line, the value read as YAML (``k0=2.5``, ``x0=[1,2]``)."""
    name, sep, raw = text.partition("=")
    if not sep or not name:
        raise ConfigError(f"override '{text}' must look like name=value (e.g. observer.k0=2.5)")
    return name.strip(), yaml.safe_load(raw)


# ---- installed files -------------------------------------------------------------------
def share_directories() -> List[Path]:
    """Where this package's config/ and models/ may be: ament index, prefix, source tree."""
    dirs: List[Path] = []
    try:
        from ament_index_python.packages import get_package_share_directory
        dirs.append(Path(get_package_share_directory(PACKAGE)))
    except Exception:  # noqa: BLE001 - not on AMENT_PREFIX_PATH (pip install, source tree)
        pass
    dirs.append(Path(sys.prefix) / "share" / PACKAGE)
    dirs.append(Path(__file__).resolve().parent.parent)  # a source checkout
    return [d for d in dirs if d.is_dir()]


def resolve_share_file(name: str, subdir: str) -> Path:
    """A path as given if it exists, else ``<share>/<subdir>/<name>``; ConfigError if neither."""
    candidate = Path(name).expanduser()
    if candidate.is_file():
        return candidate
    tried = [candidate]
    if not candidate.is_absolute():
        for share in share_directories():
            p = share / subdir / name
            tried.append(p)
            if p.is_file():
                return p
    raise ConfigError(f"cannot find '{name}'; looked at " + ", ".join(str(p) for p in tried))
