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

"""The v2 conditions, the expert-tuned baselines and the v2 report (issue 16)."""
import dataclasses
import json
import math

import numpy as np
import pytest
import torch

from experiments import bar_v2, conditions_v2, results_v2
from experiments.conditions_v2 import (QUICK, VARIANT_BY_NAME, Sizes, make_conditions,
                                       output_spread, read_manifest)
from nn_smo_ros.config import load_config
from nn_smo_ros.core.metrics import Headline
from nn_smo_ros.evaluation import make_estimator, run_method

pytestmark = pytest.mark.unit


def test_conditions_regenerate_to_the_pinned_hashes():
    """One seeded command wrote the manifest; the sets regenerate to its hashes."""
    manifest = read_manifest()
    assert set(manifest["configs"]) == set(conditions_v2.CONFIGS)
    name = "reverse_duffing"
    cfg = load_config(conditions_v2.config_path(name))
    nominal = make_conditions(name, VARIANT_BY_NAME["nominal"], cfg=cfg)
    spread = output_spread(nominal.sets["in_domain"])
    pinned = manifest["configs"][name]
    assert nominal.hashes() == pinned["nominal"]["hashes"]
    noisy = make_conditions(name, VARIANT_BY_NAME["noise_10pct"], spread=spread, cfg=cfg)
    assert noisy.hashes() == pinned["noise_10pct"]["hashes"]
    # 10 % of the output's spread, and the noise is what separates it from the nominal data.
    assert noisy.noise_std == pytest.approx([0.1 * s for s in spread], rel=1e-12)
    residual = noisy.sets["in_domain"].trajectories.y - nominal.sets["in_domain"].trajectories.y
    assert float(residual.std()) == pytest.approx(noisy.noise_std[0], rel=0.02)
    assert torch.equal(noisy.sets["in_domain"].trajectories.x,
                       nominal.sets["in_domain"].trajectories.x)
    # A variant never changes another's sets (they share the noise-free simulation).
    assert nominal.hashes() == pinned["nominal"]["hashes"]
    again = make_conditions(name, VARIANT_BY_NAME["noise_10pct"], spread=spread, cfg=cfg)
    assert again.hashes() == noisy.hashes()
    mismatch = make_conditions(name, VARIANT_BY_NAME["mismatch_minus10"], spread=spread, cfg=cfg)
    assert mismatch.hashes() == pinned["mismatch_minus10"]["hashes"]
    assert mismatch.perturbed == pytest.approx({k: 0.9 * v for k, v in cfg.plant.params.items()})
    assert pinned["mismatch_minus10"]["perturbed"] == pytest.approx(mismatch.perturbed)
    # Same initial conditions, another plant: the truth differs.
    assert torch.equal(mismatch.sets["in_domain"].x0, nominal.sets["in_domain"].x0)
    assert not torch.allclose(mismatch.sets["in_domain"].trajectories.x,
                              nominal.sets["in_domain"].trajectories.x)
    # The training set is the learned observer's own first training conditions.
    from nn_smo_ros.experiment import initial_conditions
    x0, _ = initial_conditions(cfg, cfg["training.trajectories"], cfg["training.seed"],
                               cfg["training.include_default_ic"])
    assert torch.equal(nominal.sets["training"].x0, x0[:conditions_v2.TUNING_COUNT])


def test_the_three_tanks_mismatch_leaves_gravity_alone():
    cfg = load_config(conditions_v2.config_path("three_tank_exp1"))
    truth = conditions_v2.truth_config(cfg, VARIANT_BY_NAME["mismatch_plus10"])
    assert "g" not in truth.truth_params
    assert truth.truth_params["gamma3"] == pytest.approx(1.1 * cfg.plant.params["gamma3"])
    assert truth.truth_plant.params["g"] == cfg.plant.params["g"]


@pytest.fixture(scope="module")
def quick_duffing():
    name = "reverse_duffing"
    cfg = load_config(conditions_v2.config_path(name))
    return cfg, make_conditions(name, VARIANT_BY_NAME["noise_1pct"], QUICK, cfg=cfg)


