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
From a configuration to data, a trained model and its evaluation (no ROS involved).

The command-line tools, the demo and the tests go through these functions, so that a
simulated experiment is set up the same way everywhere.
"""
from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np
import torch

from .config import Config, ConfigError, resolve_share_file
from .core.gain_network import GainNetwork
from .core.metrics import Headline, estimation_metrics
from .core.choices import FILTER_MODES, MODES, RICCATI_MODE
from .core.model_file import (FORMAT, RICCATI_FORMAT, ModelFileError, ModelFileWatch,
                              build_metadata, build_riccati_metadata, check_model,
                              load_model_file, riccati_gain_from_model, save_model,
                              trained_settings)
from .core.observer import Observer
from .core.riccati import RiccatiGain, riccati_observer
from .core.riccati_training import (SmcStart, ahead_steps, objective, state_free_start,
                                    train_riccati)
from .core.recorded import (RecordedRun, RecordingError, Resampling, UniformPiece, segments,
                            to_uniform_grid)
from .core.simulation import Trajectories, sample_box, simulate
from .core.training import TrainingData, TrainingResult, train_gain_network

DTYPE = torch.float64


def _load_checked(cfg: Config, dt: float, integrator: str, mode: str,
                  warn: Optional[Callable[[str], None]]) -> Tuple[Any, Path]:
    """Load ``observer.model`` for ``mode`` and check it against the plant: (LoadedModel, path)."""
    name = cfg.observer.model
    if not name:
        raise ModelFileError(f"observer mode '{mode}' needs observer.model "
                             "(a model file path or a name under share/nn_smo_ros/models)")
    try:
        path = resolve_share_file(name, "models")
    except ConfigError as err:
        raise ModelFileError(f"model file not found: {err}") from None
    loaded = load_model_file(path, cfg.observer.model_sha256)
    expected = RICCATI_FORMAT if mode in FILTER_MODES else FORMAT
    if loaded.metadata["format"] != expected:
        holds, wants = (("a learned Riccati gain", f"observer.mode: {RICCATI_MODE}")
                        if expected == FORMAT else
                        ("a gain network", "observer.mode: nn or nn_smc"))
        raise ModelFileError(f"model file '{path}' holds {holds}, which observer mode "
                             f"'{mode}' cannot run; run it with {wants}")
    accepted = check_model(loaded.metadata, cfg.plant, dt, integrator,
                           source=f"model file '{path}'",
                           accept_params=cfg.observer.accept_model_params)
    if accepted and warn is not None:
        warn(f"model file '{path}' was trained for other plant coefficients, used anyway "
             f"(observer.accept_model_params): {'; '.join(accepted)}")
    return loaded, path


def load_configured_model(cfg: Config, settings,
                          warn: Optional[Callable[[str], None]] = None
                          ) -> Tuple[Optional[torch.nn.Module], Optional[ModelFileWatch], str]:
    """
    Load the gain network the observer's mode needs, with a watch on its file and its id.

    The file is ``observer.model``, from that path only (or the package's
    ``share/nn_smo_ros/models``), its SHA-256 checked against ``observer.model_sha256`` when
    set and its metadata against the configured plant, before anything is used; ``settings``
    are the observer's. Returns ``(module, ModelFileWatch, 'name sha256:<12 hex>')``, or
    ``(None, None, 'none')`` for a mode without a gain network. A model trained for other
    plant coefficients is refused unless ``observer.accept_model_params``; then ``warn``
    is told which differ.

    Raises ModelFileError naming the file and what is wrong.
    """
    if not MODES[settings.mode][0]:
        return None, None, "none"
    loaded, path = _load_checked(cfg, settings.dt, settings.integrator, settings.mode, warn)
    return (loaded.module, ModelFileWatch(path, loaded.sha256),
            f"{path.name} sha256:{loaded.sha256[:12]}")


@dataclass
class ConfiguredObserver:
    """The observer a configuration names (:func:`configured_observer`)."""

    observer: Any  # an Observer, or a Riccati observer (either recursion) in mode riccati
    settings: Any  # its ObserverSettings or FilterSettings
    model_watch: Optional[ModelFileWatch]
    model_id: str  # 'name sha256:<12 hex>', or 'none'
    description: str  # its gains, for a log line

    def summary(self, mode: str, backend: str) -> str:
        """Return the node's start-up line: plant, mode, gains, model file, step, box."""
        settings, bounds = self.settings, self.observer.bounds
        return (f"observing {self.observer.plant!r} in mode '{mode}' ({self.description}, "
                f"dt = {settings.dt} s, {settings.integrator}), model "
                f"{self.model_watch.path if self.model_watch else 'none'}, {backend} step"
                + (f"; estimate saturated to {list(bounds.lower)} .. {list(bounds.upper)}"
                   if bounds.active else ""))


