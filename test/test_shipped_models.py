"""Every shipped model reproduces its documented held-out accuracy.

For each configuration under config/ whose ``observer.model`` is shipped under models/
with a documented evaluation ``docs/<model>_eval.json`` (written by ``nn_smo_evaluate
--json``), the model is evaluated again on the same held-out conditions and must give the
documented figures (up to floating-point differences between torch builds).
"""
import json
from pathlib import Path

import pytest

from nn_smo_ros.config import load_config
from nn_smo_ros.core.model_file import load_model
from nn_smo_ros.experiment import evaluate, headline

REPO = Path(__file__).resolve().parent.parent


def _documented():
    for config in sorted((REPO / "config").glob("*.yaml")):
        cfg = load_config(config)
        model = cfg["observer.model"]
        report = REPO / "docs" / f"{Path(model).stem}_eval.json"
        if model and (REPO / "models" / model).is_file() and report.is_file():
            yield pytest.param(config, REPO / "models" / model, report, id=config.stem)


CASES = list(_documented())


def test_every_shipped_model_is_documented():
    shipped = {p.name for p in (REPO / "models").glob("*.pt")}
    documented = {case.values[1].name for case in CASES}
    assert shipped and shipped == documented, f"shipped without a documented evaluation: {shipped - documented}"


@pytest.mark.parametrize("config,model,report", CASES)
def test_shipped_model_reproduces_its_documented_accuracy(config, model, report):
    doc = json.loads(report.read_text())
    cfg = load_config(config)
    module, metadata = load_model(model)
    ev = evaluate(cfg, module, metadata, count=doc["metrics"]["trajectories"])
    got, want = headline(ev.metrics), doc["headline"]
    assert got["diverged"] == want["diverged"]  # documented, even when not 0
    for key in ("rmse_after_transient", "mse_after_transient", "rmse_whole"):
        assert got[key] == pytest.approx(want[key], rel=1e-3, nan_ok=True), key  # NaN: all diverged
    assert got["convergence_time_s"] == pytest.approx(want["convergence_time_s"], abs=0.05)