@pytest.mark.parametrize("method", ["ekf", "high_gain", "constant_gain"])
def test_a_batched_tuning_scores_each_candidate_as_alone(quick_duffing, method):
    """All candidates in one rollout give each the objective it gets run by itself."""
    cfg, conditions = quick_duffing
    base = bar_v2.scoring_config(bar_v2.baseline_config(cfg), conditions)
    params = bar_v2.candidates(base, method)[::7][:4]
    batched = bar_v2.tuning_objectives(base, method, params, conditions, "oracle")
    alone = []
    for p in params:
        estimator = make_estimator(base, "luenberger" if method == "constant_gain" else method,
                                   p)
        score = Headline.of(run_method(base, estimator, conditions.sets["tuning"])[1]).score()
        alone.append(score)
    assert np.allclose(batched, alone, rtol=1e-9, equal_nan=False), (batched, alone)
    assert np.isfinite(batched).any()


def test_the_state_free_tuning_never_reads_the_true_state(quick_duffing):
    cfg, conditions = quick_duffing
    base = bar_v2.scoring_config(bar_v2.baseline_config(cfg), conditions)
    params = bar_v2.candidates(base, "high_gain")[::10]
    before = bar_v2.tuning_objectives(base, "high_gain", params, conditions, "state_free")
    training = conditions.sets["training"]
    blind = dataclasses.replace(training, trajectories=dataclasses.replace(
        training.trajectories, x=torch.full_like(training.trajectories.x, math.nan)))
    after = bar_v2.tuning_objectives(base, "high_gain", params, dataclasses.replace(
        conditions, sets={**conditions.sets, "training": blind}), "state_free")
    assert np.array_equal(before, after) and np.isfinite(before).any()


def _record(ours, baselines):
    def sets(rmse, settle, diverged=0):
        h = {k: 0.0 for k in Headline.__dataclass_fields__}
        h.update(rmse_after_transient=rmse, convergence_time_s=settle, diverged=diverged,
                 trajectories=50)
        return {s: dict(h) for s in conditions_v2.TEST_SETS}
    return {"ours": {"sets": sets(*ours)},
            "methods": {m: {t: {"sets": sets(*v)} for t in bar_v2.TUNINGS}
                        for m, v in baselines.items()}}


def test_the_verdict_needs_both_metrics_against_each_metrics_best():
    # Lower RMSE than the best-RMSE baseline, but slower than the fastest one: lost.
    record = _record((1e-3, 2.0), {"ekf": (2e-3, 3.0), "high_gain": (5e-2, 1.0)})
    assert bar_v2.verdict(record, "oracle", 0.01)[0] == "lost"
    assert bar_v2.verdict(_record((1e-3, 0.5), {"ekf": (2e-3, 3.0), "high_gain": (5e-2, 1.0)}),
                          "oracle", 0.01)[0] == "won"
    # Both on the discretisation floor, and level in time: a tie, not a win.
    assert bar_v2.verdict(_record((3e-10, 1.0), {"ekf": (4e-9, 1.005)}), "oracle", 0.01)[0] \
        == "tied"
    # A diverged run loses whatever the means say.
    assert bar_v2.verdict(_record((1e-4, 0.1, 1), {"ekf": (2e-3, 3.0)}), "oracle", 0.01)[0] \
        == "lost"
    # A baseline that diverged is no bar where a sound one exists.
    bar = bar_v2.best_baseline(_record((1.0, 1.0), {"ekf": (1e-6, 0.1, 2), "ukf": (1e-3, 1.0)}),
                               "oracle", "in_domain")
    assert (bar.rmse_method, bar.rmse) == ("ukf", 1e-3)