def configured_observer(cfg: Config, warn: Optional[Callable[[str], None]] = None
                        ) -> ConfiguredObserver:
    """
    Build the observer of ``observer.mode`` with its model file (:func:`load_configured_model`).

    In mode ``riccati`` that is the learned Riccati observer of its model file
    (:mod:`.core.riccati`): Q, R, P0, the SMC term and the calibrated coefficients are the
    file's, and the observer's dt, integrator, divergence bound and box the configuration's.
    """
    mode = cfg.observer.mode
    if mode in FILTER_MODES:
        settings = cfg.filter_settings()
        loaded, path = _load_checked(cfg, settings.dt, settings.integrator, mode, warn)
        gain = riccati_gain_from_model(loaded.module, loaded.metadata)
        values = gain.values()
        smc = (f"SMC K0 = {values['k0']:.4g}, phi = {values['boundary_layer']:.4g}"
               if values["smc"] else "no SMC term")
        coefficients = values.get("coefficients", {})
        return ConfiguredObserver(
            riccati_observer(cfg.plant, settings, gain), settings,
            ModelFileWatch(path, loaded.sha256), f"{path.name} sha256:{loaded.sha256[:12]}",
            f"learned Riccati gain, {smc}, {gain.recursion} recursion, model coefficients "
            + (", ".join(f"{k} = {v:.4g}" for k, v in coefficients.items()) or "as configured"))
    settings = cfg.observer_settings()
    module, watch, model_id = load_configured_model(cfg, settings, warn)
    return ConfiguredObserver(Observer(cfg.plant, settings, module), settings, watch, model_id,
                              f"K0 = {settings.k0}, alpha = {settings.alpha}")


def initial_conditions(cfg: Config, count: int, seed: int, include_default: bool
                       ) -> Tuple[torch.Tensor, torch.Tensor]:
    """
    Plant and observer initial states ``(count, n)`` each, from the configured boxes.

    With ``include_default`` the first pair is the configured ``simulation.x0`` /
    ``observer.xhat0`` (the paper's training condition by default).
    """
    x0 = sample_box(*cfg.ic_box("x0"), count, cfg.training.sampling, seed, DTYPE)
    if include_default and count > 0:
        x0[0] = torch.tensor(cfg.x0, dtype=DTYPE)
    return x0, observer_initial_states(cfg, count, seed, include_default)


def observer_initial_states(cfg: Config, count: int, seed: int, include_default: bool
                            ) -> torch.Tensor:
    """
    Draw observer initial states ``(count, n)`` from the ``xhat0`` box.

    With ``include_default`` the first one is the configured ``observer.xhat0``.
    """
    xhat0 = sample_box(*cfg.ic_box("xhat0"), count, cfg.training.sampling, seed + 7919, DTYPE)
    if include_default and count > 0:
        xhat0[0] = torch.tensor(cfg.xhat0, dtype=DTYPE)
    return xhat0


def simulate_measurements(cfg: Config, x0: torch.Tensor, horizon: float,
                          seed: int) -> Trajectories:
    """
    Simulate the configured plant, input and noise from each row of ``x0``.

    The plant is :attr:`Config.truth_plant`: the model's, with ``simulation.plant_params``.
    """
    dt = cfg.dt
    steps = max(1, int(round(horizon / dt)))
    return simulate(cfg.truth_plant, x0, cfg.input_signal(), dt, steps,
                    cfg.simulation.integrator, cfg.simulation.process_noise_std,
                    cfg.simulation.measurement_noise_std, seed, cfg.simulation.substeps)


def simulated_training_data(cfg: Config) -> Tuple[TrainingData, Optional[TrainingData]]:
    """Training and validation data from simulation: ``t, u, y`` and ``xhat0`` only."""
    n_train = cfg.training.trajectories
    n_val = cfg.training.validation_trajectories
    seed = cfg.training.seed
    x0, xhat0 = initial_conditions(cfg, n_train + n_val, seed, cfg.training.include_default_ic)
    traj = simulate_measurements(cfg, x0, cfg.training.horizon, seed)
    train = TrainingData(traj.t, traj.u, traj.y[:n_train], xhat0[:n_train])
    val = TrainingData(traj.t, traj.u, traj.y[n_train:], xhat0[n_train:]) if n_val else None
    return train, val


