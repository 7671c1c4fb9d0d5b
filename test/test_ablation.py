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

"""The ablation ladder of issue 6: rungs, scoring, choice on validation, the report, shipping."""
import json
import math
from pathlib import Path

import numpy as np
import pytest

from experiments.ablation import (BASELINES, LADDER, ablation_sets, chosen_rung,
                                  model_baselines_path, outcome, rung_config, rung_overrides,
                                  rung_settings, run_rung, section, selection_score, ship,
                                  verdict)
from experiments.reproduction import PAPER_MODELS, Variant, variant_by_key, variant_config
from nn_smo_ros.config import ConfigError
from nn_smo_ros.results_file import dump_json, load_json

REPO = Path(__file__).resolve().parent.parent


def test_each_rung_adds_its_change_to_its_parent():
    keys = [r.key for r in LADDER]
    assert keys[0] == "paper" and rung_overrides("paper") == {}
    for rung in LADDER[1:]:
        assert rung.parent in keys[:keys.index(rung.key)]
        assert rung_overrides(rung.key) == {**rung_overrides(rung.parent), **rung.overrides}
    assert rung_overrides("no_smc")["observer.mode"] == "nn"
    assert "t" not in rung_overrides("no_smc")["gain_network.features"]


def test_wide_boxes_double_the_training_box_and_leave_the_test_box_alone():
    base = variant_config(variant_by_key("reverse_duffing"), "fine_truth")
    wide = rung_config(base, "wide_ics")
    (lo, hi), (wlo, whi) = base.ic_box("x0"), wide.ic_box("x0")
    np.testing.assert_allclose(np.subtract(whi, wlo), 2 * np.subtract(hi, lo))
    np.testing.assert_allclose(np.add(whi, wlo), np.add(hi, lo))
    tank = variant_config(variant_by_key("three_tank_exp1"), "fine_truth")
    assert min(rung_settings(tank, "wide_ics")["training.x0_low"]) >= 0.0  # levels stay >= 0
    assert "training.wide_boxes" not in rung_settings(base, "wide_ics")


def test_the_prediction_horizon_scales_with_the_systems_transient():
    for key, horizon in (("reverse_duffing", 0.5), ("three_tank_exp1", 6.0)):
        base = variant_config(variant_by_key(key), "fine_truth")
        settings = rung_config(base, "ahead").training_settings()
        assert settings.ahead_steps == round(horizon / base["simulation.dt"])
        assert settings.ahead_weight == 1.0
    assert variant_config(variant_by_key("reverse_duffing"), "paper").training_settings() \
        .ahead_steps == 0


def _h(rmse, settling=1.0, diverged=0):
    return {"rmse_after_transient": rmse, "rmse_after_transient_std": 0.0,
            "mse_after_transient": rmse ** 2, "convergence_time_s": settling,
            "settled_fraction": 1.0, "diverged": diverged, "trajectories": 50}


def test_selection_is_on_validation_and_a_diverged_validation_run_disqualifies():
    assert selection_score({"validation": _h(1e-3), "validation_out": _h(3e-3)}) == \
        pytest.approx(2e-3)
    assert selection_score({"validation": _h(1e-6), "validation_out": _h(1e-6, diverged=1)}) \
        == math.inf

    def rec(name, *validation):
        sets = dict(zip(("validation", "validation_out"), validation))
        return {"rung": name, "sets": sets, "validation_score": selection_score(sets)}
    records = [rec("a", _h(2.0), _h(2.0)), rec("b", _h(1.0), _h(1.0)),
               rec("c", _h(0.1), _h(0.1, diverged=1))]
    assert chosen_rung(records)["rung"] == "b"
    # Every rung diverged somewhere: the fewest diverged validation runs wins.
    records = [rec("a", _h(float("nan"), diverged=20), _h(float("nan"), diverged=20)),
               rec("b", _h(0.5), _h(0.3, diverged=6)), rec("c", _h(0.2, diverged=3), _h(0.1))]
    assert chosen_rung(records)["rung"] == "c"