def test_a_configuration_table_has_a_cell_per_method_and_tuning_and_the_parameters():
    record = _record((1.5e-3, 0.25), {"ekf": (2e-3, 3.0, 1), "high_gain": (5e-2, float("inf"))})
    for method, theta in (("ekf", {"q": 1e-4, "r": 0.01}), ("high_gain", {"theta": 5.0})):
        for tuning in bar_v2.TUNINGS:
            record["methods"][method][tuning]["params"] = dict(theta)
    record["methods"]["high_gain"]["state_free"]["params"] = {"theta": 40.0}
    record["ours"]["mode"] = "nn"
    # A variant without one of the methods: its cells say so, the columns stay aligned.
    other = {"ours": record["ours"], "methods": {"ekf": record["methods"]["ekf"]}}
    lines = results_v2.config_tables({"nominal": record, "noise_1pct": other})
    assert lines[0].startswith("Ours: the shipped model, run in mode `nn`.")
    rows = [line for line in lines if line.startswith("| nominal |")]
    # A result row per test set, then the parameters' row.
    assert [r.split(" | ")[1] for r in rows[:3]] == list(conditions_v2.TEST_SETS)
    assert rows[0] == ("| nominal | in_domain | 1.500e-03 · 0.25 · 0 | 2.000e-03 · 3.00 · 1 | "
                       "2.000e-03 · 3.00 · 1 | 5.000e-02 · inf · 0 | 5.000e-02 · inf · 0 |")
    assert rows[3] == ("| nominal | q = 0.0001, r = 0.01 | q = 0.0001, r = 0.01 | theta = 5 | "
                       "theta = 40 |")
    assert "| variant | set | **ours** | ekf (O) | ekf (S) | high_gain (O) | high_gain (S) |" \
        in lines
    others = [line for line in lines if line.startswith("| noise_1pct |")]
    assert len(others) == 4 and all(line.count(" | ") == rows[0].count(" | ")
                                    for line in others[:3])
    assert others[0].endswith("| 2.000e-03 · 3.00 · 1 | — | — |")
    assert others[3] == "| noise_1pct | q = 0.0001, r = 0.01 | q = 0.0001, r = 0.01 | — | — |"
    # A filter mode's published x̂(k|k) gets a column of its own beside the bar's x̂(k|k−1).
    filtered = _record((1.2e-3, 0.2), {})["ours"]["sets"]
    record["ours"] = {**record["ours"], "mode": "riccati", "sets_filtered": filtered}
    lines = results_v2.config_tables({"nominal": record, "noise_1pct": other})
    assert "| variant | set | **ours** | ours, filtered | ekf (O) | ekf (S) | high_gain (O) |" \
        " high_gain (S) |" in lines
    rows = [line for line in lines if line.startswith("| nominal |")]
    assert rows[0].startswith("| nominal | in_domain | 1.500e-03 · 0.25 · 0 | "
                              "1.200e-03 · 0.20 · 0 | 2.000e-03 · 3.00 · 1 |")
    others = [line for line in lines if line.startswith("| noise_1pct |")]
    assert others[0].split(" | ")[3] == "—"  # that variant's model published no filtered


def test_the_kalman_grids_and_high_gain_meet_the_expert_budget():
    cfg = load_config(conditions_v2.config_path("rossler"))
    assert len(bar_v2.candidates(cfg, "ekf")) >= 150
    assert len(bar_v2.candidates(cfg, "ukf")) >= 150
    assert len(bar_v2.candidates(cfg, "high_gain")) >= 30


