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
The reproduction pipeline end to end, on tiny budgets.

As ``python -m experiments.reproduce --quick`` runs it.
"""
import math
import subprocess
import sys
from pathlib import Path

import pytest

from nn_smo_ros.config import load_config
from nn_smo_ros.results_file import dump_json, load_json
from experiments.reproduction import VARIANTS, paper_readings, variant_by_key, variant_config

REPO = Path(__file__).resolve().parent.parent


def test_every_variant_of_the_paper_is_listed_with_an_existing_config():
    keys = [v.key for v in VARIANTS]
    # systems 1-7, with 3, 6 and 7 in two variants, and Rössler also at the paper's dt
    assert len(keys) == len(set(keys)) == 11
    plants = {load_config(REPO / "config" / v.config).plant.name for v in VARIANTS}
    assert len(plants) == 7
    assert variant_by_key("reverse_duffing").paper["mse"] == 2.226e-6
    with pytest.raises(ValueError, match="choose from"):
        variant_by_key("lorenz")


@pytest.mark.slow
def test_quick_pipeline_writes_every_report_and_leaves_the_shipped_models_alone(tmp_path):
    shipped = {p: p.stat().st_mtime_ns for p in (REPO / "models").rglob("*.pt")}
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "experiments.reproduce", "--quick",
                           "--output", str(out)], cwd=REPO, capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    summary = (out / "results.md").read_text()
    assert "Quick mode" in summary and "## Protocol" in summary and "torch" in summary
    for v in VARIANTS:
        assert f"[{v.title}](results/{v.key}.md)" in summary
        report = (out / "results" / f"{v.key}.md").read_text()
        for name in ("in_domain", "out_of_domain", "named"):
            assert (out / "results" / f"{v.key}_errors_{name}.png").stat().st_size > 1000
        assert (out / "results" / f"{v.key}_trajectory_named.png").stat().st_size > 1000
        data = load_json(out / "results" / f"{v.key}.json.gz")
        assert set(data["methods"]) == {"nn_smc", "nn", "smc", "luenberger", "high_gain", "ekf",
                                        "ukf"}
        for method, entry in data["methods"].items():
            whole = entry["metrics"]["in_domain"]["windows"]["whole"]["rmse"]["overall"]["mean"]
            assert math.isfinite(whole) and whole > 0, (v.key, method)
            assert f"| {method} |" in report
        model = Path(load_config(REPO / "config" / v.config)["observer.model"]).name
        assert (out / "models" / model).is_file()
    # The paper's reverse-Duffing figures are set beside ours.
    assert "Paper: mse 2.226e-06" in summary
    assert ("Closest reading to the paper's MSE 2.226e-06, as the paper's named condition"
            in summary)
    # A run of one variant keeps the others in the summary; --summary-only runs nothing.
    report = out / "results" / "sin_cos_oscillator.md"
    before = report.stat().st_mtime_ns
    for extra in (["--systems", "sin_cos_oscillator"], ["--summary-only"]):
        proc = subprocess.run([sys.executable, "-m", "experiments.reproduce", "--quick",
                               "--output", str(out), *extra], cwd=REPO, capture_output=True,
                              text=True, timeout=600)
        assert proc.returncode == 0, proc.stderr[-3000:]
        again = (out / "results.md").read_text()
        assert all(f"[{v.title}](results/{v.key}.md)" in again for v in VARIANTS)
        assert "Closest reading to the paper's MSE 2.226e-06" in again
    assert report.stat().st_mtime_ns > before
    # --figures-only redraws the saved comparison's figures, tuning nothing: the same files.
    names = [f"sin_cos_oscillator_errors_{name}.png"
             for name in ("in_domain", "out_of_domain", "named")]
    figures = {out / "results" / name: (out / "results" / name).read_bytes()
               for name in names + ["sin_cos_oscillator_trajectory_named.png"]}
    for p in figures:
        p.unlink()
    redraw = [sys.executable, "-m", "experiments.reproduce", "--quick", "--output", str(out),
              "--figures-only", "--systems", "sin_cos_oscillator"]
    proc = subprocess.run(redraw, cwd=REPO, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "sin_cos_oscillator: redrew 4 figures" in proc.stderr
    assert {p: p.read_bytes() for p in figures} == figures
    # A saved method that no longer gives its saved metrics is refused, no figure touched.
    saved = out / "results" / "sin_cos_oscillator.json.gz"
    data = load_json(saved)
    data["methods"]["high_gain"]["params"]["theta"] *= 2.0
    dump_json(data, saved)
    stamps = {p: p.stat().st_mtime_ns for p in figures}
    proc = subprocess.run(redraw, cwd=REPO, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 2
    assert ("method 'high_gain' run again with its saved parameters does not give its saved "
            "metrics") in proc.stderr, proc.stderr[-3000:]
    assert {p: p.stat().st_mtime_ns for p in figures} == stamps
    assert {p: p.stat().st_mtime_ns for p in (REPO / "models").rglob("*.pt")} == shipped


def test_quick_needs_an_output_folder_and_retrain_the_paper_preset():
    proc = subprocess.run([sys.executable, "-m", "experiments.reproduce", "--quick"],
                          cwd=REPO, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "--quick needs --output" in proc.stderr
    proc = subprocess.run([sys.executable, "-m", "experiments.reproduce", "--retrain",
                           "--preset", "fine_truth"], cwd=REPO, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2 and "use it with --preset paper" in proc.stderr


def test_presets_restore_the_paper_set_up_whatever_the_configuration_files_say():
    for v in VARIANTS:
        cfg = variant_config(v, "paper")
        assert cfg["observer.mode"] == "nn_smc" and cfg["training.weight_penalty"] == 1e-3
        assert "t" in cfg["gain_network.features"] and "xhat" not in cfg["gain_network.features"]
        assert cfg.ic_box("x0") == tuple(map(list, cfg.plant.x0_range))
        assert cfg["simulation.integrator"] == "euler" and cfg["simulation.substeps"] == 1
        assert cfg["observer.integrator"] == "euler"  # the paper's model, whatever is shipped
        fine = variant_config(v, "fine_truth")
        assert (fine["simulation.integrator"], fine["simulation.substeps"]) == ("rk4", 10)


def test_paper_readings_cover_truth_noise_and_windows():
    """
    Check that the paper readings cover truth, noise and windows.

    On the shipped reverse-Duffing model: finer truth never makes the late window worse
    than the transient, and the rows span every reading.
    """
    from nn_smo_ros.core.model_file import load_model
    cfg = variant_config(variant_by_key("reverse_duffing_noisy"))
    module, _ = load_model(REPO / "models" / "paper" / Path(cfg["observer.model"]).name)
    rows = paper_readings(cfg, module, count=3)
    readings = {(r["truth"], r["noise_std"]) for r in rows}
    assert readings == {(t, s) for t in ("euler, same dt", "rk4 x10") for s in (0.1, 0.01, 0.0)}
    assert {r["window_from_s"] for r in rows} == {0.0, 2.0, 5.0, 10.0, 15.0}
    for key in readings:
        by_window = {r["window_from_s"]: r["mse"] for r in rows
                     if (r["truth"], r["noise_std"]) == key}
        assert by_window[15.0] < by_window[0.0]  # the transient dominates the whole-horizon MSE
    noisy = [r["mse"] for r in rows if r["noise_std"] == 0.1 and r["window_from_s"] == 10.0]
    clean = [r["mse"] for r in rows if r["noise_std"] == 0.0 and r["window_from_s"] == 10.0]
    assert min(noisy) > max(clean)  # noise of std 0.1 on y shows in the late error


def test_the_summary_shows_the_ablation_goal_check_and_links_its_ladders():
    from experiments.reproduction import ablation_headline
    report = "\n".join(["## Beyond the paper", "", "Regenerated by ...", "", "### Goal check",
                        "", "| system | kept rung |", "|---|---|", "", "#### Saturated", "",
                        "| a |", "", "### 1: Rössler", "", "| rung |", "### 2: harmonic", ""])
    shown = ablation_headline(report)
    assert shown[:12] == report.splitlines()[:12] and "### 1: Rössler" not in shown
    assert shown[-2] == ("Every rung per system, with its settings and scores: "
                         "[ablation/ablation.md](ablation/ablation.md).")
    assert ablation_headline("## Only a heading\n") == ["## Only a heading"]