def test_a_win_needs_lower_rmse_faster_settling_and_no_divergence_against_the_most_reliable_best():
    baselines = {"ekf": {"in_domain": _h(1e-3, 2.0)}, "ukf": {"in_domain": _h(2e-3, 0.5)},
                 "smc": {"in_domain": _h(float("nan"))}}
    v = verdict({"in_domain": _h(5e-4, 1.5)}, baselines, "in_domain")
    assert v["best"] == "ekf" and v["wins"] and v["ratio"] == pytest.approx(0.5)
    assert not verdict({"in_domain": _h(5e-4, 2.5)}, baselines, "in_domain")["wins"]  # slower
    assert not verdict({"in_domain": _h(5e-4, 1.5, diverged=1)}, baselines, "in_domain")["wins"]
    assert not verdict({"in_domain": _h(2e-3, 0.1)}, baselines, "in_domain")["wins"]
    # A baseline that diverged on some runs is not the best, whatever its error on the rest.
    baselines["high_gain"] = {"in_domain": _h(1e-9, 0.3, diverged=14)}
    v = verdict({"in_domain": _h(5e-4, 1.5)}, baselines, "in_domain")
    assert v["best"] == "ekf" and v["wins"]
    baselines["ekf"]["in_domain"] = _h(1e-3, 2.0, diverged=1)
    assert verdict({"in_domain": _h(5e-4, 1.5)}, baselines, "in_domain")["best"] == "ukf"


@pytest.mark.slow
def test_rungs_are_trained_scored_resumed_reported_and_shipped(tmp_path):
    variant = variant_by_key("reverse_duffing")
    base = variant_config(variant, "fine_truth", quick=True)  # a few steps, not results
    sets = ablation_sets(base, trajectories=3, validation=2)
    assert set(sets) == {"in_domain", "out_of_domain", "named", "validation", "validation_out"}
    out, models = tmp_path / "ablation", tmp_path / "models"
    records = [run_rung(variant, key, sets, base, models, REPO / PAPER_MODELS, out)
               for key in ("paper", "state_features", "ahead", "rk4_model")]
    for rec in records:
        assert set(rec["sets"]) == set(sets)
        for h in rec["sets"].values():
            assert h["trajectories"] in (1, 2, 3)
        assert load_json(out / variant.key / f"{rec['rung']}.json.gz") == \
            json.loads(json.dumps(rec, default=float))
    assert records[0]["trained_s"] is None and records[2]["mode"] == "nn"
    assert [r["integrator"] for r in records] == ["euler", "euler", "euler", "rk4"]
    # The RK4-model rung faces baselines tuned again with the RK4 model, on the same sets.
    tuned = load_json(model_baselines_path(out, variant, "rk4"))
    assert tuned["integrator"] == "rk4" and set(tuned["methods"]) == set(BASELINES)
    assert set(tuned["methods"]["ekf"]) == set(sets) - {"validation"}
    trained = Path(records[2]["model"])
    assert trained.parent == models / "ahead" and trained.is_file()
    stamp = (out / variant.key / "ahead.json.gz").stat().st_mtime_ns
    assert run_rung(variant, "ahead", sets, base, models, REPO / PAPER_MODELS, out) == records[2]
    assert (out / variant.key / "ahead.json.gz").stat().st_mtime_ns == stamp  # not run again
    # Rescoring scores the saved model again (new file), trains nothing, keeps the
    # training figures, and gives the same scores on the same sets.
    model_stamp = trained.stat().st_mtime_ns
    again = run_rung(variant, "ahead", sets, base, models, REPO / PAPER_MODELS, out, rescore=True)
    assert (out / variant.key / "ahead.json.gz").stat().st_mtime_ns != stamp
    assert trained.stat().st_mtime_ns == model_stamp
    assert again["trained_s"] == records[2]["trained_s"] and again["sets"] == records[2]["sets"]
    stale = load_json(out / variant.key / "state_features.json.gz")
    stale["overrides"] = {"gain_network.features": ["y"]}  # scored with other settings
    dump_json(stale, out / variant.key / "state_features.json.gz")
    again = run_rung(variant, "state_features", sets, base, models, REPO / PAPER_MODELS, out)
    assert again["overrides"] == {"gain_network.features": ["u", "y", "s", "xhat"]}

    # The report, against baseline results in the comparison's JSON format.
    metrics = {"windows": {"whole": {"rmse": {"overall": {"mean": 1.0, "std": 0.0}},
                                     "mse": {"overall": {"mean": 1.0, "std": 0.0}},
                                     "mae": {"overall": {"mean": 1.0, "std": 0.0}}}},
               "convergence_time": {"median": 9.0, "settled_fraction": 0.5},
               "diverged": 0, "trajectories": 3}
    comparison = tmp_path / "reverse_duffing.json"
    comparison.write_text(json.dumps({"methods": {"ekf": {"metrics": {
        s: metrics for s in ("in_domain", "out_of_domain", "named")}}}}))
    done = outcome(variant, records, comparison, out)
    assert set(done.baselines) == {"ekf"} | {f"{m}, rk4 model" for m in BASELINES}
    lines = "\n".join(section([done], "docs/fine_truth", "python -m experiments.ablate"))
    assert f"`{done.chosen['rung']}` **(kept)**" in lines
    assert "| ekf |" in lines and "| ekf, rk4 model |" in lines
    assert "Variants won on both sets:" in lines
    model_baselines_path(out, variant, "rk4").unlink()
    with pytest.raises(ConfigError, match="no baselines were tuned with it"):
        outcome(variant, records, comparison, out)

    # Shipping refuses a configuration file that does not carry the kept rung's settings,
    # before anything is written; with them, it copies the model and documents it.
    def config(features, mode, ahead=0.5, integrator="euler"):
        path = tmp_path / f"rd_{mode}_{ahead}_{integrator}.yaml"
        observer = f", integrator: {integrator}" if integrator else ""
        path.write_text("/**:\n  ros__parameters:\n"
                        "    plant: {name: reverse_duffing, output: x1}\n"
                        "    simulation: {dt: 0.01}\n"
                        "    observer: {model: reverse_duffing_x1.pt, mode: %s%s}\n"
                        "    gain_network: {features: %s}\n"
                        "    training: {ahead_horizon: %s}\n"
                        % (mode, observer, json.dumps(features), ahead))
        return Variant("rd", str(path), "rd")
    with pytest.raises(ConfigError, match="gain_network.features"):
        ship(config(["t", "y"], "nn"), records[2], tmp_path / "shipped")
    with pytest.raises(ConfigError, match="training.ahead_horizon"):
        ship(config(["u", "y", "s", "xhat"], "nn", 0.0), records[2], tmp_path / "shipped")
    assert not (tmp_path / "shipped").exists()
    # The mode, SMC gains and integrator travel in the model file: a configuration that runs
    # the learned Riccati gain on RK4 (as the shipped ones do) ships the gain network as it
    # was trained, and documents it so.
    target = ship(config(["u", "y", "s", "xhat"], "riccati", integrator="rk4"), records[2],
                  tmp_path / "shipped")
    assert target.read_bytes() == trained.read_bytes()
    doc = json.loads((tmp_path / "shipped" / "reverse_duffing_x1_eval.json").read_text())
    assert doc["metrics"]["trajectories"] == 50 and "rmse_after_transient" in doc["headline"]
    as_trained = ship(config(["u", "y", "s", "xhat"], "nn"), records[2], tmp_path / "again")
    assert json.loads((tmp_path / "again" / "reverse_duffing_x1_eval.json").read_text()) == doc
    assert as_trained.read_bytes() == trained.read_bytes()


