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

r"""
Training the gain network without ground-truth states (the paper's Section IV).

Loss, averaged over steps and trajectories:

.. math::

    \mathcal{L} = w_d\,\mathrm{MSE}_d + w_y\,\mathrm{MSE}_y + \lambda \sum_i \lVert W_i \rVert^2,

    \mathrm{MSE}_d = \lVert \hat x_{k+1} - f_d(\hat x_k) - B u_k \rVert^2, \qquad
    \mathrm{MSE}_y = \lVert y_k - \hat y_k \rVert^2,

optionally plus :math:`w_a\,\mathrm{MSE}_{a}`, the output error of open-loop predictions
``H`` steps ahead from each estimate (beyond the paper, issue 6),

.. math::

    \mathrm{MSE}_{a} = \frac1H \sum_{j=1}^{H} \lVert y_{k+j} - h(f_d^{\,j}(\hat x_k)) \rVert^2,

which, unlike :math:`\mathrm{MSE}_y`, is small only when the unmeasured states are right
too (for an observable plant the next outputs depend on them): :math:`\mathrm{MSE}_y`
alone is minimised by a gain that kills the output error fast and leaves the unmeasured
states to a slow error pole.

and optionally :math:`w_l\,\mathrm{MSE}_{log}`, the output error counted in decades above
a floor :math:`\varepsilon` (beyond the paper, issue 6),

.. math::

    \mathrm{MSE}_{log} = \log_{10}\!\left(1 + \lVert y_k - \hat y_k \rVert^2
    / \varepsilon^2\right),

which keeps rewarding a faster decay once the output error is far below its initial size
(where :math:`\mathrm{MSE}_y` no longer sees it, so the error after the transient is left
to whatever rate the transient asked for);

where :math:`f_d` is one open-loop step of the model, so :math:`\mathrm{MSE}_d` is the
size of the observer's correction. Only ``t, u, y`` and the observers' initial states
enter; the plant's true state never does. The observer is rolled out over the horizon
and differentiated through (back-propagation through time, optionally truncated).
Adam runs first, then L-BFGS; the parameters with the lowest loss (validation loss
when a validation set is given) are kept. The learned Riccati gain's few constants are
fitted by SciPy's L-BFGS-B instead (:func:`fit_lbfgs_b`).
"""
from __future__ import annotations

import copy
import math
import sys
import time
from dataclasses import dataclass, field, asdict
from typing import Any, Callable, Dict, List, Mapping, Optional, Tuple

import numpy as np
import torch

from .gain_network import GainNetwork
from .observer import Observer


@dataclass
class TrainingData:
    """
    Measurements for training: no true state.

    Attributes
    ----------
    t : (N,) s, uniform step
    u : (N, p) shared by all trajectories, or (B, N, p) (recorded segments)
    y : (B, N, m)
    xhat0 : (B, n) observer initial states

    """

    t: torch.Tensor
    u: torch.Tensor
    y: torch.Tensor
    xhat0: torch.Tensor

    def __post_init__(self) -> None:
        b, n_steps = self.y.shape[0], self.y.shape[1]
        u_ok = (self.u.dim() == 2 and self.u.shape[0] == n_steps) or (
            self.u.dim() == 3 and self.u.shape[:2] == (b, n_steps))
        if self.t.shape != (n_steps,) or not u_ok or self.xhat0.shape[0] != b:
            raise ValueError(
                f"training data shapes disagree: t {tuple(self.t.shape)}, "
                f"u {tuple(self.u.shape)}, "
                f"y {tuple(self.y.shape)}, xhat0 {tuple(self.xhat0.shape)}; expected t (N,), "
                "u (N, p) or (B, N, p), y (B, N, m), xhat0 (B, n)")
        if n_steps < 2:
            raise ValueError("training data needs at least two samples")


