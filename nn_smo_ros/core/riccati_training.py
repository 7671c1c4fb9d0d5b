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
Training the learned Riccati gain (:mod:`.riccati`) from measurements alone.

Three stages, each from a state-free-tuned filter's constants (the EKF's, or the UKF's for
the unscented recursion), each kept by the validation
measurements (never a state). The calibration and the likelihood's guard go through their
own recursion, the tune stage and the datasheet design through the gain's. Unless asked
(:data:`CALIBRATION_RECURSION`), the unscented gain on noisy measurements is calibrated both
through the Jacobian and through sigma points, each calibration tuned and guarded, and the
one kept whose kept design predicts the validation measurements better
(:func:`calibration_recursions`; without noise, through the Jacobian only): on
the noisy mismatch cells each recursion's calibration won some cells by up to 2× (through
sigma points, while ``P`` is wide, the points sample the model √n σ away from the
estimate, and on Rössler +10 % the coefficients they found had the worse held-out
likelihood, −2.3208 against −2.3351), and in each cell the validation objective ranked
the two as their test RMSE did (``docs/findings.md``).

1. **calibrate**: the constants and a factor on each plant coefficient, jointly, without
   the SMC term, on the output predicted ahead or, where the measurements are noisy
   (:func:`measurements_noisy`; or as ``calibration_objective`` says), on the innovations'
   likelihood (:func:`likelihood_objective`). The SMC term is there to absorb model error,
   so beside it a calibration is confounded with it. On the noise-free +10 % cells it sent
   system 5's ``a`` and ``b`` to 15.8 (truth 1.1; 1.102 without it) and Rössler's ``a`` and
   ``c`` to 0.198 and 6.01 (truth 0.22 and 6.27; 0.216 and 6.31 without it), each fitting
   the outputs about as well as the calibration without it. The calibration is then
   projected off the plant's declared output symmetries
   (:meth:`.Plant.off_output_symmetries`);
2. **tune**: the model fixed at stage 1's coefficients, the constants trained again
   (jointly, ``Q`` grows early to absorb the model error the training starts with, and
   stays there);
3. **guard**: the same constants trained on the datasheet's model. The calibrated model is
   kept only where it predicts the validation measurements better by
   :data:`GUARD_MARGIN`: the outputs do not resolve every direction of the coefficients
   (system 4's ``a`` and ``b`` scaled together move the objective by about 0.01 decade
   over ±20 %), and a calibration can go anywhere along such a ridge. Where the
   measurements are noisy, their noise fills the output predicted ahead, and that
   objective no longer resolves a model (system 5's calibration that wins 3× in state
   RMSE predicts the outputs 0.01 decade better in one cell and 0.01 worse in another):
   there the likelihood guards too (:func:`likelihood_resolves`): the calibrated model's
   filter against the datasheet model's, each fitted the same way. A calibration the
   likelihood resolves is kept where its tuned design ties the datasheet's on the
   objective.