def test_the_goal_check_with_the_saturation_box_reads_the_peaking_benchmark():
    """
    Check that benchmarks/peaking.py's JSON gives the goal check again with every method boxed.

    The best baseline is found by the same rule (fewest diverged, then lowest RMSE).
    """
    def row(method, saturated, rmse, settling, diverged):
        h = {"rmse_after_transient": rmse, "convergence_time_s": settling, "diverged": diverged,
             "max_abs_estimate": 1.0}
        return {"method": method, "saturated": saturated, "in_domain": h, "out_of_domain": h}

    peaking = {"systems": [{
        "title": "7: reverse Duffing", "observer.estimate_lower": [-5.0, -4.0],
        "observer.estimate_upper": [5.0, 4.0], "rows": [
            row("ours", False, 9.0, 9.0, 3),          # unboxed rows are not used
            row("ours", True, 1e-9, 0.8, 0),
            row("high_gain, rk4 model", True, 3e-9, 1.1, 0),
            row("ukf, rk4 model", True, 1e-10, 0.1, 1),  # lower, but diverged once
        ]}]}
    lines = "\n".join(section([], "docs/fine_truth", "python -m experiments.ablate", peaking))
    assert "#### With the estimate saturated to the shipped box" in lines
    table_row = next(line for line in lines.splitlines()
                     if line.startswith("| 7: reverse Duffing"))
    assert "[-5.0, -4.0] … [5.0, 4.0]" in table_row
    assert "| high_gain, rk4 model / high_gain, rk4 model |" in table_row
    assert table_row.endswith("| yes / yes |")
    assert "with the estimate saturated" not in "\n".join(section([], "d", "c")).lower()
