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
Estimation metrics: MAE, RMSE, MSE, SMAPE and convergence (settling) time.

All functions take numpy arrays ``x_true``, ``x_hat`` of shape ``(B, N, n)`` (trajectories,
time samples, state components) and times ``t`` of shape ``(N,)`` in seconds. Errors are
reported per component and overall, over the whole horizon and after a transient, as
the mean and standard deviation over trajectories.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Dict, Mapping, Sequence

import numpy as np

#: SMAPE denominator floor: where both the state and its estimate are within this of
#: zero the relative error is meaningless, and the floor keeps it finite.
SMAPE_FLOOR = 1e-8


def convergence_time(t: np.ndarray, error_norm: np.ndarray, threshold: float) -> np.ndarray:
    """
    First time after which ``error_norm`` stays below ``threshold`` to the end.

    ``error_norm`` ``(B, N)``; returns ``(B,)`` seconds, ``inf`` where the error does not
    settle (it ends above the threshold), ``t[0]`` where it is below it throughout.
    """
    above = error_norm >= threshold
    result = np.full(error_norm.shape[0], np.inf)
    for i, row in enumerate(above):
        if not row[-1]:
            idx = np.flatnonzero(row)
            result[i] = t[0] if idx.size == 0 else t[min(idx[-1] + 1, len(t) - 1)]
    return result


def _per_trajectory(err: np.ndarray, x_true: np.ndarray,
                    x_hat: np.ndarray) -> Dict[str, np.ndarray]:
    """Per trajectory and component (B, n) errors, and per trajectory overall (B,)."""
    abs_err = np.abs(err)
    sq = err ** 2
    smape_terms = 100.0 * abs_err / np.maximum((np.abs(x_true) + np.abs(x_hat)) / 2.0, SMAPE_FLOOR)
    out = {
        "mae": abs_err.mean(1), "mse": sq.mean(1), "rmse": np.sqrt(sq.mean(1)),
        "smape": smape_terms.mean(1),
    }
    out_overall = {
        "mae": abs_err.mean((1, 2)), "mse": sq.mean((1, 2)), "rmse": np.sqrt(sq.mean((1, 2))),
        "smape": smape_terms.mean((1, 2)),
    }
    return {**{f"{k}_component": v for k, v in out.items()}, **out_overall}


