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
Figures that users look at rather than read: trajectories, errors over time, loss curves.

Uses matplotlib's non-interactive Agg backend, so it works on machines with no display.
"""
from __future__ import annotations

from pathlib import Path
from typing import Dict, List, Sequence

import numpy as np


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _drawable(values: np.ndarray, limit: float = 1e12) -> np.ndarray:
    """
    Return the values with the non-finite and the absurd (a diverged estimate) as NaN.

    Matplotlib leaves NaN out, so that one blown-up run cannot break a figure's axes.
    """
    values = np.asarray(values, dtype=np.float64)
    return np.where(np.isfinite(values) & (np.abs(values) < limit), values, np.nan)


#: The figures' resolution (dots per inch) and palette, for every figure the tools draw,
#: the benchmarks' included: an 8 × 4 in figure is 640 × 320 pixels, its legend's 7-point
#: text still legible; the lines' dozen colours and their anti-aliased edges fit 64
#: colours. Against 110 dpi and 256 colours, the reproduction's figures are 0.58 of the size.
FIGURE_DPI, FIGURE_COLOURS = 80, 64


def write_png(fig, path: Path, dpi: int = FIGURE_DPI) -> Path:
    """
    Save ``fig`` as a :data:`FIGURE_COLOURS`-colour palette PNG at ``path`` (folders created).

    Line plots use a few dozen colours: the palette keeps them exactly and anti-aliased
    edges nearly so, at a fraction of the size of matplotlib's RGBA PNG, and the
    conversion is deterministic, so a figure drawn again is the same file.
    """
    import io

    from PIL import Image
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi)
    image = Image.open(buffer)
    image.load()
    compress_png_image(image).save(path, format="PNG", optimize=True)
    return path


def compress_png_image(image):
    """Convert a PIL image (RGBA as matplotlib writes it) to its palette version."""
    from PIL import Image
    return image.convert("RGBA").quantize(colors=FIGURE_COLOURS,
                                          method=Image.Quantize.FASTOCTREE)


def _save(plt, fig, path: Path) -> Path:
    if fig.get_layout_engine() is None:  # a figure with its own layout keeps it
        fig.tight_layout()
    path = write_png(fig, path)
    plt.close(fig)
    return path


def plot_estimates(t: np.ndarray, x_true: np.ndarray, x_hat, state_names: Sequence[str],
                   path: Path, title: str = "", measured: Sequence[str] = ()) -> Path:
    """
    Plot true vs estimated states (left) and the absolute error over time (right, log scale).

    ``t`` (N,), ``x_true`` (N, n) for one trajectory; ``x_hat`` (N, n), or a dict
    label -> (N, n) to draw several observers' estimates of the same run.
    """
    plt = _pyplot()
    estimates = {k: _drawable(v) for k, v in
                 (x_hat if isinstance(x_hat, dict) else {"estimate": x_hat}).items()}
    n = x_true.shape[1]
    fig, axes = plt.subplots(n, 2, figsize=(11, 2.4 * n + 0.6), sharex=True, squeeze=False)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, name in enumerate(state_names):
        axes[i, 0].plot(t, x_true[:, i], color="k", lw=1.8, label="true")
        for j, (label, xh) in enumerate(estimates.items()):
            colour = "tab:red" if len(estimates) == 1 else colours[j % len(colours)]
            axes[i, 0].plot(t, xh[:, i], color=colour, lw=1.1, ls="--", label=label)
            axes[i, 1].semilogy(t, np.maximum(np.abs(x_true[:, i] - xh[:, i]), 1e-12),
                                color="tab:blue" if len(estimates) == 1 else colour, lw=1.0,
                                label=label)
        axes[i, 0].set_ylabel(name + (" (measured)" if name in measured else ""))
        axes[i, 1].set_ylabel(f"|{name} - {name}_hat|")
        axes[i, 0].grid(alpha=0.3)
        axes[i, 1].grid(alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize=7, ncol=2 if len(estimates) > 3 else 1)
    axes[0, 0].set_title("true vs estimated state")
    axes[0, 1].set_title("absolute error")
    axes[-1, 0].set_xlabel("t (s)")
    axes[-1, 1].set_xlabel("t (s)")
    if title:
        fig.suptitle(title)
    return _save(plt, fig, path)


def plot_error_band(t: np.ndarray, x_true: np.ndarray, x_hat: np.ndarray, path: Path,
                    title: str = "") -> Path:
    """
    Error norm over time across many trajectories: median and 10-90 % band (log scale).

    ``x_true``, ``x_hat``: (B, N, n).
    """
    plt = _pyplot()
    norm = _drawable(np.linalg.norm(x_true - _drawable(x_hat), axis=-1))
    fig, ax = plt.subplots(figsize=(7, 3.6))
    lo, med, hi = np.nanpercentile(norm, [10, 50, 90], axis=0)
    ax.fill_between(t, np.maximum(lo, 1e-12), np.maximum(hi, 1e-12), alpha=0.3,
                    label="10-90 % of trajectories")
    ax.semilogy(t, np.maximum(med, 1e-12), lw=1.5, label="median")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("||x - x_hat||")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title or f"estimation error over {norm.shape[0]} trajectories")
    return _save(plt, fig, path)


def plot_method_errors(t: np.ndarray, errors: Dict[str, np.ndarray], path: Path,
                       title: str = "") -> Path:
    """
    Median error norm over time of several methods on the same conditions (log scale).

    ``errors``: method -> (B, N) error norms (NaN rows: diverged runs, left out).
    """
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 4))
    for method, norm in errors.items():
        norm = _drawable(norm)
        rows = norm[np.isfinite(norm).all(axis=1)]
        if rows.size:
            ax.semilogy(t, np.maximum(np.median(rows, axis=0), 1e-12), lw=1.3,
                        label=f"{method} ({rows.shape[0]}/{norm.shape[0]} runs)")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("median ||x - x_hat||")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    ax.set_title(title)
    return _save(plt, fig, path)


def plot_scorecard(t: np.ndarray, innovations: Dict[str, np.ndarray],
                   predictions: Dict[str, np.ndarray], steps: int, path: Path,
                   title: str = "") -> Path:
    """
    Draw the state-free scorecard of several estimators on one recording.

    ``innovations``: name -> (N, m) one-step output prediction errors; ``predictions``:
    name -> (N - steps, m) ``steps``-ahead ones (the first output of each is drawn).
    """
    plt = _pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    for name, e in innovations.items():
        axes[0].plot(t[:len(e)], _drawable(e[:, 0]), lw=0.8, label=name)
    for name, e in predictions.items():
        axes[1].plot(t[:len(e)], _drawable(e[:, 0]), lw=0.8, label=name)
    axes[0].set_ylabel("innovation y - ŷ")
    axes[1].set_ylabel(f"{steps}-step prediction error")
    axes[1].set_xlabel("t (s)")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[0].set_title(title)
    return _save(plt, fig, path)


def plot_loss_curve(history: List[Dict[str, float]], path: Path, title: str = "") -> Path:
    """Training loss and its terms against the iteration (log scale)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 3.6))
    steps = [h["step"] for h in history]
    for key, style in (("loss", "-"), ("mse_y", "--"), ("mse_d", ":"), ("val_loss", "-.")):
        values = [h.get(key) for h in history]
        if any(v is not None for v in values):
            ax.semilogy(steps, [np.nan if v is None else max(v, 1e-16) for v in values], style,
                        label=key)
    lbfgs = [h["step"] for h in history if h.get("phase") == "lbfgs"]
    if lbfgs:
        ax.axvline(lbfgs[0] - 0.5, color="grey", lw=0.8)
        ax.text(lbfgs[0], ax.get_ylim()[1], " L-BFGS", va="top", fontsize=8, color="grey")
    ax.set_xlabel("iteration")
    ax.set_ylabel("loss")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title or "training loss")
    return _save(plt, fig, path)