@dataclass
class TrainingSettings:
    """Optimiser and loss settings (paper: lambda = 1e-3, Adam then L-BFGS)."""

    adam_steps: int = 300
    adam_lr: float = 3e-3
    lbfgs_steps: int = 20
    weight_penalty: float = 1e-3
    penalty_layers: str = "all"
    mse_d_weight: float = 1.0
    mse_y_weight: float = 1.0
    #: 'step': MSE_d on the per-step correction (the paper's discrete form);
    #: 'rate': on the correction divided by dt, which does not vanish as dt -> 0.
    correction_scale: str = "step"
    truncate_every: int = 0
    #: H of MSE_a (open-loop output prediction H steps ahead); 0 = off (the paper).
    ahead_steps: int = 0
    ahead_weight: float = 1.0
    #: w_l of MSE_log (the output error in decades above ``log_output_floor``); 0 = off.
    log_output_weight: float = 0.0
    log_output_floor: float = 1e-8
    #: w_s of MSE_late (the innovation's mean square from ``late_start`` s on); 0 = off.
    late_output_weight: float = 0.0
    late_start: float = 0.0
    #: Weight of MSE_a counted only from predictions started at ``late_start`` s or later
    #: (the accuracy after the transient); 0 = off. Needs ``ahead_steps``.
    ahead_late_weight: float = 0.0
    #: Start MSE_a's predictions at every so many samples (its cost, not its meaning).
    ahead_every: int = 1
    #: Add the terms' logarithms, ``sum w log(term)``, instead of the terms: each decade
    #: of any term counts the same, so a transient's large errors do not drown the
    #: accuracy after it.
    log_terms: bool = False
    #: w_n of NLL, the innovations' negative log-likelihood under the filter's own
    #: innovation covariances (``mean(log det S_k + s_kᵀ S_k⁻¹ s_k)``, the maximum-likelihood
    #: identification of a Kalman filter's model); 0 = off. Added as it is, never as a
    #: logarithm (it can be negative). Needs a filter (a rollout with ``innovation_cov``).
    innovation_nll_weight: float = 0.0
    grad_clip: float = 0.0
    seed: int = 0
    log_every: int = 10

    def to_dict(self) -> dict:
        """Plain-dict form (for metadata)."""
        return asdict(self)


@dataclass
class TrainingResult:
    """The kept network, its loss, and the loss history (one entry per logged step)."""

    gain_network: GainNetwork
    best_loss: float
    final_loss: float
    wall_time_s: float
    history: List[Dict[str, float]] = field(default_factory=list)