def test_quick_run_writes_the_report_resumes_and_keeps_the_older_tables(tmp_path, capsys):
    older = "# Results: the paper's seven examples\n\nthe older tables\n"
    (tmp_path / "results.md").write_text(older)
    argv = ["--quick", "--configs", "reverse_duffing", "three_tank_exp2", "--variants",
            "nominal", "mismatch_plus10_noise_1pct", "--output", str(tmp_path)]
    assert results_v2.main(argv) == 0
    first = capsys.readouterr().out
    assert first.count("conditions in") == 4
    records = sorted((tmp_path / "v2" / "records").glob("*.json"))
    assert [r.stem for r in records] == [
        "reverse_duffing__mismatch_plus10_noise_1pct", "reverse_duffing__nominal",
        "three_tank_exp2__mismatch_plus10_noise_1pct", "three_tank_exp2__nominal"]
    record = json.loads(records[0].read_text())
    assert record["noise_std"][0] > 0 and record["perturbed"]
    for method in bar_v2.BASELINES:
        for tuning in bar_v2.TUNINGS:
            entry = record["methods"][method][tuning]
            every = bar_v2.candidates(load_config(conditions_v2.config_path("reverse_duffing")),
                                      method)
            assert entry["candidates"] == len(every[::QUICK.candidate_stride])
            assert set(entry["sets"]) == set(conditions_v2.TEST_SETS)
    assert math.isfinite(record["ours"]["sets"]["in_domain"]["rmse_after_transient"])
    text = (tmp_path / "results.md").read_text()
    assert text.startswith(results_v2.BEGIN) and text.endswith(older)
    assert "| reverse_duffing | mismatch_plus10_noise_1pct |" in text
    full = (tmp_path / "v2" / "results_v2.md").read_text()
    # The learned Riccati gain (reverse Duffing's) with its published x̂(k|k) beside; the
    # tanks' gain network without.
    assert full.count("| variant | set | **ours** | ours, filtered | ekf (O) | ekf (S) |") == 1
    assert full.count("| variant | set | **ours** | ekf (O) | ekf (S) | ukf (O) |") == 1
    # Started again: nothing is run again, the block is replaced, the older tables stay.
    assert results_v2.main(argv) == 0
    assert "conditions in" not in capsys.readouterr().out
    again = (tmp_path / "results.md").read_text()
    assert again.count(results_v2.BEGIN) == 1 and again.endswith(older)
    # A record of another model file: its bar is kept, the shipped model scored again.
    stale = json.loads(records[1].read_text())
    assert len(stale["ours"]["model_sha256"]) == 64
    kept_bar = stale["methods"]
    stale["ours"] = {**stale["ours"], "model_sha256": "another model",
                     "sets": {s: {} for s in conditions_v2.TEST_SETS}}
    records[1].write_text(json.dumps(stale))
    assert results_v2.main(argv) == 0
    log = capsys.readouterr().out
    assert log.count("conditions in") == 1 and "candidates in" not in log
    assert "reverse_duffing / nominal: the shipped model scored again" in log
    rescored = json.loads(records[1].read_text())
    assert rescored["methods"] == kept_bar
    assert rescored["ours"]["model_sha256"] == record["ours"]["model_sha256"]
    assert math.isfinite(rescored["ours"]["sets"]["in_domain"]["rmse_after_transient"])
    # The learned Riccati gain on the same records: trained, scored both ways, judged.
    from experiments import riccati_v2
    from nn_smo_ros.core.riccati_training import (NOISY_SHARE, keeps_calibration,
                                                  likelihood_resolves)
    out = tmp_path / "riccati"
    assert riccati_v2.main(["--quick", "--records", str(tmp_path / "v2" / "records"),
                            "--output", str(out), "--configs", "reverse_duffing",
                            "--variants", "mismatch_plus10_noise_1pct", "--seeds", "1"]) == 0
    result = json.loads((out / "reverse_duffing__mismatch_plus10_noise_1pct.json").read_text())
    # A finite calibration (neither diverged nor outside system 7's box) is tuned.
    assert math.isfinite(result["designs"]["riccati_cal"]["val_loss"])
    # Its outputs are noisy (1 %): the calibration fits the innovations' likelihood, and
    # the datasheet model's filter is fitted alike for the guard, as in the core.
    assert result["noise_share"][0] > 10 * NOISY_SHARE
    assert result["calibration_objective"] == "likelihood"
    lik = riccati_v2.LIKELIHOOD_DATASHEET
    assert set(result["designs"]) == set(riccati_v2.DESIGNS) | {riccati_v2.TUNED, lik}
    datasheet = result["designs"][lik]
    assert not datasheet["values"]["smc"] and len(datasheet["tries"]) == 1
    assert "coefficients" not in datasheet["values"]
    runs = [result["designs"][k]["val_nll_runs"] for k in ("riccati_cal", lik)]
    assert len(runs[0]) == len(runs[1]) == 2  # the quick tuning set's runs
    assert result["start"] == record["methods"]["ekf"]["state_free"]["params"]
    smc = result["designs"]["riccati_smc_cal"]
    assert smc["values"]["smc"] and not result["designs"]["riccati_cal"]["values"]["smc"]
    # The calibrated designs learn the coefficients, the bar is tuned again on them.
    assert set(smc["values"]["coefficients"]) == {"a", "b"}
    assert "coefficients" not in result["designs"]["riccati_smc"]["values"]
    # The tune stage takes the calibration made without the SMC term.
    source = result["calibration_from"]
    assert source == riccati_v2.CALIBRATION == "riccati_cal"
    found = result["designs"][source]["values"]["coefficients"]
    assert result["calibration_found"] == found
    # Projected off system 7's output symmetry, as the core does: a b³ kept.
    from nn_smo_ros.core import make_plant
    calibration = make_plant("reverse_duffing").off_output_symmetries(found)
    assert result["calibrated_bar"]["coefficients"] == pytest.approx(calibration, rel=1e-12)
    assert calibration["a"] * calibration["b"] ** 3 == pytest.approx(
        found["a"] * found["b"] ** 3, rel=1e-9)
    calibration = result["calibrated_bar"]["coefficients"]
    # Calibrate, then tune: the model is that calibration, fixed; the gain starts from
    # the EKF tuned state-free on it; the guard picks by the tuning set's measurements.
    tuned = result["designs"][riccati_v2.TUNED]
    assert tuned["values"]["coefficients"] == calibration
    assert tuned["values"]["smc"] and len(tuned["tries"]) == 1
    assert result["guard"]["resolved"] == likelihood_resolves(*runs)
    kept = keeps_calibration(tuned["val_loss"], result["designs"]["riccati_smc"]["val_loss"],
                             resolved=result["guard"]["resolved"])
    assert result["kept"] == (riccati_v2.TUNED if kept else "riccati_smc")
    assert set(result["calibrated_bar"]["methods"]) == set(bar_v2.BASELINES)
    assert result["truth_coefficients"] == pytest.approx({"a": 1.1, "b": 1.1})
    for design in result["designs"].values():
        for form in ("predicted", "filtered"):
            assert math.isfinite(design[form]["sets"]["in_domain"]["rmse_after_transient"])
            verdicts = {design[form][k] for k in ("oracle", "state_free", "oracle_calibrated",
                                                  "state_free_calibrated")}
            assert verdicts <= {"won", "tied", "lost"}
    assert smc["filtered"]["sets"] != smc["predicted"]["sets"]
    text = (out / "riccati_v2.md").read_text()
    assert "| riccati_smc_cal, filt |" in text and "| bar, calibrated model, oracle |" in text
    assert f"| {riccati_v2.TUNED}, pred |" in text
    assert "(the identifiability guard, by the likelihood: NLL " in text
    verdict = "resolved" if result["guard"]["resolved"] else "not resolved"
    assert f"on the datasheet model, {verdict}): {result['kept']}" in text
    assert (f"| reverse_duffing | mismatch_plus10_noise_1pct | {result['kept']} |" in text
            and "Cells won / tied / lost: O " in text)
    method, pick = riccati_v2.calibrated_pick(result)
    methods = result["calibrated_bar"]["methods"]
    assert all(methods[method]["state_free"]["objective"] <= m["state_free"]["objective"]
               for m in methods.values())
    assert f"| calibrated model + {method} (state-free pick), pred |" in text
    # The recursion is the Jacobian's unless asked; a result of it is never taken for the
    # unscented one's.
    assert result["recursion"] == "jacobian" and "Recursion: jacobian" in text
    with pytest.raises(SystemExit, match=r"holds the 'jacobian' recursion's result \(calibrated "
                                         r"through 'jacobian'\), not 'unscented' calibrated "
                                         r"through 'jacobian' and 'unscented'; use another"):
        riccati_v2.main(["--quick", "--records", str(tmp_path / "v2" / "records"),
                         "--output", str(out), "--configs", "reverse_duffing",
                         "--variants", "mismatch_plus10_noise_1pct", "--recursion",
                         "unscented"])
    # As the core does, the unscented gain is calibrated through the Jacobian and through
    # sigma points, each cell saved beside the one kept, the better on the tuning set;
    # the second reuses the first's datasheet gain.
    hybrid = tmp_path / "riccati_hybrid"
    assert riccati_v2.main(["--quick", "--records", str(tmp_path / "v2" / "records"),
                            "--output", str(hybrid), "--configs", "reverse_duffing",
                            "--variants", "mismatch_plus10_noise_1pct", "--seeds", "1",
                            "--recursion", "unscented"]) == 0
    cell = "reverse_duffing__mismatch_plus10_noise_1pct"
    parts = {r: json.loads((hybrid / f"{cell}__calibrated_{r}.json").read_text())
             for r in ("jacobian", "unscented")}
    assert {r: riccati_v2.recursions_of(c) for r, c in parts.items()} == {
        r: ("unscented", r) for r in parts}
    assert parts["unscented"]["designs"]["riccati_smc"] == parts["jacobian"]["designs"][
        "riccati_smc"]
    picked = json.loads((hybrid / f"{cell}.json").read_text())
    assert picked == json.loads(json.dumps(riccati_v2.select_calibration(parts)))
    from nn_smo_ros.core.riccati_training import pick_calibration
    assert picked["calibration_selection"]["picked"] == pick_calibration({
        r: ("tuned" if c["kept"] == riccati_v2.TUNED else "nominal",
            c["designs"][c["kept"]]["val_loss"]) for r, c in parts.items()})
    through = picked["calibration_selection"]["picked"]
    assert (f"Recursion: unscented; the calibration through the {through} recursion kept on "
            "the tuning set's objective (jacobian: ") in (
        hybrid / "riccati_v2.md").read_text()
    # Calibrated through the Jacobian, tuned through sigma points: each design carries the
    # recursion of its stage, each started from its own baseline.
    mixed = parts["jacobian"]
    assert {label: d["values"]["recursion"] for label, d in mixed["designs"].items()} == {
        "riccati_smc_cal": "jacobian", "riccati_cal": "jacobian", lik: "jacobian",
        "riccati_smc": "unscented", riccati_v2.TUNED: "unscented"}
    assert mixed["start"] == record["methods"]["ukf"]["state_free"]["params"]
    # --reuse takes a design only where it went through the recursion it would go through
    # here: the hybrid's calibrating designs, in a Jacobian run, as they were; its gains
    # trained again through the Jacobian.
    back, source = tmp_path / "riccati_back", tmp_path / "riccati_hybrid_jacobian"
    source.mkdir()
    (source / f"{cell}.json").write_text(json.dumps(mixed))
    capsys.readouterr()
    assert riccati_v2.main(["--quick", "--records", str(tmp_path / "v2" / "records"),
                            "--output", str(back), "--configs", "reverse_duffing",
                            "--variants", "mismatch_plus10_noise_1pct", "--seeds", "1",
                            "--reuse", str(source)]) == 0
    jacobian = json.loads((back / "reverse_duffing__mismatch_plus10_noise_1pct.json").read_text())
    assert {d["values"]["recursion"] for d in jacobian["designs"].values()} == {"jacobian"}
    for label in ("riccati_smc_cal", "riccati_cal", lik):
        assert jacobian["designs"][label] == mixed["designs"][label]
    assert jacobian["start"] == record["methods"]["ekf"]["state_free"]["params"]
    assert ("riccati_smc: trained again, the result to reuse ran it through the 'unscented' "
            "recursion, this run through 'jacobian'") in capsys.readouterr().out
    # --reuse takes the trained designs as they are and runs the stages after them again:
    # the same cell, bit for bit, since every stage is seeded.
    again = tmp_path / "riccati_again"
    assert riccati_v2.main(["--quick", "--records", str(tmp_path / "v2" / "records"),
                            "--output", str(again), "--configs", "reverse_duffing",
                            "--variants", "mismatch_plus10_noise_1pct", "--seeds", "1",
                            "--reuse", str(out)]) == 0
    redone = json.loads((again / "reverse_duffing__mismatch_plus10_noise_1pct.json").read_text())
    assert _untimed(redone) == _untimed(result)
    # A calibration that diverged (or was implausible) is not tuned, as in the core: the
    # same cell with its calibration's objective made infinite keeps the datasheet's design.
    lost = tmp_path / "riccati_lost"
    lost.mkdir()
    result["designs"]["riccati_cal"]["val_loss"] = math.inf
    (lost / "reverse_duffing__mismatch_plus10_noise_1pct.json").write_text(json.dumps(result))
    skipped = tmp_path / "riccati_skipped"
    assert riccati_v2.main(["--quick", "--records", str(tmp_path / "v2" / "records"),
                            "--output", str(skipped), "--configs", "reverse_duffing",
                            "--variants", "mismatch_plus10_noise_1pct", "--seeds", "1",
                            "--reuse", str(lost)]) == 0
    untuned = json.loads((skipped / "reverse_duffing__mismatch_plus10_noise_1pct.json")
                         .read_text())
    assert set(untuned["designs"]) == set(riccati_v2.DESIGNS) | {lik}
    assert untuned["kept"] == "riccati_smc"
    text = (skipped / "riccati_v2.md").read_text()
    assert f"| {riccati_v2.TUNED}, pred |" not in text and "| riccati_smc, pred |" in text
    # The output predicted ahead on request (an ablation): the calibration moves, the
    # datasheet design is the same, bit for bit, and the guard is the ahead objective's.
    ahead = tmp_path / "riccati_ahead"
    assert riccati_v2.main(["--quick", "--records", str(tmp_path / "v2" / "records"),
                            "--output", str(ahead), "--configs", "reverse_duffing",
                            "--variants", "mismatch_plus10_noise_1pct", "--seeds", "1",
                            "--calibration", "ahead"]) == 0
    forced = json.loads((ahead / "reverse_duffing__mismatch_plus10_noise_1pct.json").read_text())
    assert forced["calibration_objective"] == "ahead" and forced["guard"] == {"objective": "ahead"}
    assert lik not in forced["designs"]
    assert forced["designs"]["riccati_cal"]["values"] != \
        result["designs"]["riccati_cal"]["values"]
    assert _untimed(forced["designs"]["riccati_smc"]) == \
        _untimed(result["designs"]["riccati_smc"])
    assert "(objective: ahead; output noise " in (ahead / "riccati_v2.md").read_text()
    # A saved result is reused only under the objective it was trained on.
    with pytest.raises(SystemExit, match="calibrated on 'ahead', this run on 'likelihood'"):
        riccati_v2.main(["--quick", "--records", str(tmp_path / "v2" / "records"),
                         "--output", str(tmp_path / "riccati_mixed"), "--configs",
                         "reverse_duffing", "--variants", "mismatch_plus10_noise_1pct",
                         "--seeds", "1", "--reuse", str(ahead)])


