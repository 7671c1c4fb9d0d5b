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
The command-line tools never write into ``models/`` or ``docs/`` unless told to.

That is issue 18, part 6; and ``nn_smo_evaluate`` takes the configuration's model when
none is named.

Each tool runs as the installed console script (the research bench's as ``python -m``) in
a scratch working directory laid out like a checkout (``models/`` and ``docs/`` holding
files), never in the repository: what the old defaults did there was to replace a shipped
model and rewrite tracked reports.
"""
import hashlib
import os
import shutil
import subprocess
import sys
from pathlib import Path

from experiments.reproduction import obtain_model, variant_by_key, variant_config

REPO = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent
CONFIG = str(REPO / "config" / "sin_cos_oscillator.yaml")
MODEL = "sin_cos_oscillator_x1.pt"  # observer.model of CONFIG
# Training that takes a fraction of a second (the run is mostly start-up).
TINY_TRAINING = ["--quiet", "--set", "training.design=gain_network", "--set", "observer.mode=nn",
                 "--set", "training.adam_steps=1", "--set", "training.lbfgs_steps=0",
                 "--set", "training.trajectories=1", "--set", "training.validation_trajectories=0",
                 "--set", "training.include_default_ic=false", "--set", "training.horizon=0.5",
                 "--set", "training.ahead_horizon=0.1"]


def _run(*args, cwd: Path) -> subprocess.CompletedProcess:
    """
    Run an installed tool (``nn_smo_train``) or a bench module.

    A bench module runs as ``python -m experiments.compare``, found from any working
    directory through PYTHONPATH, as a checkout's user would.
    """
    env = None
    if args[0].startswith("python -m "):
        command = [sys.executable, "-m", args[0].split()[-1]]
        env = {**os.environ, "PYTHONPATH": str(REPO)}
    else:
        command = [str(BIN / args[0])]
    return subprocess.run([*command, *args[1:]], cwd=cwd, capture_output=True, text=True,
                          timeout=600, env=env)


def _checkout_like(root: Path) -> dict:
    """
    Lay out shipped models and reports in ``root`` as in a checkout.

    ``models/<MODEL>``, ``models/paper/<MODEL>`` and ``docs/results/<report>``; returns their
    hashes (path -> sha256) to compare with afterwards.
    """
    (root / "models/paper").mkdir(parents=True)
    shutil.copy2(REPO / "models" / MODEL, root / "models" / MODEL)
    shutil.copy2(REPO / "models/paper" / MODEL, root / "models/paper" / MODEL)
    (root / "docs/results").mkdir(parents=True)
    (root / "docs/results/sin_cos_oscillator.md").write_text("# the committed report\n")
    return _tree(root, ("models", "docs"))


def _tree(root: Path, folders) -> dict:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for folder in folders for p in sorted((root / folder).rglob("*")) if p.is_file()}


def test_train_writes_into_the_working_directory_and_never_over_an_unnamed_file(tmp_path):
    committed = _checkout_like(tmp_path)
    r = _run("nn_smo_train", "--config", CONFIG, *TINY_TRAINING, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert _tree(tmp_path, ("models", "docs")) == committed  # the shipped model untouched
    written = tmp_path / MODEL
    assert written.is_file() and f"model written to {MODEL}" in r.stdout
    first = written.stat().st_ino
    # Again with the default: refused before any training, naming the file and the ways out.
    r = _run("nn_smo_train", "--config", CONFIG, *TINY_TRAINING, cwd=tmp_path)
    assert r.returncode == 2
    assert (f"error: '{MODEL}' exists and no output was named; refusing to overwrite it"
            in r.stderr
            and "--output" in r.stderr and "--force" in r.stderr), r.stderr
    assert "training the gain network" not in r.stderr and written.stat().st_ino == first
    # --force replaces it (atomically: a new file in its place) ...
    r = _run("nn_smo_train", "--config", CONFIG, *TINY_TRAINING, "--force", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert written.stat().st_ino != first
    # ... and a named output (--output or training.output) is written over, as it always was.
    (tmp_path / "named.pt").write_bytes(b"an older model")
    r = _run("nn_smo_train", "--config", CONFIG, *TINY_TRAINING, "--output", "named.pt",
             cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "named.pt").read_bytes() != b"an older model"
    (tmp_path / "by_config.pt").write_bytes(b"an older model")
    r = _run("nn_smo_train", "--config", CONFIG, *TINY_TRAINING,
             "--set", "training.output=by_config.pt", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "by_config.pt").read_bytes() != b"an older model"
    assert _tree(tmp_path, ("models", "docs")) == committed


def test_evaluate_falls_back_on_the_configured_observer_model(tmp_path):
    short = ["--set", "evaluation.trajectories=2", "--set", "evaluation.horizon=1.0",
             "--set", "evaluation.transient=0.5"]
    r = _run("nn_smo_evaluate", "--config", CONFIG, *short, "--json", "m.json", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    # Found as observer_node finds it: not in the working directory, so under share/models.
    assert f"models/{MODEL}, 2 held-out conditions" in r.stdout, r.stdout
    assert (tmp_path / "m.json").is_file()
    r = _run("nn_smo_evaluate", "--config", CONFIG, "--set", "observer.model=''", *short,
             cwd=tmp_path)
    assert r.returncode == 2
    assert f"error: no model to evaluate: give --model, or set observer.model in {CONFIG}" \
        in r.stderr, r.stderr


def test_compare_from_a_checkout_writes_its_own_folder_not_docs(tmp_path):
    committed = _checkout_like(tmp_path)
    r = _run("python -m experiments.compare", "--config", CONFIG, "--quick",
             "--methods", "luenberger", "--horizon", "1.0", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert _tree(tmp_path, ("models", "docs")) == committed
    out = tmp_path / "nn_smo_compare_output"
    assert (out / "sin_cos_oscillator.md").is_file()
    assert (out / "sin_cos_oscillator.json.gz").is_file()
    assert "report nn_smo_compare_output/sin_cos_oscillator.md" in r.stdout


def test_reproduce_from_a_checkout_writes_docs_only_when_named(tmp_path):
    """
    Check that reproduce from a checkout writes docs only when named.

    ``--summary-only`` over a saved run (the committed one of system 3): by default it
    looks in, and would write, its own folder; ``--output docs`` regenerates docs/.
    """
    _checkout_like(tmp_path)
    for name in ("sin_cos_oscillator.json.gz", "sin_cos_oscillator_run.json"):
        shutil.copy2(REPO / "docs/results" / name, tmp_path / "docs/results" / name)
    committed = _tree(tmp_path, ("models", "docs"))
    r = _run("python -m experiments.reproduce", "--summary-only", cwd=tmp_path)
    assert r.returncode == 2
    assert "error: no variant results under nn_smo_reproduce_output/results" in r.stderr, r.stderr
    assert _tree(tmp_path, ("models", "docs")) == committed
    r = _run("python -m experiments.reproduce", "--summary-only", "--output", "docs", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    summary = (tmp_path / "docs/results.md").read_text()
    assert ("Built by `python -m experiments.reproduce --summary-only --output docs` from the "
            "variants' runs saved under `results/`; one command regenerates them all: "
            "`python -m experiments.reproduce --preset paper --output docs` "
            "(`--retrain --models models/paper` to train the models again).") in summary
    assert _tree(tmp_path, ("models",)) == {k: v for k, v in committed.items()
                                            if k.startswith("models")}


def test_a_retrained_paper_model_goes_to_the_training_folder_not_the_shipped_one(tmp_path):
    """
    What ``python -m experiments.reproduce --retrain`` without ``--models`` does per variant.

    With a tiny budget here: it reads ``models/paper`` but writes the new model elsewhere.
    """
    cfg = variant_config(variant_by_key("sin_cos_oscillator"), "paper", quick=True)
    shipped = _tree(REPO, ("models",))
    _, name, trained_s, _ = obtain_model(cfg, REPO / "models/paper", True, lambda line: None,
                                         train_dir=tmp_path / "models")
    assert trained_s is not None and (tmp_path / "models" / name).is_file()
    assert _tree(REPO, ("models",)) == shipped


def test_ablate_from_a_checkout_writes_its_own_folder_not_docs(tmp_path):
    committed = _checkout_like(tmp_path)
    r = _run("python -m experiments.ablate", "--report-only", "--systems", "sin_cos_oscillator",
             "--comparison", str(REPO / "docs/fine_truth/results"), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert _tree(tmp_path, ("models", "docs")) == committed
    assert (tmp_path / "nn_smo_ablate_output/ablation.md").is_file()