def observer_loss(observer: Observer, data: TrainingData, settings: TrainingSettings
                  ) -> Dict[str, torch.Tensor]:
    """Roll the observer out over ``data`` and return the loss and its terms (tensors)."""
    rollout = observer.rollout(data.t, data.u, data.y, data.xhat0, settings.truncate_every)
    correction = rollout.correction
    if settings.correction_scale == "rate":
        correction = correction / observer.settings.dt
    elif settings.correction_scale != "step":
        raise ValueError("correction_scale must be 'step' or 'rate', "
                         f"got '{settings.correction_scale}'")
    mse_d = (correction ** 2).sum(-1).mean()
    yhat = observer.plant.output(rollout.xhat.reshape(-1, observer.plant.n))
    output_sq = ((data.y.reshape(yhat.shape) - yhat) ** 2).sum(-1)
    mse_y = output_sq.mean()
    net = observer.gain_network
    penalty = net.weight_penalty(settings.penalty_layers) \
        if hasattr(net, "weight_penalty") else torch.zeros(())
    combine = _log_combine if settings.log_terms else _linear_combine
    loss = combine([(settings.mse_d_weight, mse_d), (settings.mse_y_weight, mse_y)]) \
        + settings.weight_penalty * penalty
    terms = {"loss": loss, "mse_d": mse_d, "mse_y": mse_y, "penalty": penalty}
    if settings.log_output_weight > 0:
        terms["mse_log"] = torch.log10(1.0 + output_sq / settings.log_output_floor ** 2).mean()
        terms["loss"] = terms["loss"] + combine([(settings.log_output_weight,
                                                  terms["mse_log"])])
    if settings.late_output_weight > 0:
        # ŷ_k comes from x̂_k, which has seen y up to k-1: output_sq is the squared
        # innovation, whose steady-state mean a Kalman gain minimises (prediction-error
        # identification); over the whole horizon the transient outweighs it.
        late = (data.t >= data.t[0] + settings.late_start).to(output_sq.device)
        if not bool(late.any()):
            raise ValueError(f"training.late_start = {settings.late_start} s leaves no sample "
                             f"of the {float(data.t[-1] - data.t[0]):g} s training horizon")
        per_step = output_sq.reshape(-1, data.t.shape[0])
        terms["mse_late"] = per_step[:, late].mean()
        terms["loss"] = terms["loss"] + combine([(settings.late_output_weight,
                                                  terms["mse_late"])])
    if settings.ahead_steps > 0:
        starts, errors = prediction_errors(observer, rollout.xhat, data, settings.ahead_steps,
                                           settings.ahead_every)
        terms["mse_ahead"] = errors.mean()
        parts = [(settings.ahead_weight, terms["mse_ahead"])]
        if settings.ahead_late_weight > 0:
            late = data.t[starts] >= data.t[0] + settings.late_start
            if not bool(late.any()):
                raise ValueError(f"training.late_start = {settings.late_start} s leaves no "
                                 f"prediction of {settings.ahead_steps} steps in the "
                                 f"{float(data.t[-1] - data.t[0]):g} s training horizon")
            terms["mse_ahead_late"] = errors[:, late.to(errors.device)].mean()
            parts.append((settings.ahead_late_weight, terms["mse_ahead_late"]))
        terms["loss"] = terms["loss"] + combine(parts)
    elif settings.ahead_late_weight > 0:
        raise ValueError("training.ahead_late_weight needs training.ahead_steps > 0")
    if settings.innovation_nll_weight > 0:
        terms["nll"] = innovation_nll(rollout, data.y.reshape(yhat.shape) - yhat)
        terms["loss"] = terms["loss"] + settings.innovation_nll_weight * terms["nll"]
    return terms


def innovation_nll(rollout, innovations: torch.Tensor, per_run: bool = False) -> torch.Tensor:
    """
    Return the innovations' mean negative log-likelihood, ``log det S_k + s_kᵀ S_k⁻¹ s_k``.

    ``innovations`` ``(B·N, m)`` are ``y_k − h(x̂(k|k−1))`` of every run and sample,
    ``rollout.innovation_cov`` ``(B, N−1, m, m)`` a filter's ``S_k`` of the first ``N − 1``;
    the mean over everything, or with ``per_run`` each run's, ``(B,)``.
    Unlike an output prediction error, its minimum over a model's coefficients is not
    pulled towards damped dynamics by the output noise that enters each prediction's start
    (the bias of least squares with noisy regressors).
    """
    cov = rollout.innovation_cov  # None for an observer that is not a filter
    if cov is None or cov.shape[1] == 0:
        raise ValueError("training.innovation_nll_weight needs a filter: the observer's "
                         "rollout has no innovation covariances")
    b, steps = cov.shape[0], cov.shape[1]
    s = innovations.reshape(b, -1, innovations.shape[-1])[:, :steps]
    solved = torch.linalg.solve(cov, s.unsqueeze(-1)).squeeze(-1)
    per_sample = torch.logdet(cov) + (s * solved).sum(-1)
    return per_sample.mean(-1) if per_run else per_sample.mean()


def _linear_combine(parts) -> torch.Tensor:
    return sum(w * term for w, term in parts if w > 0) if any(w > 0 for w, _ in parts) \
        else torch.zeros(())


