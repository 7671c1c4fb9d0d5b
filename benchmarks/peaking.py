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
High-gain peaking and the saturation of the estimate (``observer.estimate_lower/upper``).

For every system whose configuration file sets a saturation box, the shipped model (the
kept rung of ``docs/ablation``) and the tuned baselines with the same RK4 model (their
parameters from ``docs/ablation/<system>/baselines_rk4.json.gz``) run on the ablation's
test sets (fine truth, 50 conditions in the training box and 50 outside it), once without
saturation (as the ablation scored them) and once with the configuration's box. Per
method and set: RMSE after the transient, median settling time, diverged runs and the
largest ``|x̂_i|`` of any run: how far each method peaks, and what the box changes.

    .venv/bin/python benchmarks/peaking.py [--systems sin_cos_oscillator ...] \
        [--out docs/benchmarks]

Writes ``peaking.json`` and ``peaking.png`` (per system, the largest ``|x̂_i - x_i|`` over
the out-of-domain runs against time, for the shipped model with and without the box).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from _machine import machine, save_figure

from nn_smo_ros.results_file import dump_json, load_json

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))  # the research bench (experiments/) runs from the checkout
METHODS = ("nn", "high_gain", "ekf", "ukf")
SETS = ("in_domain", "out_of_domain")


def run_system(variant, trajectories: int):
    """Figures of one system, and the shipped model's error envelopes for the figure."""
    from experiments.ablation import (ablation_sets, chosen_rung, headline_of, load_records,
                                      model_baselines_path, rung_config)
    from experiments.reproduction import variant_config
    from nn_smo_ros.config import load_config, resolve_share_file
    from nn_smo_ros.core.model_file import load_model
    from nn_smo_ros.evaluation import make_estimator, run_method

    shipped = load_config(resolve_share_file(variant.config, "config"))
    box = {k: list(shipped[k]) for k in ("observer.estimate_lower", "observer.estimate_upper")}
    box["observer.estimate_saturation"] = True  # the rung's configuration may turn it off
    base = variant_config(variant, "fine_truth")
    rung = chosen_rung(load_records(REPO / "docs/ablation", variant))["rung"]
    cfg = rung_config(base, rung)
    # The configuration's gain network (the kept rung; its own model is the Riccati gain).
    name = Path(shipped.observer.model).name
    module, _ = load_model(resolve_share_file(f"gain_network/{name}", "models"))
    params = load_json(model_baselines_path(REPO / "docs/ablation", variant, "rk4"))["params"]
    sets = ablation_sets(base, trajectories, 20)
    rows, envelopes = [], {}
    for saturated in (False, True):
        run_cfg = cfg.with_overrides(box) if saturated else cfg
        for method in METHODS:
            est = make_estimator(run_cfg, method, params.get(method, {}),
                                 module if method == "nn" else None)
            row = {"method": "ours" if method == "nn" else f"{method}, rk4 model",
                   "saturated": saturated}
            for name in SETS:
                truth = sets[name].trajectories.x.numpy()
                start = time.perf_counter()
                xhat, metrics = run_method(run_cfg, est, sets[name])
                h = headline_of(metrics)
                row[name] = {"rmse_after_transient": h["rmse_after_transient"],
                             "convergence_time_s": h["convergence_time_s"],
                             "diverged": h["diverged"],
                             "max_abs_estimate": float(np.nanmax(np.abs(xhat))),
                             "seconds": round(time.perf_counter() - start, 2)}
                if method == "nn" and name == "out_of_domain":
                    err = np.abs(xhat - truth).max(axis=-1)  # (B, N) per-run sup over states
                    envelopes[saturated] = (sets[name].trajectories.t.numpy(),
                                            np.nanmax(err, axis=0))
            rows.append(row)
            print(f"{variant.key:20s} {row['method']:20s} {'box' if saturated else 'free':4s} " +
                  "  ".join(f"{n}: {row[n]['rmse_after_transient']:.3e} / "
                            f"{row[n]['convergence_time_s']:.2f} s / "
                            f"{row[n]['diverged']} div / max|x̂| {row[n]['max_abs_estimate']:.3g}"
                            for n in SETS), flush=True)
    return {"system": variant.key, "title": variant.title, "rung": rung, **box,
            "rows": rows}, envelopes


def main(argv=None) -> int:
    from experiments.reproduction import VARIANTS
    from nn_smo_ros.config import load_config, resolve_share_file

    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--systems", nargs="*", default=None,
                    help="variant keys (default: every one whose configuration sets a box)")
    ap.add_argument("--trajectories", type=int, default=50, help="test conditions per set")
    ap.add_argument(
        "--out", type=Path, default=Path("benchmark_output"),
        help="where the JSON and the figures go (docs/benchmarks: the committed ones)")
    args = ap.parse_args(argv)
    chosen = [v for v in VARIANTS
              if (args.systems is None or v.key in args.systems)
              and load_config(resolve_share_file(v.config, "config")).observer.estimate_lower]
    if not chosen:
        ap.error("no chosen system's configuration sets observer.estimate_lower/upper")
    results, envelopes = [], {}
    for variant in chosen:
        result, env = run_system(variant, args.trajectories)
        results.append(result)
        envelopes[variant.title] = env
    args.out.mkdir(parents=True, exist_ok=True)
    dump_json({"machine": machine(), "trajectories": args.trajectories, "systems": results},
              args.out / "peaking.json")

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(len(envelopes), 1, figsize=(8, 2.6 * len(envelopes)), squeeze=False)
    for ax, (title, env) in zip(axes[:, 0], envelopes.items()):
        for saturated, style in ((False, "-"), (True, "--")):
            t, e = env[saturated]
            ax.semilogy(t, np.maximum(e, 1e-16), style,
                        label="ours, saturated to the box" if saturated else "ours, no saturation")
        ax.set_ylabel("max |x̂ᵢ − xᵢ|")
        ax.grid(True, which="both", alpha=0.3)
        ax.set_xlim(0, min(t[-1], 5.0))
        if ax is not axes[-1, 0]:
            ax.legend(fontsize=8)
            ax.set_title(title, fontsize=9)
    axes[-1, 0].set_xlabel("t (s)")
    save_figure(fig, axes[-1, 0], args.out / "peaking.png",
                f"{list(envelopes)[-1]}\n(worst of the out-of-domain runs, first 5 s)")
    print(f"wrote {args.out / 'peaking.json'} and {args.out / 'peaking.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
