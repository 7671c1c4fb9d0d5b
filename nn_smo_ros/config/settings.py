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

"""Validated parameter values, and the builders of the core's settings from them."""
from __future__ import annotations

import difflib
from dataclasses import fields
from pathlib import Path
from typing import TYPE_CHECKING, Any, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple

from .groups import GROUP_PARAMETERS, PLANT_PARAM_PREFIX, SPECS, TRUTH_PARAM_PREFIX
from .groups.bag import BagParameters
from .groups.evaluation import EvaluationParameters
from .groups.fleet import FleetParameters
from .groups.gain_network import GainNetworkParameters
from .groups.input_signal import InputParameters
from .groups.observer import ObserverParameters
from .groups.player import PlayerParameters
from .groups.qos import QosParameters
from .groups.recorder import RecorderParameters
from .groups.simulation import SimulationParameters
from .groups.simulator import SimulatorParameters
from .groups.training import TrainingParameters
from .schema import ConfigError, ParamSpec

if TYPE_CHECKING:  # the core (and torch) load only when a builder below runs
    from ..core.baselines import FilterSettings
    from ..core.observer import ObserverSettings
    from ..core.signals import InputSignal
    from ..core.systems import Plant
    from ..core.training import TrainingSettings


def _suggest(name: str, known: Iterable[str]) -> str:
    close = difflib.get_close_matches(name, list(known), n=3)
    return f" (did you mean {', '.join(close)}?)" if close else ""