def _log_combine(parts) -> torch.Tensor:
    # The floor keeps an exactly zero term (a noise-free record's exact fit) finite.
    return sum(w * torch.log(term + 1e-30) for w, term in parts if w > 0) \
        if any(w > 0 for w, _ in parts) else torch.zeros(())


def prediction_error(observer: Observer, xhat: torch.Tensor, data: TrainingData,
                     steps: int) -> torch.Tensor:
    """
    ``MSE_a``: mean squared output error of open-loop predictions ``1..steps`` ahead.

    ``xhat`` (B, N, n) are the observer's estimates; from every ``xhat[:, k]`` with
    ``k + steps < N`` the model is stepped ``steps`` times with the recorded inputs, all
    starting points at once, and each prediction's output compared with ``data.y``.
    ``steps`` is at most ``N - 1`` (a training horizon shorter than the prediction
    horizon predicts as far as the data go).
    """
    return prediction_errors(observer, xhat, data, steps)[1].mean()


def prediction_errors(observer, xhat: torch.Tensor, data: TrainingData, steps: int,
                      every: int = 1):
    """
    Return the start indices ``(K,)`` and each start's ``MSE_a`` ``(B, K)``.

    As :func:`prediction_error`, from every ``every``-th estimate; ``observer`` is
    anything with ``plant`` and ``open_loop(x, u)`` (an observer or a filter).
    """
    b, n_steps, n = xhat.shape
    steps = min(steps, n_steps - 1)
    starts = torch.arange(0, n_steps - steps, max(1, int(every)))
    count = len(starts)
    plant = observer.plant
    u = data.u.to(xhat)
    u = u.unsqueeze(0).expand(b, -1, -1) if u.dim() == 2 else u
    y = data.y.to(xhat)
    x = xhat[:, starts].reshape(b * count, n)
    total = xhat.new_zeros((b, count))
    for j in range(1, steps + 1):
        u_j = u[:, starts + j - 1].reshape(b * count, -1) if plant.p else None
        x = observer.open_loop(x, u_j)
        err = y[:, starts + j].reshape(b * count, -1) - plant.output(x)
        total = total + (err ** 2).sum(-1).reshape(b, count)
    return starts, total / steps