def test_the_bench_keeps_the_calibration_the_core_would():
    """select_calibration on two cells: a kept calibration first, then the objective."""
    from experiments import riccati_v2

    def cell(kept, loss, rmse):
        sets = {"in_domain": {"rmse_after_transient": rmse},
                "out_of_domain": {"rmse_after_transient": 2 * rmse}}
        return {"kept": kept, "designs": {kept: {"val_loss": loss,
                                                 "predicted": {"sets": sets}}}}
    tuned, datasheet = riccati_v2.TUNED, "riccati_smc"
    both = {"jacobian": cell(tuned, -5.21, 0.0286), "unscented": cell(tuned, -5.14, 0.0637)}
    picked = riccati_v2.select_calibration(both)
    assert picked["kept"] == tuned and picked["designs"] == both["jacobian"]["designs"]
    assert picked["calibration_selection"] == {
        "picked": "jacobian", "val_loss": {"jacobian": -5.21, "unscented": -5.14},
        "kept": {"jacobian": tuned, "unscented": tuned},
        "rmse_after_transient": {"jacobian": {"in_domain": 0.0286, "out_of_domain": 0.0572},
                                 "unscented": {"in_domain": 0.0637, "out_of_domain": 0.1274}}}
    assert "calibration_selection" not in both["jacobian"]  # the cells are left as they were
    # The guard's kept calibration before the other's datasheet design, though it ties it.
    mixed = {"jacobian": cell(datasheet, -3.08, 0.02), "unscented": cell(tuned, -3.07, 0.02)}
    assert riccati_v2.select_calibration(mixed)["calibration_selection"]["picked"] == \
        "unscented"
    line = riccati_v2._selection_line(picked)
    assert line == ("; the calibration through the jacobian recursion kept on the tuning "
                    "set's objective (jacobian: -5.2100, in-domain RMSE 0.0286; unscented: "
                    "-5.1400, in-domain RMSE 0.0637)")
    assert riccati_v2._selection_line(both["jacobian"]) == ""