@dataclass
class RecordedData:
    """Training data cut from recordings, with what was done to get them."""

    train: TrainingData
    validation: Optional[TrainingData]
    pieces: List[UniformPiece]
    resampling: List[Resampling]  # one report per recording
    segment_steps: int

    @property
    def resampled(self) -> bool:
        return any(r.resampled for r in self.resampling)

    def describe(self) -> str:
        n_val = 0 if self.validation is None else int(self.validation.y.shape[0])
        dt = self.resampling[0].dt
        lines = [r.describe() for r in self.resampling]
        lines.append(f"{int(self.train.y.shape[0])} training and {n_val} validation segment(s) "
                     f"of {self.segment_steps} samples ({(self.segment_steps - 1) * dt:g} s)")
        return "\n  ".join(lines)


def _stack(segs: List[UniformPiece], xhat0: torch.Tensor, dt: float) -> TrainingData:
    steps = segs[0].t.shape[0]
    t = torch.arange(steps, dtype=DTYPE) * dt  # the observer starts its clock at 0
    u = torch.as_tensor(np.stack([s.u for s in segs]), dtype=DTYPE)
    y = torch.as_tensor(np.stack([s.y for s in segs]), dtype=DTYPE)
    return TrainingData(t, u, y, xhat0)


def recorded_training_data(cfg: Config, runs: Sequence[RecordedRun]) -> RecordedData:
    """
    Training and validation segments from recorded runs (bags, logs), true state unused.

    Each run's samples go on the ``simulation.dt`` grid on their own (see
    :func:`core.recorded.to_uniform_grid`) and are cut into segments of
    ``training.horizon`` seconds (shorter if no stretch is that long); the last
    ``bag.validation_fraction`` of the segments validate. Each segment gets an observer
    initial state from the ``xhat0`` box (seeded).
    """
    dt = cfg.dt
    pieces: List[UniformPiece] = []
    reports: List[Resampling] = []
    for run in runs:
        try:
            run_pieces, report = to_uniform_grid(run.t_y, run.y, run.t_u, run.u, dt, run.t_x,
                                                 run.x, cfg.bag.max_gap_steps)
        except RecordingError as err:
            raise ConfigError(f"recording: {err}") from err
        pieces += run_pieces
        reports.append(report)
    if not pieces:
        raise ConfigError("no recording given")
    longest = max(p.t.shape[0] for p in pieces)
    steps = min(max(2, int(round(cfg.training.horizon / dt)) + 1), longest)
    segs = segments(pieces, steps)
    n_val = int(round(len(segs) * cfg.bag.validation_fraction)) if len(segs) > 1 else 0
    n_train = len(segs) - n_val
    xhat0 = observer_initial_states(cfg, len(segs), cfg.training.seed,
                                    cfg.training.include_default_ic)
    train = _stack(segs[:n_train], xhat0[:n_train], dt)
    val = _stack(segs[n_train:], xhat0[n_train:], dt) if n_val else None
    return RecordedData(train, val, pieces, reports, steps)


def new_gain_network(cfg: Config, data: TrainingData) -> GainNetwork:
    """Build a freshly initialised gain network with its normalisation fitted on ``data``."""
    plant = cfg.plant
    torch.manual_seed(cfg.training.seed)
    net = GainNetwork(plant.n, plant.m, plant.p, **cfg.gain_network_spec()).to(DTYPE)
    net.fit_normalisation(data.t, data.u, data.y, *cfg.ic_box("xhat0"))
    return net


@dataclass
class TrainedModel:
    """A trained gain (network or Riccati), its training record and its file's metadata."""

    gain_network: torch.nn.Module  # a GainNetwork, or a RiccatiGain (training.design)
    result: TrainingResult
    metadata: Dict[str, Any]


def run_as_trained(cfg: Config, metadata: Optional[Dict[str, Any]]) -> Config:
    """
    Return ``cfg`` able to run the model ``metadata`` describes.

    A gain network under a filter-mode configuration (``observer.mode: riccati``: one
    trained with ``training.design: gain_network``, or a file of ``models/gain_network``)
    runs as it was trained: its mode, SMC gains and integrator
    (:func:`.core.model_file.trained_settings`). Anything else is returned as configured.
    """
    if (metadata is not None and metadata.get("format") == FORMAT
            and cfg.observer.mode in FILTER_MODES):
        return cfg.with_overrides({k: v for k, v in trained_settings(metadata).items()
                                   if k.startswith("observer.")})
    return cfg