def save_history_csv(history: List[Dict[str, float]], path: Path) -> Path:
    """Save the loss history as CSV (one row per logged iteration)."""
    keys: List[str] = []
    for h in history:
        keys += [k for k in h if k not in keys]
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w") as f:
        f.write(",".join(keys) + "\n")
        for h in history:
            f.write(",".join(str(h.get(k, "")) for k in keys) + "\n")
    return path


def plot_ratio_grid(ratios: Dict[str, np.ndarray], rows: Sequence[str], columns: Sequence[str],
                    path: Path, title: str = "") -> Path:
    """
    Draw tables of ratios as colour grids, one panel per table (log colour scale).

    ``ratios``: panel title -> (len(rows), len(columns)) ratios, e.g. an observer's RMSE
    over the best baseline's: below 1 (blue) it is better, above (red) worse; NaN is grey.
    Each cell is labelled with its ratio.
    """
    plt = _pyplot()
    from matplotlib.colors import LogNorm
    fig, axes = plt.subplots(1, len(ratios), figsize=(4.2 * len(ratios) + 1.5,
                                                      0.42 * len(rows) + 2.2), squeeze=False,
                             layout="constrained")
    norm = LogNorm(vmin=1e-2, vmax=1e2)
    for ax, (name, grid) in zip(axes[0], ratios.items()):
        shown = np.clip(np.where(np.isfinite(grid), grid, np.nan), 1e-2, 1e2)
        image = ax.imshow(np.ma.masked_invalid(shown), cmap="coolwarm", norm=norm,
                          aspect="auto")
        for (i, j), value in np.ndenumerate(grid):
            ax.text(j, i, "—" if not np.isfinite(value) else f"{value:.2g}", ha="center",
                    va="center", fontsize=6)
        ax.set_xticks(range(len(columns)), columns, rotation=45, ha="right", fontsize=7)
        ax.set_yticks(range(len(rows)), rows if ax is axes[0][0] else [""] * len(rows),
                      fontsize=7)
        ax.set_title(name, fontsize=9)
    fig.colorbar(image, ax=axes[0].tolist(), shrink=0.8, label="ratio (log scale)")
    fig.suptitle(title, fontsize=10)
    return _save(plt, fig, path)