class Config:
    """
    Validated parameter values, with builders for the core's settings objects.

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
        self._groups: Dict[str, Any] = {}  # the typed views, built once (values never change)
        self.specs = {**SPECS, **{s.name: s for s in extra_specs}}
        self.values: Dict[str, Any] = {k: s.default for k, s in self.specs.items()}
        plant_params: Dict[str, float] = {}
        truth_params: Dict[str, float] = {}
        unknown = []
        for key, value in values.items():
            if key.startswith(PLANT_PARAM_PREFIX):
                plant_params[key[len(PLANT_PARAM_PREFIX):]] = value
            elif key.startswith(TRUTH_PARAM_PREFIX):
                truth_params[key[len(TRUTH_PARAM_PREFIX):]] = value
            elif key in self.specs:
                self.values[key] = self.specs[key].check(value)
            elif key in ("use_sim_time",) or key.startswith("qos_overrides."):
                continue  # ROS's own parameters
            else:
                unknown.append(key)
        if unknown:
            raise ConfigError(f"{source}: unknown parameter(s) " + "; ".join(
                f"'{k}'{_suggest(k, self.specs)}" for k in unknown))
        for prefix, given in ((PLANT_PARAM_PREFIX, plant_params),
                              (TRUTH_PARAM_PREFIX, truth_params)):
            for key, value in given.items():
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise ConfigError(f"{source}: plant parameter '{prefix}{key}' = {value!r}: "
                                      "expected a number")
        self.plant_params = {k: float(v) for k, v in plant_params.items()}
        #: The simulated plant's coefficients where they differ from the model's
        #: (``simulation.plant_params.<name>``): a model mismatch is a configuration.
        self.truth_params = {k: float(v) for k, v in truth_params.items()}
        self._plant: Optional[Plant] = None
        self._truth_plant: Optional[Plant] = None
        self._cross_check()

    def declares(self, name: str) -> bool:
        """Return True if parameter ``name`` is part of this configuration (see ``declared``)."""
        return self.declared is None or name in self.declared or name not in SPECS

    def _cross_check(self) -> None:
        """Run the checks that span parameters, for those this configuration declares."""
        source = self.source
        if not self.declares("plant.name"):
            return
        from ..core.saturation import EstimateBounds
        self.plant  # build (and so validate) the plant now
        if self.truth_params:
            self.truth_plant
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
        if self.declares("training.horizon") and self.training.late_output_weight > 0 and \
                self.training.late_start >= self.training.horizon:
            raise ConfigError(f"{source}: training.late_start = {self.training.late_start} s "
                              f"must be below training.horizon = {self.training.horizon} s "
                              "(MSE_late would have no sample)")
        if self.declares("gain_network.structure") and \
                self.gain_network.structure == "high_gain" and self.plant.m != 1:
            raise ConfigError(f"{source}: gain_network.structure 'high_gain' needs a plant with "
                              f"one output; '{self.plant.name}' has m = {self.plant.m} "
                              f"{self.plant.output_names}")

    def __getitem__(self, name: str) -> Any:
        if not self.declares(name):
            raise ConfigError(f"{self.source}: '{name}' is not a parameter of this node (it "
                              "declares nn_smo_ros.config.NODE_PARAMETERS): a bug, please "
                              "report it")
        return self.values[name]

    def _group(self, group: str) -> Any:
        """Return the typed view of one group (:data:`.groups.GROUP_PARAMETERS`), built once."""
        view = self._groups.get(group)
        if view is None:
            names = [(f.name, f"{group}.{f.name}") for f in fields(GROUP_PARAMETERS[group])]
            undeclared = [name for _, name in names if not self.declares(name)]
            if undeclared:
                raise ConfigError(f"{self.source}: this node does not declare "
                                  f"{', '.join(undeclared)} of the '{group}' group (it declares "
                                  "nn_smo_ros.config.NODE_PARAMETERS): a bug, please report it")
            view = self._groups[group] = GROUP_PARAMETERS[group](**{
                key: tuple(self.values[name]) if isinstance(self.values[name], list)
                else self.values[name] for key, name in names})
        return view

    # ---- the groups, typed (plant.* is read through :attr:`plant`, the model it builds) --
    @property
    def dt(self) -> float:
        """Return the sample period ``simulation.dt`` (s), which observer nodes declare alone."""
        return self["simulation.dt"]

    @property
    def simulation(self) -> SimulationParameters:
        """Return the ``simulation.*`` values."""
        return self._group("simulation")

    @property
    def input(self) -> InputParameters:
        """Return the ``input.*`` values (the input signal; :meth:`input_signal` builds it)."""
        return self._group("input")

    @property
    def observer(self) -> ObserverParameters:
        """Return the ``observer.*`` values."""
        return self._group("observer")

    @property
    def fleet(self) -> FleetParameters:
        """Return the ``fleet.*`` values."""
        return self._group("fleet")

    @property
    def qos(self) -> QosParameters:
        """Return the ``qos.*`` values."""
        return self._group("qos")

    @property
    def simulator(self) -> SimulatorParameters:
        """Return the ``simulator.*`` values (plant_simulator_node's)."""
        return self._group("simulator")

    @property
    def gain_network(self) -> GainNetworkParameters:
        """Return the ``gain_network.*`` values."""
        return self._group("gain_network")

    @property
    def training(self) -> TrainingParameters:
        """Return the ``training.*`` values."""
        return self._group("training")

    @property
    def bag(self) -> BagParameters:
        """Return the ``bag.*`` values."""
        return self._group("bag")

    @property
    def recorder(self) -> RecorderParameters:
        """Return the ``recorder.*`` values (bag_recorder's)."""
        return self._group("recorder")

    @property
    def player(self) -> PlayerParameters:
        """Return the ``player.*`` values (bag_player's)."""
        return self._group("player")

    @property
    def evaluation(self) -> EvaluationParameters:
        """Return the ``evaluation.*`` values."""
        return self._group("evaluation")

    def with_overrides(self, overrides: Mapping[str, Any]) -> "Config":
        """Return a copy with some values replaced (validated again)."""
        merged = {**self.values,
                  **{PLANT_PARAM_PREFIX + k: v for k, v in self.plant_params.items()},
                  **{TRUTH_PARAM_PREFIX + k: v for k, v in self.truth_params.items()},
                  **overrides}
        extra = [s for k, s in self.specs.items() if k not in SPECS]
        return Config(merged, extra, self.source, self.declared)

    # ---- builders --------------------------------------------------------------------
    @property
    def plant(self) -> Plant:
        """Return the configured plant, built once."""
        from ..core.systems import make_plant
        if self._plant is None:
            try:
                self._plant = make_plant(self["plant.name"], self["plant.output"],
                                         self.plant_params)
            except ValueError as err:
                raise ConfigError(f"{self.source}: {err}") from err
        return self._plant

    @property
    def truth_plant(self) -> Plant:
        """
        Return the simulated plant: the model's, with ``simulation.plant_params`` applied.

        It is :attr:`plant` itself where no coefficient differs. The simulator node and every
        tool that simulates measurements integrate this one; observers, baselines and
        training keep :attr:`plant` (the model), so a model mismatch is configured, not coded.
        """
        from ..core.systems import make_plant
        if not self.truth_params:
            return self.plant
        if self._truth_plant is None:
            try:
                self._truth_plant = make_plant(self["plant.name"], self["plant.output"],
                                               {**self.plant_params, **self.truth_params})
            except ValueError as err:
                raise ConfigError(f"{self.source}: simulation.plant_params: {err}") from err
        return self._truth_plant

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
        """Return the initial plant state."""
        return self._vector("simulation.x0", self.plant.x0)

    @property
    def xhat0(self) -> List[float]:
        """Return the initial observer state."""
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
        """Return the configured input signal for the plant's p inputs."""
        from ..core.signals import InputSignal
        try:
            return InputSignal(kind=self.input.kind, p=self.plant.p, value=self.input.value,
                               u_max=self.input.u_max, u_min=self.input.u_min,
                               frequency=self.input.frequency,
                               amplitude=self.input.amplitude, offset=self.input.offset)
        except ValueError as err:
            raise ConfigError(f"{self.source}: {err}") from err

    def estimate_box(self) -> Tuple[List[float], List[float]]:
        """
        Return the saturation box of the estimate, ``(lower, upper)``.

        n values each (state units; both [] = no box): ``observer.estimate_lower/upper`` when
        set, else the plant's ``state_range``, unless ``observer.estimate_saturation`` is false.
        """
        lower, upper = list(self.observer.estimate_lower), list(self.observer.estimate_upper)
        if not self.observer.estimate_saturation:
            if lower or upper:
                raise ConfigError(f"{self.source}: observer.estimate_saturation is false but "
                                  "observer.estimate_lower/upper are set: set one or the other")
            return [], []
        if not lower and not upper and self.plant.state_range is not None:
            return list(self.plant.state_range[0]), list(self.plant.state_range[1])
        return lower, upper

    def online_policies(self) -> Dict[str, Any]:
        """
        Return the keyword arguments of the on-line observers' gap and reset policies.

        For :class:`~nn_smo_ros.core.online.OnlineObserver` and
        :class:`~nn_smo_ros.core.fleet.FleetObserver`: ``max_gap``, ``gap_policy``,
        ``backward_reset`` and ``fast_path``.
        """
        observer = self.observer
        return {"max_gap": observer.max_gap, "gap_policy": observer.gap_policy,
                "backward_reset": observer.backward_reset, "fast_path": observer.fast_path}

    def stamp_gate(self, dt: float):
        """
        Return the :class:`~nn_smo_ros.core.online.StampGate` of ``observer.time_jump*``.

        A jump shorter than five model steps ``dt`` (s) is never an outlier.
        """
        from ..core.online import StampGate
        return StampGate(max(self.observer.time_jump, 5 * dt), self.observer.backward_reset,
                         self.observer.time_jump_confirm)

    def observer_settings(self, dt: Optional[float] = None,
                          mode: Optional[str] = None) -> ObserverSettings:
        """
        Return the settings of an :class:`Observer` (gain network, constant gain, SMC).

        ``dt`` defaults to ``simulation.dt``, ``mode`` to ``observer.mode``. A filter mode
        (``riccati``) has :meth:`filter_settings` instead: it is refused here unless
        ``mode`` names the observer to build on this configuration (a baseline, say).
        """
        from ..core.choices import FILTER_MODES, MODES
        from ..core.observer import ObserverSettings
        mode = mode or self.observer.mode
        if mode in FILTER_MODES:
            raise ConfigError(f"{self.source}: observer.mode '{mode}' runs a learned Riccati "
                              "gain from its model file (nn_smo_train with training.design "
                              "riccati writes one); a gain-network model file needs "
                              f"observer.mode one of {sorted(MODES)}")
        try:
            return ObserverSettings(
                dt=float(dt if dt is not None else self.dt),
                k0=self.observer.k0, alpha=self.observer.alpha,
                boundary_layer=self.observer.boundary_layer,
                integrator=self.observer.integrator, mode=mode,
                constant_gain=list(self.observer.constant_gain),
                divergence_bound=self.observer.divergence_bound,
                estimate_lower=self.estimate_box()[0], estimate_upper=self.estimate_box()[1])
        except ValueError as err:
            raise ConfigError(f"{self.source}: {err}") from err

    def smc_settings_at_run_time(self) -> ObserverSettings:
        """
        Return :meth:`observer_settings` for the SMC term's constants changed at run time.

        Refused (:class:`ConfigError`) in a filter mode (``observer.mode: riccati``), where
        they are the model file's, learned with Q, R and P0.
        """
        from ..core.choices import FILTER_MODES
        if self.observer.mode in FILTER_MODES:
            raise ConfigError(f"in observer.mode '{self.observer.mode}' the SMC term's "
                              "constants are the model file's (learned with Q, R and P0); "
                              "retrain to change them")
        return self.observer_settings()

    def filter_settings(self, dt: Optional[float] = None) -> FilterSettings:
        """
        Return the settings of a filter mode (``observer.mode: riccati``), dt as observer_settings.

        Its dt, integrator, divergence bound and saturation box are the observer's; Q, R
        and P0 are the model file's.
        """
        from ..core.baselines import FilterSettings
        lower, upper = self.estimate_box()
        return FilterSettings(dt=float(dt if dt is not None else self.dt),
                              integrator=self.observer.integrator,
                              divergence_bound=self.observer.divergence_bound,
                              estimate_lower=lower, estimate_upper=upper)

    def training_settings(self) -> TrainingSettings:
        """Optimiser and loss settings."""
        from ..core.training import TrainingSettings
        keys = ("adam_steps", "adam_lr", "lbfgs_steps", "weight_penalty", "penalty_layers",
                "mse_d_weight", "mse_y_weight", "correction_scale", "truncate_every",
                "ahead_weight", "log_output_weight", "log_output_floor", "late_output_weight",
                "late_start", "grad_clip", "seed")
        return TrainingSettings(
            **{k: getattr(self.training, k) for k in keys},
            ahead_steps=int(round(self.training.ahead_horizon / self.dt)))

    def gain_network_spec(self) -> Dict[str, Any]:
        """Keyword arguments of :class:`GainNetwork` (beyond n, m, p)."""
        from ..core.baselines import high_gain_chain
        return {"features": list(self.gain_network.features),
                "hidden_width": self.gain_network.hidden_width,
                "hidden_layers": self.gain_network.hidden_layers,
                "output_activation": self.gain_network.output_activation,
                "output_scale": self.gain_network.output_scale,
                "output_init": self.gain_network.output_init,
                "structure": self.gain_network.structure,
                "theta_init": self.gain_network.theta_init,
                "chain": (high_gain_chain(self.plant)
                          if self.gain_network.structure == "high_gain" else [])}

    def model_output_path(self) -> Path:
        """
        Return the path the trainer writes its model to.

        ``training.output``, else the file name of ``observer.model`` (or ``<plant>_<output>.pt``)
        in the working directory.

        Never under ``models/``: a trainer run in a checkout replaced a shipped model. The
        shipped ones are written only where the user names them (``--output models/...``).
        """
        if self.training.output:
            return Path(self.training.output)
        if self.observer.model:  # the file name the observer of this configuration loads
            return Path(Path(self.observer.model).name)
        plant = self.plant
        default = f"{plant.name}{'_' + plant.output_variant if plant.output_variant else ''}.pt"
        return Path(default.replace("+", "_plus_"))