A seed whose validation estimates mostly lie outside the plant's declared box
(``state_range``, :func:`outside_box_share`) is implausible and never kept, however well
it predicts the outputs: along an exact output symmetry (system 2's ``k·x3``) a
calibration can fit the outputs better by moving an unmeasured state far out of the range
the plant author says it has. The same box (or, where a plant declares none, the range of
its initial conditions and estimates) bounds the learned initial covariance
(:func:`initial_variance_bound`).

The objective (:func:`objective`) is the output predicted a tenth of the transient ahead,
over the whole record and after the transient, each term counted in decades. The bench
(``experiments/riccati_v2.py``) and ``nn_smo_train`` (``training.design: riccati``) both
train through here.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Mapping, Optional, Tuple

import numpy as np
import torch

from .baselines import FilterSettings
from .choices import CALIBRATION_OBJECTIVES, CALIBRATION_RECURSIONS, RECURSIONS
from .riccati import RiccatiGain, RiccatiObservers, riccati_observer
from .systems import Plant
from .training import (TrainingData, TrainingSettings, fit_lbfgs_b, innovation_nll,
                       observer_loss)

#: Seeds > 0 start each learned constant scaled by exp(N(0, JITTER²)).
JITTER = 1.0
#: What the calibrated model must gain on the validation objective, in decades (the sum of
#: its terms): one term's gain for a 5 % lower RMSE, the v2 bar's margin of a tie.
GUARD_MARGIN = 2.0 * math.log10(1.05)
#: The fraction of the transient the output is predicted ahead (the v2 bar's state-free
#: objective).
AHEAD_FRACTION = 0.1
#: How many times a start whose objective is not finite has its SMC gain lowered by
#: :data:`SMC_START_STEP` before it is trained as it is.
SMC_START_LOWERINGS = 3
SMC_START_STEP = 10.0
#: The rollouts (each with its gradient) L-BFGS-B may spend on one seed of one design:
#: about the minute that 12 Adam and 4 L-BFGS steps took before (session 18).
EVALUATIONS = 30
#: The declared box is widened by this share of its width on each side: a ±10 % model
#: error moves a state that the outputs see only up to its scale by about as much.
BOX_TOLERANCE = 0.1
#: A seed whose validation estimates are outside the widened box in more than this share
#: of the samples (second half of each run) is implausible.
IMPLAUSIBLE_SHARE = 0.5
#: The learned initial covariance's bound, in widths of the state's box: ``P0`` is the
#: initial estimate's uncertainty, and no initial error is many boxes wide. Unbounded, the
#: harmonic oscillator's −10 % design learned a variance of 5.9e11 on x3 (box [1, 4]) beside
#: an ``R`` of 1e-17: its first updates threw x3 to thousands on 2 of 100 test runs.
P0_WIDTHS = 10.0
#: Output noise above this share of the output's spread (:func:`output_noise_share`) makes
#: the measurements noisy. On the v2 sets noise-free outputs measure at most 3e-5 (the
#: signal's own curvature) and 1 % noise at least 0.0097, two decades either side.
NOISY_SHARE = 1e-3
#: The likelihood's guard keeps a calibration whose validation likelihood beats the
#: datasheet model's by this many standard errors of the runs' paired difference.
LIKELIHOOD_Z = 2.0


def initial_variance_bound(plant: Plant) -> np.ndarray:
    """
    Return the largest initial variance of each state ``(n,)``, state²: ``(P0_WIDTHS · w)²``.

    ``w`` is the state's width in the plant's box (``state_range``), or, where it declares
    none, across its initial conditions' and initial estimates' ranges; ``inf`` where that
    width is 0.
    """
    if plant.state_range is not None:
        low, high = (np.asarray(side, dtype=np.float64) for side in plant.state_range)
    else:
        low = np.minimum(plant.x0_range[0], plant.xhat0_range[0]).astype(np.float64)
        high = np.maximum(plant.x0_range[1], plant.xhat0_range[1]).astype(np.float64)
    width = high - low
    return np.where(width > 0, (P0_WIDTHS * width) ** 2, np.inf)


def output_noise_share(y: torch.Tensor) -> np.ndarray:
    """
    Return each output's noise σ over its spread ``(m,)``, from measurements ``y`` (B, N, m).

    σ² is estimated as the mean square of the second differences over 6 (white noise's
    ``Var(e_{k+1} − 2 e_k + e_{k−1}) = 6 σ²``): a smooth signal sampled finely adds only
    its curvature, ``ÿ dt²``. The spread is max − min over every run; 0 where it is 0.
    """
    y = y.detach().to(torch.float64)
    if y.shape[1] < 3:
        raise ValueError(f"the noise of the outputs needs at least 3 samples a run, got "
                         f"{y.shape[1]}")
    if not bool(torch.isfinite(y).all()):
        raise ValueError("the noise of the outputs needs finite measurements; these hold "
                         f"{int((~torch.isfinite(y)).sum())} NaN or infinite values")
    second = y[:, 2:] - 2.0 * y[:, 1:-1] + y[:, :-2]
    sigma = (second.pow(2).mean(dim=(0, 1)) / 6.0).sqrt()
    spread = y.amax(dim=(0, 1)) - y.amin(dim=(0, 1))
    share = torch.where(spread > 0, sigma / torch.where(spread > 0, spread, 1.0), 0.0)
    return share.numpy()


def measurements_noisy(data: TrainingData) -> bool:
    """Return whether any output's noise exceeds :data:`NOISY_SHARE` of its spread."""
    return bool((output_noise_share(data.y) > NOISY_SHARE).any())


def validation_nll(observer: RiccatiObservers, data: TrainingData) -> np.ndarray:
    """Return each run's mean innovation likelihood (:func:`.training.innovation_nll`), (B,)."""
    with torch.no_grad():
        rollout = observer.rollout(data.t, data.u, data.y, data.xhat0)
        yhat = observer.plant.output(rollout.xhat.reshape(-1, observer.plant.n))
        return innovation_nll(rollout, data.y.reshape(yhat.shape) - yhat, per_run=True).numpy()


def likelihood_resolves(calibrated: np.ndarray, datasheet: np.ndarray,
                        z: float = LIKELIHOOD_Z) -> bool:
    """
    Return whether the validation likelihood resolves a calibration, from each run's NLL (B,).

    ``calibrated`` and ``datasheet`` are the runs' :func:`validation_nll` of the two
    filters; the calibration is resolved where the datasheet's exceeds it by more than
    ``z`` standard errors of the runs' paired difference (with one run, by anything: no
    spread to judge by), or where the datasheet's filter diverged (NaN or +inf) and the
    calibration's did not. A −inf likelihood is a degenerate filter (``S`` singular), never
    evidence for either side: the calibration is not resolved.
    """
    calibrated, datasheet = np.asarray(calibrated, float), np.asarray(datasheet, float)
    if not np.isfinite(calibrated).all() or np.isneginf(datasheet).any():
        return False
    if not np.isfinite(datasheet).all():
        return True
    gain = datasheet - calibrated
    spread = gain.std(ddof=1) / math.sqrt(gain.size) if gain.size > 1 else 0.0
    return bool(gain.mean() > z * spread) and bool(gain.mean() > 0)


def likelihood_guard(calibrated: np.ndarray, datasheet: np.ndarray) -> Dict[str, Any]:
    """Return the likelihood's judgement as plain data: both filters' mean NLL and the verdict."""
    return {"calibrated_nll": float(np.mean(calibrated)),
            "datasheet_nll": float(np.mean(datasheet)),
            "resolved": likelihood_resolves(calibrated, datasheet)}


def ahead_steps(dt: float, transient: float) -> int:
    """Return the objective's prediction horizon in samples (at least 10)."""
    return max(10, int(round(AHEAD_FRACTION * transient / dt)))


def objective(dt: float, transient: float, span: float, seed: int) -> TrainingSettings:
    """
    Return the state-free training objective of the Riccati gain (its loss terms).

    ``dt`` (s) the sample period, ``transient`` (s) the window after which the estimate
    should have converged, ``span`` (s) the records' length; the output predicted
    :func:`ahead_steps` ahead, over the whole record and from ``min(transient, span/2)``
    on, every 10th sample, the two terms' logarithms added. It is fitted by L-BFGS-B
    (:func:`.training.fit_lbfgs_b`, :data:`EVALUATIONS` rollouts), not by the settings'
    Adam and L-BFGS steps, which are 0.
    """
    return TrainingSettings(
        adam_steps=0, lbfgs_steps=0, weight_penalty=0.0,
        mse_d_weight=0.0, mse_y_weight=0.0, ahead_steps=ahead_steps(dt, transient),
        ahead_weight=1.0, ahead_late_weight=1.0, late_start=min(transient, span / 2),
        ahead_every=10, log_terms=True, seed=seed, log_every=5)


def likelihood_objective(seed: int) -> TrainingSettings:
    """
    Return the objective of noisy measurements: the innovations' negative log-likelihood.

    The filter's maximum-likelihood identification (:func:`.training.innovation_nll`),
    fitted by L-BFGS-B like :func:`objective`: the calibration's, and the datasheet model's
    filter the likelihood's guard weighs it against. With 1 % output noise the
    output predicted ahead from a noisy estimate favours damped coefficients: it
    calibrated modified Sanfelice's −10 % cell to a 0.385, b 0.420 (truth 0.9), where the
    likelihood finds 0.889 and 0.892. Without noise the likelihood is degenerate (``R``
    goes to 1e−66 and the coefficients astray), so stage 1 takes it by default only where
    the measurements are noisy (:func:`measurements_noisy`), and :func:`objective`
    elsewhere (``training.calibration_objective`` can force either).
    """
    return TrainingSettings(
        adam_steps=0, lbfgs_steps=0, weight_penalty=0.0, mse_d_weight=0.0, mse_y_weight=0.0,
        innovation_nll_weight=1.0, seed=seed, log_every=5)


@dataclass
class SmcStart:
    """The SMC term's starting constants: ``k0`` (1/s), boundary layer (output), ``alpha``."""

    k0: float
    boundary_layer: float
    alpha: float


def initial_gain(plant: Plant, start: Mapping[str, float], smc: Optional[SmcStart], seed: int,
                 coefficients: Optional[Mapping[str, float]] = None,
                 recursion: str = "jacobian") -> RiccatiGain:
    """
    Return a seed's starting constants: a filter's ``start`` (q, r, p0), jittered for seeds > 0.

    ``smc`` None switches the SMC term off; ``coefficients`` (name -> nominal value) are
    calibrated, starting at their nominal values; ``recursion`` is the gain's
    (:data:`.choices.RECURSIONS`), and ``start`` best the tuned baseline of the same
    recursion (the EKF's or the UKF's).
    """
    gain = RiccatiGain(plant.n, plant.m, q=start["q"], r=start["r"], p0=start["p0"],
                       k0=smc.k0 if smc else 0.0,
                       boundary_layer=smc.boundary_layer if smc else 1.0,
                       alpha=smc.alpha if smc else 0.0, coefficients=coefficients,
                       recursion=recursion)
    if seed:
        gen = torch.Generator().manual_seed(seed)
        with torch.no_grad():  # the coefficients start at the datasheet's
            for name, p in gain.named_parameters():
                if name != "log_coefficient_scale":
                    p.add_(JITTER * torch.randn(p.shape, generator=gen, dtype=p.dtype))
    return gain


@dataclass
class Design:
    """One design trained from several seeds: the kept one and every try."""

    observer: RiccatiObservers  # its gain is the seed best on the validation measurements
    seed: int
    val_loss: float  # its validation objective; inf where no seed was plausible
    tries: List[Dict[str, Any]] = field(default_factory=list)
    history: List[Dict[str, float]] = field(default_factory=list)  # the kept seed's losses


def train_design(plant: Plant, settings: FilterSettings, data: TrainingData,
                 validation: TrainingData, start: Mapping[str, float],
                 smc: Optional[SmcStart], coefficients: Optional[Mapping[str, float]],
                 seeds: int, objective_for: Callable[[int], TrainingSettings],
                 progress: Callable[[str], None] = lambda line: None,
                 label: str = "riccati", evaluations: int = EVALUATIONS,
                 recursion: str = "jacobian") -> Design:
    """
    Train one design from ``seeds`` starts on ``data``; keep the best on ``validation``.

    ``plant`` is the model, ``settings`` the filter's dt, integrator and box,
    ``objective_for(seed)`` the :class:`TrainingSettings` of a seed, fitted with at most
    ``evaluations`` rollouts (:func:`.training.fit_lbfgs_b`), each initial variance at most
    :func:`initial_variance_bound`'s. Each try records its seed, losses, seconds, learned
    values and share of estimates outside the plant's box. ``recursion`` carries the
    covariance (:data:`.choices.RECURSIONS`).
    """
    tries = []
    bounds = {"log_p0": (-np.inf, np.log(initial_variance_bound(plant)))}
    for seed in range(max(1, seeds)):
        trained = objective_for(seed)
        gain = initial_gain(plant, start, smc, seed, coefficients, recursion)
        with torch.no_grad():  # within the bound before the SMC start is judged on it
            gain.log_p0.clamp_(max=torch.from_numpy(bounds["log_p0"][1]))
        observer = riccati_observer(plant, settings, gain)
        lowered = finite_smc_start(observer, data, trained)
        result = fit_lbfgs_b(observer, data, trained, evaluations, bounds)
        with torch.no_grad():
            val = float(observer_loss(observer, validation, trained)["loss"])
        outside = outside_box_share(observer, validation)
        plausible = outside <= IMPLAUSIBLE_SHARE
        tries.append({"seed": seed, "train_loss": result.best_loss, "val_loss": val,
                      "seconds": result.wall_time_s, "values": observer.gain_network.values(),
                      "smc_start_lowered": lowered, "outside_box": outside,
                      "observer": observer, "history": result.history,
                      "score": val if plausible else math.inf})
        progress(f"  {label} seed {seed}: train {result.best_loss:.3f} val {val:.3f} in "
                 f"{result.wall_time_s:.0f} s" + (f" (SMC start lowered {lowered}×)"
                                                  if lowered else "")
                 + ("" if plausible else f" (implausible: {outside:.0%} of its estimates "
                                         "outside the plant's box)"))
    finite = [t for t in tries if math.isfinite(t["score"])] or tries
    best = min(finite, key=lambda t: t["score"])
    return Design(best["observer"], best["seed"], best["score"],
                  [{k: v for k, v in t.items() if k not in ("observer", "history")}
                   for t in tries], best["history"])


def outside_box_share(observer: RiccatiObservers, data: TrainingData) -> float:
    """
    Return the share of ``data``'s estimates outside the plant's declared box, in [0, 1].

    The box is the plant's ``state_range`` widened by :data:`BOX_TOLERANCE` of its width
    on each side; a sample (``x̂(k|k−1)``, the second half of each run) is outside where any
    state is, or is not finite. 0 where the plant declares no box. No state is read: the
    box is the plant author's knowledge and the estimates come from the measurements.
    """
    box = observer.plant.state_range
    if box is None:
        return 0.0
    low, high = (torch.tensor(b, dtype=data.y.dtype) for b in box)
    margin = BOX_TOLERANCE * (high - low)
    with torch.no_grad():
        xhat = observer.rollout(data.t, data.u, data.y, data.xhat0).xhat
        late = xhat[:, xhat.shape[1] // 2:]
        inside = ((late >= low - margin) & (late <= high + margin)).all(-1)
    return float(1.0 - inside.double().mean())


def finite_smc_start(observer: RiccatiObservers, data: TrainingData,
                     settings: TrainingSettings) -> int:
    """
    Lower the SMC gain of a start whose objective on ``data`` is not finite; return how often.

    Next to a near-deadbeat Kalman gain (a noise-free output, ``R`` tiny) the SMC term
    moves the measured state off the measurement by ``dt k0`` times the innovation, and
    the covariance, which believes that state to ``R``, turns the next innovation into
    large steps of the unmeasured states through its cross-covariance: on the noise-free
    Rössler system the config's ``k0 = 5`` sends the open-loop predictions of the
    objective to infinity, and nothing can be trained from there. ``k0`` is divided by
    :data:`SMC_START_STEP` up to :data:`SMC_START_LOWERINGS` times (the term stays on and
    is learned from there); a start that is still not finite is trained as it is.
    """
    gain = observer.gain_network
    lowered = 0
    while gain.smc and lowered < SMC_START_LOWERINGS:
        with torch.no_grad():
            if math.isfinite(float(observer_loss(observer, data, settings)["loss"])):
                break
            gain.log_k0.sub_(math.log(SMC_START_STEP))
        lowered += 1
    return lowered


def state_free_start(plant: Plant, settings: FilterSettings, data: TrainingData, steps: int,
                     runs: int = 10, every: int = 10, recursion: str = "jacobian"
                     ) -> Dict[str, float]:
    """
    Return the filter constants (q, r, p0) tuned on ``data``'s measurements alone.

    The grid of :func:`.scorecard.tune_kalman_state_free` on the first ``runs``
    recordings, scored by the output ``steps`` ahead from every ``every``-th sample; the
    filter is the EKF, or the UKF for the ``unscented`` recursion.
    """
    from .baselines import ExtendedKalmanFilter, UnscentedKalmanFilter
    from .scorecard import tune_kalman_state_free
    cls = UnscentedKalmanFilter if recursion == "unscented" else ExtendedKalmanFilter
    k = min(runs, data.y.shape[0])
    u = data.u if data.u.dim() == 2 else data.u[:k]
    return tune_kalman_state_free(plant, cls, u, data.y[:k], data.xhat0[:k],
                                  settings.dt, settings.integrator, steps, 0,
                                  every=every).params


def keeps_calibration(calibrated_loss: float, nominal_loss: float,
                      margin: float = GUARD_MARGIN, resolved: Optional[bool] = None) -> bool:
    """
    Return whether the identifiability guard keeps the calibrated model.

    ``calibrated_loss`` and ``nominal_loss`` are the tuned and the datasheet designs'
    validation objectives (decades). The calibrated model is kept where it beats the
    datasheet's by ``margin``, or, with noisy measurements, where their likelihood
    resolves it (``resolved``, :func:`likelihood_resolves`; None without noise) and it
    ties the datasheet's (worse by less than ``margin``): two held-out predictive checks,
    the second for the gain that output noise hides from the first. Either way it is kept
    where the datasheet's design diverged and it did not.
    """
    if not math.isfinite(calibrated_loss):  # NaN or inf: a diverged design is never kept
        return False
    if not math.isfinite(nominal_loss) or calibrated_loss < nominal_loss - margin:
        return True
    return bool(resolved) and calibrated_loss < nominal_loss + margin


def calibrated_gain(tuned: RiccatiGain, nominal: Mapping[str, float],
                    calibrated: Mapping[str, float]) -> RiccatiGain:
    """
    Return ``tuned``'s constants with the calibrated coefficients folded in, for one file.

    ``tuned`` was trained on the model fixed at ``calibrated`` (name -> value); the result
    carries ``calibrated / nominal`` as its coefficient factors.
    """
    gain = RiccatiGain(tuned.n, tuned.m, k0=1.0 if tuned.smc else 0.0, alpha=tuned.alpha,
                       coefficients=dict(nominal), recursion=tuned.recursion)
    state = {k: v for k, v in tuned.state_dict().items()
             if k not in ("log_coefficient_scale", "nominal_coefficients")}
    gain.load_state_dict({**gain.state_dict(), **state})
    with torch.no_grad():
        gain.log_coefficient_scale.copy_(torch.tensor(
            [math.log(float(calibrated[k]) / float(nominal[k])) for k in gain.coefficient_names],
            dtype=torch.float64))
    return gain


@dataclass
class RiccatiTraining:
    """What :func:`train_riccati` found: the kept gain and each stage's design."""

    gain: RiccatiGain  # the kept constants, with the calibrated coefficients if kept
    kept: str  # 'tuned' (calibrated model) or 'nominal'
    calibrate: Design
    tuned: Optional[Design]
    nominal: Design
    coefficients: Dict[str, float]  # stage 1's, off the output symmetries (the tune stage's)
    #: How the guard judged: its objective ('ahead' or 'likelihood'), the calibration's
    #: recursion, the outputs' noise shares, and with the likelihood both filters'
    #: validation NLL and the verdict.
    guard: Dict[str, Any] = field(default_factory=dict)
    #: With noisy measurements, the datasheet model's filter fitted as the calibration is.
    datasheet_likelihood: Optional[Design] = None
    #: Calibrated through more than one recursion: the one picked, and per recursion its
    #: kept design's validation objective and what it kept.
    selection: Dict[str, Any] = field(default_factory=dict)

    def record(self) -> Dict[str, Any]:
        """Return the kept design, the guard's judgement and the stages as plain data."""
        stages = {"calibrate": self.calibrate, "tuned": self.tuned, "nominal": self.nominal,
                  "datasheet_likelihood": self.datasheet_likelihood}
        return {"kept": self.kept, "calibrated_coefficients": self.coefficients,
                "guard": self.guard, **({"calibration_selection": self.selection}
                                        if self.selection else {}),
                "stages": {name: {"seed": d.seed, "val_loss": d.val_loss, "tries": d.tries}
                           for name, d in stages.items() if d is not None}}


#: The calibration's recursion unless asked: 'auto', through the Jacobian and through the
#: gain's own recursion (:func:`calibration_recursions`), the one kept that predicts the
#: validation measurements better.
CALIBRATION_RECURSION = "auto"


def calibration_recursions(recursion: str, calibration_recursion: str,
                           likelihood: bool = True) -> Tuple[str, ...]:
    """
    Return the recursions a gain of ``recursion`` is calibrated through, in order.

    'auto' gives the Jacobian's and, where the calibration fits the innovations' likelihood
    (``likelihood``: noisy measurements), the gain's own too; a recursion of
    :data:`.choices.RECURSIONS` gives itself. On the noisy mismatch cells neither is always
    better for the unscented gain: calibrated through the Jacobian it won Rössler +10 %
    (2.86e−2 against 6.37e−2 through sigma points) and through sigma points Rössler −10 %
    (5.71e−2 against 6.94e−2), and in each of six cells the validation objective ranked them
    so. Without noise it did not: on modified Sanfelice +10 % it ranked the sigma points'
    calibration first (−41.46 against −40.59 decades, both near the outputs' round-off) at
    2.9× the Jacobian's RMSE (1.86e−4 against 6.51e−5); there the Jacobian's is kept.
    """
    if calibration_recursion == "auto":
        return ("jacobian",) if recursion == "jacobian" or not likelihood \
            else ("jacobian", recursion)
    if calibration_recursion not in RECURSIONS:
        raise ValueError(f"calibration_recursion '{calibration_recursion}': expected one of "
                         f"{list(CALIBRATION_RECURSIONS)}")
    return (calibration_recursion,)


def kept_val_loss(training: "RiccatiTraining") -> float:
    """Return the validation objective (decades) of the design ``training`` keeps."""
    kept = training.tuned if training.kept == "tuned" else training.nominal
    return kept.val_loss if kept is not None else math.inf


def pick_calibration(outcomes: Mapping[str, Tuple[str, float]]) -> str:
    """
    Return the calibration recursion to keep, from each one's ``(kept, val_loss)``.

    ``kept`` is what its guard kept ('tuned': the calibrated model, or 'nominal': the
    datasheet's), ``val_loss`` that design's validation objective (decades). A kept
    calibration comes first: its guard already weighed it against the datasheet design the
    recursions share, and may keep it on the likelihood while it ties that design on the
    objective. Among the kept ones (or, with none, all), the lowest finite objective wins; NaN
    counts as infinite; on a tie the first in ``outcomes``' order.
    """
    def key(recursion: str) -> Tuple[bool, float]:
        kept, loss = outcomes[recursion]
        return kept != "tuned", loss if math.isfinite(loss) else math.inf
    return min(outcomes, key=key)


def train_riccati(plant: Plant, settings: FilterSettings, data: TrainingData,
                  validation: TrainingData,
                  start_for: Callable[[Plant, str], Mapping[str, float]],
                  objective_for: Callable[[int], TrainingSettings], smc: Optional[SmcStart],
                  calibrate: Mapping[str, float], seeds: int = 2,
                  progress: Callable[[str], None] = lambda line: None,
                  evaluations: int = EVALUATIONS,
                  calibration_objective: str = "auto",
                  recursion: str = "jacobian",
                  calibration_recursion: str = CALIBRATION_RECURSION) -> RiccatiTraining:
    """
    Calibrate, tune and guard (see the module docstring) from measurements alone.

    ``start_for(model, recursion)`` returns the filter constants (q, r, p0) tuned
    state-free on a model, for the baseline of that recursion (the EKF's or the UKF's);
    ``objective_for(seed)`` the objective of the tune stage and the datasheet's design, and
    of the calibration unless the likelihood's is chosen: ``calibration_objective``
    'likelihood', or 'auto' with noisy ``data`` (:func:`measurements_noisy`), and then the
    guard weighs the likelihood too; ``calibrate`` the coefficients to calibrate (name ->
    nominal value; empty: none, and only the datasheet's model is trained);
    ``evaluations`` the rollouts per seed; ``recursion`` the gain's covariance
    (:data:`.choices.RECURSIONS`: the tune stage's and the datasheet design's) and
    ``calibration_recursion`` the calibration's and the likelihood guard's
    (:data:`.choices.CALIBRATION_RECURSIONS`; with more than one,
    :func:`calibration_recursions`, each is calibrated, tuned and guarded, and one kept by
    :func:`pick_calibration`: a kept calibration before none, then the lower validation
    objective of the kept design).
    """
    if calibration_objective not in CALIBRATION_OBJECTIVES:
        raise ValueError(f"calibration_objective '{calibration_objective}': expected one of "
                         f"{list(CALIBRATION_OBJECTIVES)}")
    if recursion not in RECURSIONS:
        raise ValueError(f"recursion '{recursion}': expected one of {list(RECURSIONS)}")
    likely = measurements_noisy(data) if calibration_objective == "auto" \
        else calibration_objective == "likelihood"  # the likelihood's calibration and guard
    through = calibration_recursions(recursion, calibration_recursion, likely)
    # The datasheet model's filters, shared by the stages of each recursion.
    starts = {recursion: start_for(plant, recursion)}
    nominal = train_design(plant, settings, data, validation, starts[recursion], smc, None,
                           seeds, objective_for, progress, "datasheet model", evaluations,
                           recursion)
    if not calibrate:
        return RiccatiTraining(nominal.observer.gain_network, "nominal", nominal, None,
                               nominal, {})
    starts.update({r: start_for(plant, r) for r in through if r not in starts})
    found = {r: _calibrated(plant, settings, data, validation, start_for, starts[r],
                            objective_for, smc, calibrate, seeds, evaluations, likely,
                            recursion, r, nominal,
                            progress if len(through) == 1
                            else (lambda line, r=r: progress(f"{line} ({r} calibration)")))
             for r in through}
    picked = pick_calibration({r: (t.kept, kept_val_loss(t)) for r, t in found.items()})
    if len(through) > 1:
        found[picked].selection = {"picked": picked, "val_loss": {
            r: kept_val_loss(t) for r, t in found.items()}, "kept": {
            r: t.kept for r, t in found.items()}}
    return found[picked]


def _calibrated(plant: Plant, settings: FilterSettings, data: TrainingData,
                validation: TrainingData, start_for: Callable[[Plant, str], Mapping[str, float]],
                start: Mapping[str, float], objective_for: Callable[[int], TrainingSettings],
                smc: Optional[SmcStart], calibrate: Mapping[str, float], seeds: int,
                evaluations: int, likely: bool, recursion: str, calibration_recursion: str,
                nominal: Design, progress: Callable[[str], None]) -> RiccatiTraining:
    """Calibrate through ``calibration_recursion``, tune through ``recursion``, guard."""
    guard: Dict[str, Any] = {"objective": "likelihood" if likely else "ahead",
                             "recursion": calibration_recursion,
                             "noise_share": output_noise_share(data.y).tolist()}
    fitted = likelihood_objective if likely else objective_for
    # One start, the state-free filter's own constants: the tune stage's seeds search the SMC
    # term's and Q's, this stage only the model.
    calibration = train_design(plant, settings, data, validation, start, None, calibrate, 1,
                               fitted, progress, "calibrate without the SMC term", evaluations,
                               calibration_recursion)
    datasheet = None
    if likely:  # the likelihood's guard weighs the calibration against this filter
        datasheet = train_design(plant, settings, data, validation, start, None, None, 1,
                                 likelihood_objective, progress,
                                 "datasheet model without the SMC term", evaluations,
                                 calibration_recursion)
        guard.update(likelihood_guard(validation_nll(calibration.observer, validation),
                                      validation_nll(datasheet.observer, validation)))
    with torch.no_grad():
        found = {k: float(v) for k, v in calibration.observer.gain_network.coefficients().items()}
    # Along an output symmetry the measurements cannot say where the plant is (its tries
    # keep what was found): the nearest to the datasheet of the equivalent coefficients.
    coefficients = plant.off_output_symmetries(found)
    if not math.isfinite(calibration.val_loss):  # diverged or implausible: nothing to tune
        return RiccatiTraining(nominal.observer.gain_network, "nominal", calibration, None,
                               nominal, coefficients, guard, datasheet)
    model = plant.with_coefficients(coefficients)
    tuned = train_design(model, settings, data, validation, start_for(model, recursion), smc,
                         None, seeds, objective_for, progress, "tune on the calibrated model",
                         evaluations, recursion)
    kept = keeps_calibration(tuned.val_loss, nominal.val_loss, resolved=guard.get("resolved"))
    gain = calibrated_gain(tuned.observer.gain_network, calibrate, coefficients) if kept \
        else nominal.observer.gain_network
    return RiccatiTraining(gain, "tuned" if kept else "nominal", calibration, tuned, nominal,
                           coefficients, guard, datasheet)