def _untimed(value):
    """Return a result without its wall times (``seconds``, ``tuning_s``), for comparison."""
    if isinstance(value, dict):
        return {k: _untimed(v) for k, v in value.items() if k not in ("seconds", "tuning_s")}
    if isinstance(value, list):
        return [_untimed(v) for v in value]
    return value


def test_a_cuda_device_is_refused_clearly_where_there_is_none(capsys):
    if torch.cuda.is_available():
        pytest.skip("this machine has a CUDA device")
    with pytest.raises(SystemExit) as stop:
        results_v2.main(["--quick", "--device", "cuda", "--output", "unused"])
    assert stop.value.code == 2
    assert "expected cpu, or cuda on a machine with a CUDA GPU" in capsys.readouterr().err


def test_sizes_are_the_issue_s():
    assert Sizes().test == 50 and Sizes().tuning == 10 and conditions_v2.TRUTH_SUBSTEPS == 10


@pytest.mark.parametrize("objective, calibrated", [("ahead", ["jacobian"]),
                                                   ("likelihood", ["jacobian", "unscented"])])
def test_auto_calibrates_through_the_sigma_points_only_with_noisy_outputs(
        tmp_path, monkeypatch, objective, calibrated):
    # The bench's loop over calibration recursions, with a stand-in for the training (the
    # training itself is the quick run's above): which recursions run, what is saved.
    import argparse

    from experiments import riccati_v2
    calls = []

    def run_one(name, variant, records, seeds, sizes, evaluations, reuse, calibration,
                recursion, calibration_recursion):
        calls.append((calibration_recursion, reuse))
        sets = {s: {"rmse_after_transient": 0.1} for s in conditions_v2.TEST_SETS}
        loss = {"jacobian": -1.0, "unscented": -2.0}[calibration_recursion]
        return {"calibration_objective": objective, "seconds": 1.0, "kept": riccati_v2.TUNED,
                "designs": {riccati_v2.TUNED: {"val_loss": loss, "predicted": {"sets": sets}}},
                "recursion": recursion, "through": calibration_recursion}

    monkeypatch.setattr(riccati_v2, "run_one", run_one)
    args = argparse.Namespace(recursion="unscented", calibration_recursion="auto",
                              calibration="auto", records=tmp_path, seeds=1, quick=True)
    path = tmp_path / "sanfelice__nominal.json"
    kept = riccati_v2.run_calibrations(args, "sanfelice", "nominal", path, reuse=None)
    assert [c for c, _ in calls] == calibrated
    # The second calibration reuses the first's datasheet designs.
    assert calls[0][1] is None and all(r["through"] == "jacobian" for _, r in calls[1:])
    parts = sorted(p.name for p in tmp_path.glob("sanfelice__nominal__calibrated_*.json"))
    # Each calibration's cell is saved beside the cell, to resume from.
    assert parts == [f"sanfelice__nominal__calibrated_{r}.json" for r in calibrated]
    assert kept["through"] == calibrated[-1]  # the lower objective where both ran
    assert ("calibration_selection" in kept) == (len(calibrated) > 1)