def observer_for(cfg: Config, gain: Optional[torch.nn.Module]):
    """
    Return the observer that runs ``gain`` on the configured plant (for evaluations).

    A :class:`RiccatiGain` gets the learned Riccati observer (:meth:`Config.filter_settings`);
    anything else the configured :class:`Observer`.
    """
    if isinstance(gain, RiccatiGain):
        return riccati_observer(cfg.plant, cfg.filter_settings(), gain)
    return Observer(cfg.plant, cfg.observer_settings(), gain)


def _data_summary(cfg: Config, data: TrainingData, data_source: Optional[Dict[str, Any]]
                  ) -> Dict[str, Any]:
    return {"trajectories": int(data.y.shape[0]),
            "horizon_s": float(data.t[-1] - data.t[0]),
            "data_source": data_source or {"kind": "simulation", "seed": cfg.training.seed},
            "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}


def train_riccati_gain(cfg: Config, data: TrainingData, validation: Optional[TrainingData],
                       progress: bool = True, data_source: Optional[Dict[str, Any]] = None
                       ) -> TrainedModel:
    """
    Train the learned Riccati gain (``training.design: riccati``) on measurements alone.

    :func:`.core.riccati_training.train_riccati`: calibrate the coefficients (unless
    ``training.calibrate`` is false), tune on the calibrated model, guard, each stage from
    the filter tuned state-free on that model; ``training.riccati_seeds`` starts for each
    design with the SMC term (one for the calibration, and for the datasheet model's
    likelihood filter), the SMC term starting at ``observer.k0``,
    ``observer.boundary_layer`` and ``observer.alpha``; the objective's horizon is a tenth
    of ``evaluation.transient``. Where the measurements are noisy (or
    ``training.calibration_objective`` says so) the calibration fits the innovations'
    likelihood and the guard weighs it too; the model file's metadata record which
    (``guard``). ``training.riccati_recursion`` carries the gain's covariance through
    the Jacobian (from the EKF's tuning) or sigma points (from the UKF's), and
    ``training.calibration_recursion`` the calibration's.
    """
    if validation is None or validation.y.shape[0] == 0:
        raise ConfigError(f"{cfg.source}: training.design riccati keeps what the validation "
                          "measurements support, and there are none: set "
                          "training.validation_trajectories > 0 (or bag.validation_fraction "
                          "> 0 with --bag)")
    plant, settings = cfg.plant, cfg.filter_settings()
    dt, transient = settings.dt, cfg.evaluation.transient
    span = float(data.t[-1] - data.t[0])
    calibrate = plant.calibratable_params() if cfg.training.calibrate else {}
    log: Callable[[str], None] = (lambda line: print(line, file=sys.stderr, flush=True)) \
        if progress else (lambda line: None)
    start = time.perf_counter()
    trained = train_riccati(
        plant, settings, data, validation,
        lambda model, through: state_free_start(model, settings, data,
                                                ahead_steps(dt, transient), recursion=through),
        lambda seed: objective(dt, transient, span, seed),
        SmcStart(cfg.observer.k0, cfg.observer.boundary_layer, cfg.observer.alpha),
        calibrate, cfg.training.riccati_seeds, log,
        calibration_objective=cfg.training.calibration_objective,
        recursion=cfg.training.riccati_recursion,
        calibration_recursion=cfg.training.calibration_recursion)
    wall = time.perf_counter() - start
    kept = trained.tuned if trained.kept == "tuned" else trained.nominal
    if not math.isfinite(kept.val_loss):  # nothing worth a file: refused before writing
        raise ConfigError(
            f"{cfg.source}: every learned Riccati design diverged on the validation data "
            f"(validation objective {kept.val_loss}); nothing was written. Start the SMC "
            f"term lower (observer.k0 = {cfg.observer.k0}, observer.boundary_layer = "
            f"{cfg.observer.boundary_layer}) or check the data")
    history = kept.history
    losses = [h["loss"] for h in history if "loss" in h] or [kept.val_loss]
    result = TrainingResult(trained.gain, min(losses), losses[-1], wall, history)
    metadata = build_riccati_metadata(
        plant, trained.gain, dt, settings.integrator,
        training={"design": "riccati", **trained.record(), "val_loss": kept.val_loss,
                  "best_loss": result.best_loss, "wall_time_s": wall,
                  **_data_summary(cfg, data, data_source)})
    return TrainedModel(trained.gain, result, metadata)


def train(cfg: Config, data: Optional[TrainingData] = None,
          validation: Optional[TrainingData] = None, progress: bool = True,
          data_source: Optional[Dict[str, Any]] = None) -> TrainedModel:
    """Train the gain for ``cfg`` (``training.design``; on simulated data unless ``data``)."""
    if data is None:
        data, validation = simulated_training_data(cfg)
    if cfg.training.design == "riccati":
        return train_riccati_gain(cfg, data, validation, progress, data_source)
    net = new_gain_network(cfg, data)
    # Training always concerns the network: in another mode (riccati, say), nn_smc's.
    settings = cfg.observer_settings(
        mode=cfg.observer.mode if cfg.observer.mode in ("nn_smc", "nn") else "nn_smc")
    observer = Observer(cfg.plant, settings, net)
    result = train_gain_network(observer, data, cfg.training_settings(), validation, progress)
    metadata = build_metadata(
        cfg.plant, net, settings.dt, settings.integrator,
        observer={"mode": settings.mode, "k0": settings.k0, "alpha": settings.alpha,
                  "boundary_layer": settings.boundary_layer},
        training={**cfg.training_settings().to_dict(),
                  "best_loss": result.best_loss, "final_loss": result.final_loss,
                  "wall_time_s": result.wall_time_s, **_data_summary(cfg, data, data_source)})
    return TrainedModel(net, result, metadata)


def save_trained(model: TrainedModel, path: Path) -> Path:
    """Write the model file (atomically: an existing file survives a failure)."""
    return save_model(model.gain_network, model.metadata, path)


@dataclass
class Evaluation:
    """Held-out evaluation: the trajectories, the estimates and their metrics."""

    trajectories: Trajectories
    xhat: np.ndarray
    metrics: Dict[str, Any]
    wall_time_s: float


def evaluate(cfg: Config, gain_network: Optional[torch.nn.Module], metadata: Optional[Dict] = None,
             count: Optional[int] = None, horizon: Optional[float] = None,
             seed: Optional[int] = None, x0: Optional[torch.Tensor] = None,
             xhat0: Optional[torch.Tensor] = None) -> Evaluation:
    """
    Run the observer on held-out initial conditions and compute the metrics.

    ICs are drawn from the training boxes with ``evaluation.seed`` (so they differ from
    the training ones), the first pair being the configured default condition, unless
    ``x0``/``xhat0`` are given. A model's metadata is checked against the plant first.
    """
    if metadata is not None:
        cfg = run_as_trained(cfg, metadata)
        check_model(metadata, cfg.plant, cfg.dt, cfg.observer.integrator,
                    accept_params=cfg.observer.accept_model_params)
        if metadata["format"] == RICCATI_FORMAT and not isinstance(gain_network, RiccatiGain):
            gain_network = riccati_gain_from_model(gain_network, metadata)  # its constants
    count = count or cfg.evaluation.trajectories
    seed = cfg.evaluation.seed if seed is None else seed
    if x0 is None or xhat0 is None:
        x0, xhat0 = initial_conditions(cfg, count, seed, include_default=True)
    traj = simulate_measurements(cfg, x0, horizon or cfg.evaluation.horizon, seed)
    observer = observer_for(cfg, gain_network)
    start = time.perf_counter()
    with torch.no_grad():
        xhat = observer.rollout(traj.t, traj.u, traj.y, xhat0).xhat.numpy()
    wall = time.perf_counter() - start
    metrics = estimation_metrics(traj.t.numpy(), traj.x.numpy(), xhat, cfg.plant.state_names,
                                 cfg.evaluation.transient, cfg.evaluation.threshold)
    return Evaluation(traj, xhat, metrics, wall)


def document_evaluation(ev: Evaluation, model: Path) -> Path:
    """
    Write ``<model stem>_eval.json`` (:func:`summary`) beside the model file ``model``.

    It is a shipped model's documented accuracy, which ``test/test_shipped_models.py``
    holds it to, and travels with the model (``models/``, installed to share/).
    """
    path = Path(model).with_name(f"{Path(model).stem}_eval.json")
    path.write_text(json.dumps(summary(ev), indent=2, default=float))
    return path


def summary(ev: Evaluation) -> Dict[str, Any]:
    """Headline numbers plus the full metrics (what ``models/<model>_eval.json`` holds)."""
    return {"headline": headline(ev.metrics), "metrics": ev.metrics}


def headline(metrics: Dict[str, Any]) -> Dict[str, float]:
    """Return the few numbers worth printing: RMSE whole/after transient, MSE after, settling."""
    return Headline.of(metrics).as_dict(
        "rmse_whole", "rmse_after_transient", "mse_after_transient", "mae_after_transient",
        "convergence_time_s", "settled_fraction", "diverged")