class _Progress:
    """A one-line progress display on stderr (tty) or periodic lines (logs)."""

    def __init__(self, total: int, enabled: bool) -> None:
        self.total, self.enabled, self.start = total, enabled, time.perf_counter()
        self.tty = enabled and sys.stderr.isatty()

    def update(self, done: int, phase: str, loss: float, best: float) -> None:
        if not self.enabled:
            return
        elapsed = time.perf_counter() - self.start
        eta = elapsed / max(done, 1) * (self.total - done)
        width = 24
        bar = "#" * int(width * done / self.total) + "-" * (width - int(width * done / self.total))
        line = (f"[{bar}] {done}/{self.total} {phase} loss {loss:.4e} best {best:.4e} "
                f"{elapsed:.0f}s elapsed, ~{eta:.0f}s left")
        if self.tty:
            sys.stderr.write("\r" + line)
            if done == self.total:
                sys.stderr.write("\n")
        elif done % max(1, self.total // 10) == 0 or done == self.total:
            sys.stderr.write(line + "\n")  # a log file gets ten lines, not one per step
        sys.stderr.flush()


def train_gain_network(observer: Observer, data: TrainingData, settings: TrainingSettings,
                       validation: Optional[TrainingData] = None, progress: bool = True,
                       callback: Optional[Callable[[Dict[str, float]], None]] = None
                       ) -> TrainingResult:
    """
    Train ``observer.gain_network`` in place, then load the best parameters into it.

    Parameters
    ----------
    observer : Observer
        An observer whose mode uses the gain network.
    data : TrainingData
        Training measurements (no true states).
    settings : TrainingSettings
        The training settings.
    validation : optional TrainingData; when given, the kept model is the one with the
        lowest validation loss
    progress : bool
        Show a progress bar on stderr.
    callback : optional callable
        Called with each history entry.

    Returns
    -------
    TrainingResult with the best network (the same object as ``observer.gain_network``).

    """
    net = observer.gain_network
    if not isinstance(net, torch.nn.Module) or not any(
            p.requires_grad for p in net.parameters()):
        raise ValueError(f"observer mode '{getattr(observer.settings, 'mode', '?')}' has no "
                         "trainable gain network")
    torch.manual_seed(settings.seed)
    params = [p for p in net.parameters() if p.requires_grad]
    history: List[Dict[str, float]] = []
    best = {"loss": math.inf, "state": copy.deepcopy(net.state_dict())}
    total = settings.adam_steps + settings.lbfgs_steps
    bar = _Progress(total, progress and total > 0)
    start = time.perf_counter()
    last_loss = math.nan

    def record(step: int, phase: str, terms: Dict[str, torch.Tensor]) -> None:
        nonlocal last_loss
        loss = float(terms["loss"])
        last_loss = loss
        score = loss
        entry = {"step": step, "phase": phase, "time_s": time.perf_counter() - start,
                 **{k: float(v) for k, v in terms.items()}}
        logged = step % settings.log_every == 0 or step == total or phase == "lbfgs"
        if validation is not None:
            if not logged:
                bar.update(step, phase, loss, best["loss"])
                return  # validation costs a rollout: only at logged steps
            with torch.no_grad():
                val = observer_loss(observer, validation, settings)
            entry["val_loss"] = score = float(val["loss"])
        if math.isfinite(score) and score < best["loss"]:
            best["loss"] = score
            best["state"] = copy.deepcopy(net.state_dict())
        if logged:
            history.append(entry)
            if callback is not None:
                callback(entry)
        bar.update(step, phase, loss, best["loss"])

    adam = torch.optim.Adam(params, lr=settings.adam_lr)
    for step in range(1, settings.adam_steps + 1):
        adam.zero_grad(set_to_none=True)
        terms = observer_loss(observer, data, settings)
        if not torch.isfinite(terms["loss"]):
            # A diverged rollout: go back to the best parameters and halve the step.
            net.load_state_dict(best["state"])
            for group in adam.param_groups:
                group["lr"] *= 0.5
            continue
        terms["loss"].backward()
        if settings.grad_clip > 0:
            torch.nn.utils.clip_grad_norm_(params, settings.grad_clip)
        # The parameters that produced this loss are the ones recorded, before the update.
        record(step, "adam", {k: v.detach() for k, v in terms.items()})
        adam.step()

    if settings.lbfgs_steps > 0:
        net.load_state_dict(best["state"])  # L-BFGS refines the best Adam iterate
        lbfgs = torch.optim.LBFGS(params, lr=1.0, max_iter=1, history_size=20,
                                  line_search_fn="strong_wolfe")

        def closure() -> torch.Tensor:
            lbfgs.zero_grad(set_to_none=True)
            loss = observer_loss(observer, data, settings)["loss"]
            if torch.isfinite(loss):
                loss.backward()
            return loss

        for i in range(1, settings.lbfgs_steps + 1):
            lbfgs.step(closure)
            with torch.no_grad():
                terms = observer_loss(observer, data, settings)
            record(settings.adam_steps + i, "lbfgs", terms)
            if not torch.isfinite(terms["loss"]):
                break

    net.load_state_dict(best["state"])
    return TrainingResult(gain_network=net, best_loss=float(best["loss"]), final_loss=last_loss,
                          wall_time_s=time.perf_counter() - start, history=history)


#: The loss :func:`fit_lbfgs_b` reports for a rollout that is not finite, with a zero
#: gradient: far above any finite loss of log terms, so the line search backs off.
NONFINITE_LOSS = 1e3


def fit_lbfgs_b(observer: Observer, data: TrainingData, settings: TrainingSettings,
                evaluations: int, bounds: Optional[Mapping[str, Tuple[Any, Any]]] = None
                ) -> TrainingResult:
    """
    Fit ``observer.gain_network``'s parameters to ``settings``' loss on ``data`` by L-BFGS-B.

    For a gain of a few learned constants (the learned Riccati gain's Q, R, P0, SMC term
    and coefficient factors). Their loss has narrow valleys: system 4's two coefficients
    scaled together move it little, one against the other a lot. Adam's steps of the same
    size in every coordinate cross such a valley, and torch's strong-Wolfe L-BFGS stalls
    when a trial step's rollout is not finite. SciPy's L-BFGS-B follows the valley, and its
    line search backs off a step whose rollout is not finite (:data:`NONFINITE_LOSS`, a zero
    gradient). ``evaluations`` caps its rollouts, each with its gradient, in float64; the
    parameters with the lowest finite loss are loaded back. The history has one entry per
    rollout (phase ``lbfgs_b``).

    ``bounds`` maps a parameter's name (as in ``gain_network.named_parameters()``) to its
    ``(lower, upper)``, each a number or an array of the parameter's shape (``±inf`` for
    none); the start is clipped into them.
    """
    from scipy.optimize import Bounds, minimize  # the training path only: nodes never import it

    net = observer.gain_network
    named = [(name, p) for name, p in net.named_parameters() if p.requires_grad]
    if not named:
        raise ValueError("the gain network has no learned parameters to fit")
    unknown = sorted(set(bounds or {}) - {name for name, _ in named})
    if unknown:
        raise ValueError(f"bounds for {unknown}: not learned parameters of the gain network "
                         f"(those are {[name for name, _ in named]})")
    params = [p for _, p in named]
    sizes = [p.numel() for p in params]
    limits = [[np.broadcast_to(np.asarray(side, dtype=np.float64), p.shape).ravel()
               for side in (bounds or {}).get(name, (-np.inf, np.inf))] for name, p in named]
    lower = np.concatenate([lo for lo, _ in limits])
    upper = np.concatenate([hi for _, hi in limits])
    history: List[Dict[str, float]] = []
    start = time.perf_counter()

    def load(vector: np.ndarray) -> None:
        with torch.no_grad():
            offset = 0
            for p, size in zip(params, sizes):
                p.copy_(torch.from_numpy(vector[offset:offset + size]).view_as(p).to(p))
                offset += size

    def loss_and_gradient(vector: np.ndarray):
        load(vector)
        for p in params:
            p.grad = None
        terms = observer_loss(observer, data, settings)
        loss = float(terms["loss"].detach())
        history.append({"step": len(history) + 1, "phase": "lbfgs_b",
                        "time_s": time.perf_counter() - start,
                        **{k: float(v.detach()) for k, v in terms.items()}})
        if not math.isfinite(loss):
            return NONFINITE_LOSS, np.zeros_like(vector)
        terms["loss"].backward()
        if loss < best["loss"]:
            best["loss"] = loss
            best["state"] = copy.deepcopy(net.state_dict())
        # A parameter the loss does not reach has no gradient: zero.
        return loss, np.concatenate([np.zeros(size) if p.grad is None
                                     else p.grad.detach().double().cpu().numpy().ravel()
                                     for p, size in zip(params, sizes)])

    x0 = np.clip(np.concatenate([p.detach().double().cpu().numpy().ravel() for p in params]),
                 lower, upper)
    load(x0)  # what is kept if no rollout is finite
    best = {"loss": math.inf, "state": copy.deepcopy(net.state_dict())}
    minimize(loss_and_gradient, x0, jac=True, method="L-BFGS-B",
             bounds=Bounds(lower, upper),
             options={"maxfun": max(1, evaluations), "maxiter": max(1, evaluations)})
    net.load_state_dict(best["state"])
    return TrainingResult(gain_network=net, best_loss=float(best["loss"]),
                          final_loss=history[-1]["loss"] if history else math.nan,
                          wall_time_s=time.perf_counter() - start, history=history)