def estimation_metrics(t: np.ndarray, x_true: np.ndarray, x_hat: np.ndarray,
                       state_names: Sequence[str], transient: float = 0.0,
                       threshold: float = 0.05) -> Dict[str, object]:
    """
    Metrics of an estimate against the truth.

    Parameters
    ----------
    t : (N,) s
        Sample times.
    x_true, x_hat : (B, N, n)
        True and estimated states.
    state_names : n names
        For the per-component metrics.
    transient : s
        The 'after_transient' window is ``t >= t[0] + transient``.
    threshold : float
        Error-norm bound for the convergence time (state units).

    Returns
    -------
    dict with ``windows`` -> {'whole', 'after_transient'} -> metric -> {'overall':
    {'mean', 'std'}, 'per_component': {name: {'mean', 'std'}}}, plus
    ``convergence_time`` {'mean', 'std', 'median', 'settled_fraction', 'values'},
    ``diverged`` (count of non-finite estimates), and the settings used.

    """
    x_true = np.asarray(x_true, dtype=np.float64)
    x_hat = np.asarray(x_hat, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    if x_true.shape != x_hat.shape or x_true.ndim != 3 or x_true.shape[1] != t.shape[0]:
        raise ValueError(f"metrics need x_true and x_hat of shape (B, N, n) with N = len(t); got "
                         f"{x_true.shape}, {x_hat.shape} and t {t.shape}")
    if len(state_names) != x_true.shape[2]:
        raise ValueError(f"{len(state_names)} state names for {x_true.shape[2]} components")
    finite = np.isfinite(x_hat).all(axis=(1, 2))
    err = x_true - x_hat
    windows = {"whole": np.ones_like(t, dtype=bool), "after_transient": t >= t[0] + transient}
    result: Dict[str, object] = {"transient_s": transient, "threshold": threshold,
                                 "trajectories": int(x_true.shape[0]),
                                 "diverged": int((~finite).sum()), "windows": {}}
    for wname, mask in windows.items():
        if not mask.any():
            continue
        per = _per_trajectory(err[finite][:, mask], x_true[finite][:, mask],
                              x_hat[finite][:, mask])
        table = {}
        for metric in ("mae", "rmse", "mse", "smape"):
            comp = per[f"{metric}_component"]
            table[metric] = {
                "overall": {"mean": float(np.mean(per[metric])) if per[metric].size else np.nan,
                            "std": float(np.std(per[metric])) if per[metric].size else np.nan},
                "per_component": {
                    name: {"mean": float(np.mean(comp[:, i])) if comp.size else np.nan,
                           "std": float(np.std(comp[:, i])) if comp.size else np.nan}
                    for i, name in enumerate(state_names)},
            }
        result["windows"][wname] = table
    # A non-finite error counts as never settled.
    err_norm = np.linalg.norm(np.nan_to_num(err, nan=np.inf, posinf=np.inf, neginf=np.inf),
                              axis=-1)
    settle = convergence_time(t, err_norm, threshold)
    settled = np.isfinite(settle)
    result["convergence_time"] = {
        "values": settle.tolist(),
        "settled_fraction": float(settled.mean()),
        "mean": float(settle[settled].mean()) if settled.any() else float("inf"),
        "std": float(settle[settled].std()) if settled.any() else float("nan"),
        "median": float(np.median(settle)),
    }
    return result


@dataclass(frozen=True)
class Headline:
    """
    The figures worth reporting of one test set's :func:`estimation_metrics`.

    RMSE, MSE and MAE are means over the non-diverged runs of each run's error over all
    states (state units; MSE in their squares), with the standard deviation over runs;
    "after the transient" is the window ``t >= t0 + transient`` (the whole run where that
    window is empty). ``convergence_time_s`` is the median settling time (s; inf when most
    runs never settle), ``settled_fraction`` the share of runs that settled, ``diverged`` the
    runs with a non-finite estimate, of ``trajectories``. Every report of the package and of
    the bench reads these, under these names.
    """

    rmse_whole: float
    rmse_whole_std: float
    rmse_after_transient: float
    rmse_after_transient_std: float
    mse_after_transient: float
    mse_after_transient_std: float
    mae_after_transient: float
    convergence_time_s: float
    settled_fraction: float
    diverged: int
    trajectories: int

    @classmethod
    def of(cls, metrics: Mapping[str, Any]) -> "Headline":
        """Read the headline of an :func:`estimation_metrics` result."""
        whole = metrics["windows"]["whole"]
        after = metrics["windows"].get("after_transient", whole)
        conv = metrics["convergence_time"]
        return cls(
            rmse_whole=whole["rmse"]["overall"]["mean"],
            rmse_whole_std=whole["rmse"]["overall"]["std"],
            rmse_after_transient=after["rmse"]["overall"]["mean"],
            rmse_after_transient_std=after["rmse"]["overall"]["std"],
            mse_after_transient=after["mse"]["overall"]["mean"],
            mse_after_transient_std=after["mse"]["overall"]["std"],
            mae_after_transient=after["mae"]["overall"]["mean"],
            convergence_time_s=conv["median"], settled_fraction=conv["settled_fraction"],
            diverged=int(metrics["diverged"]), trajectories=int(metrics["trajectories"]))

    def score(self) -> float:
        """Return the tuning objective: RMSE after the transient, inf if any run diverged."""
        value = self.rmse_after_transient
        return float(value) if not self.diverged and math.isfinite(value) else math.inf

    def as_dict(self, *keys: str) -> Dict[str, Any]:
        """Return the fields named by ``keys`` (all of them by default) as a dict."""
        values = asdict(self)
        return {k: values[k] for k in keys} if keys else values
