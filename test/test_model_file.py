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
Model files: export -> load round trip, metadata validation, refusal of bad files.

The hostile files (a looping ``__setstate__``, a foreign ``forward``) are loaded in a
subprocess with a timeout: a loader that ran their code would hang or print there, not here.
"""
import hashlib
import io
import json
import math
import os
import subprocess
import sys
import threading
import time
import warnings
import zipfile
from pathlib import Path
from typing import Callable, Optional, Tuple

import pytest
import torch
from torch import Tensor

import nn_smo_ros
from nn_smo_ros.core import (GainNetwork, ModelFileError, ModelMismatchError, build_metadata,
                             check_model, gain_network_from_model, load_model, make_plant,
                             save_model)
from nn_smo_ros.core.model_file import (RICCATI_FORMAT, build_riccati_metadata, load_model_file,
                                        riccati_gain_from_model, sha256_of)
from nn_smo_ros.core.riccati import RiccatiGain

REPO = Path(__file__).resolve().parent.parent
SHIPPED = REPO / "models/gain_network/harmonic_oscillator_x1.pt"  # n = 3, m = 1, p = 0


@pytest.fixture()
def trained(tmp_path):
    plant = make_plant("three_tank")
    torch.manual_seed(0)
    net = GainNetwork(3, 1, 2, features=("t", "u", "y", "s"), hidden_width=16).double()
    with torch.no_grad():
        net.feature_mean.copy_(torch.arange(net.in_dim, dtype=torch.float64))
    meta = build_metadata(plant, net, 0.1, "euler", {"k0": 5.0, "alpha": 0.01},
                          {"best_loss": 1.5e-3})
    path = save_model(net, meta, tmp_path / "tank.pt")
    return plant, net, meta, path


def test_round_trip_reproduces_outputs_exactly(trained):
    plant, net, meta, path = trained
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)  # the jit warning is filtered for us
        module, loaded_meta = load_model(path)
    g = torch.Generator().manual_seed(2)
    args = (torch.rand(9, 1, generator=g, dtype=torch.float64),
            torch.rand(9, 2, generator=g, dtype=torch.float64),
            torch.rand(9, 1, generator=g, dtype=torch.float64),
            torch.rand(9, 1, generator=g, dtype=torch.float64),
            torch.rand(9, 3, generator=g, dtype=torch.float64))
    with torch.no_grad():
        assert torch.equal(module(*args), net(*args))
        assert torch.equal(gain_network_from_model(module, loaded_meta)(*args), net(*args))
    assert loaded_meta == json.loads(json.dumps(meta))
    assert loaded_meta["plant"]["name"] == "three_tank" and loaded_meta["dt"] == 0.1
    assert loaded_meta["gain_network"]["features"] == ["t", "u", "y", "s"]
    check_model(loaded_meta, plant, 0.1, "euler")


def test_mismatched_model_is_refused_with_what_differs(trained):
    _, _, meta, path = trained
    with pytest.raises(ModelMismatchError) as err:
        check_model(meta, make_plant("rossler"), 0.01, "rk4")
    text = str(err.value)
    for part in ("plant: model 'three_tank', configured 'rossler'",
                 "dt: model 0.1 s, configured 0.01 s",
                 "integrator: model 'euler', configured 'rk4'", "p: model 2, configured 0"):
        assert part in text
    with pytest.raises(ModelMismatchError,
                       match="plant parameter S_T: model 0.0154, configured 0.02"):
        check_model(meta, make_plant("three_tank", params={"S_T": 0.02}), 0.1, "euler")


def test_other_coefficients_are_accepted_only_when_told_and_named(trained):
    _, _, meta, _ = trained
    other = make_plant("three_tank", params={"S_T": 0.02})
    with pytest.raises(ModelMismatchError, match=r"S_T: model 0.0154, configured 0.02 "
                                                 r"\(observer.accept_model_params: true"):
        check_model(meta, other, 0.1, "euler")
    assert check_model(meta, other, 0.1, "euler", accept_params=True) == [
        "plant parameter S_T: model 0.0154, configured 0.02"]
    # Told to accept other coefficients, a model of another dt is still refused.
    with pytest.raises(ModelMismatchError, match="dt: model 0.1 s, configured 0.01 s"):
        check_model(meta, other, 0.01, "euler", accept_params=True)


def test_the_observer_s_model_loader_warns_of_accepted_coefficients():
    from nn_smo_ros.config import load_config
    from nn_smo_ros.experiment import configured_observer, load_configured_model
    base = load_config(REPO / "config" / "reverse_duffing.yaml")
    other = base.with_overrides({"plant.params.a": 1.1})
    # The configuration's own model (the learned Riccati gain) and its gain network alike.
    network = {"observer.mode": "nn",
               "observer.model": str(REPO / "models/gain_network/reverse_duffing_x1.pt")}
    for settings in ({}, network):
        cfg = other.with_overrides(settings)
        with pytest.raises(ModelMismatchError,
                           match="plant parameter a: model 1.0, configured 1.1"):
            configured_observer(cfg)
        warned = []
        built = configured_observer(cfg.with_overrides({"observer.accept_model_params": True}),
                                    warned.append)
        assert built.model_id.startswith("reverse_duffing_x1.pt")
        assert len(warned) == 1 and "plant parameter a: model 1.0, configured 1.1" in warned[0]
        configured_observer(base.with_overrides(settings), warned.append)
        assert len(warned) == 1  # the model's own coefficients: nothing to say
    module, _, model_id = load_configured_model(
        other.with_overrides({**network, "observer.accept_model_params": True}),
        other.observer_settings(mode="nn"), warned.append)
    assert module is not None and model_id.startswith("reverse_duffing_x1.pt")


def test_a_model_written_before_its_plant_named_coefficients_fits_their_defaults():
    """Check that metadata without a coefficient means its default (the paper's equation)."""
    plant = make_plant("sin_cos_oscillator")
    metadata = build_metadata(plant, GainNetwork(2, 1, 0), 0.01, "rk4", {}, {})
    old = {**metadata, "plant": {"name": "sin_cos_oscillator", "output": "x1", "params": {}}}
    check_model(old, plant, 0.01, "rk4")
    with pytest.raises(ModelMismatchError, match="plant parameter a: model 1.0, configured 1.1"):
        check_model(old, make_plant("sin_cos_oscillator", params={"a": 1.1}), 0.01, "rk4")
    assert metadata["plant"]["params"] == {"a": 1.0, "b": 1.0, "c": 1.0}


def _archive(source: bytes, change: Callable[[str, bytes], Optional[bytes]] = lambda n, b: b,
             add: Tuple[Tuple[str, bytes], ...] = ()) -> bytes:
    """
    Return ``source`` (a zip archive) rewritten.

    Each member goes through ``change`` (None drops it), then the ``add`` members are added.
    """
    out = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(source)) as zin, zipfile.ZipFile(out, "w") as zout:
        for info in zin.infolist():
            data = change(info.filename, zin.read(info))
            if data is not None:
                zout.writestr(info, data)
        for name, data in add:
            zout.writestr(name, data)
    return out.getvalue()


def _metadata_of(path: Path) -> str:
    with zipfile.ZipFile(path) as z:
        return z.read(f"{z.namelist()[0].split('/')[0]}/extra/metadata.json").decode()


@pytest.mark.filterwarnings("ignore:`torch.jit:DeprecationWarning")
@pytest.mark.filterwarnings("ignore:Duplicate name:UserWarning")  # the 'twice' case, on purpose
def test_bad_files_are_refused(tmp_path, trained):
    with pytest.raises(ModelFileError, match="does not exist"):
        load_model(tmp_path / "missing.pt")
    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"not a zip archive at all")
    with pytest.raises(ModelFileError,
                       match="garbage.pt' is not a readable TorchScript archive "
                             r"\(expected the zip archive torch.jit.save writes\)"):
        load_model(garbage)
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes(trained[3].read_bytes()[:2000])
    with pytest.raises(ModelFileError,
                       match="not a readable TorchScript archive .*expected the zip"):
        load_model(truncated)
    plain = tmp_path / "plain.pt"
    torch.jit.save(torch.jit.script(torch.nn.Linear(2, 2)), str(plain))
    with pytest.raises(ModelFileError,
                       match="carries no nn_smo_ros gain-network metadata "
                             r"\(expected 'plain/extra/metadata.json' with format"):
        load_model(plain)
    good = trained[3].read_bytes()
    top = zipfile.ZipFile(trained[3]).namelist()[0].split("/")[0]  # save_model's temporary name
    cases = {  # file bytes -> what the refusal must say
        "text.pt": (_archive(good, lambda n, b: None, (("text/notes.txt", b"hello"),)),
                    "it has no data.pkl, constants.pkl, version (a zip archive, but not a "
                    "TorchScript"),
        "no_meta.pt": (_archive(good, lambda n, b: None if n.endswith("metadata.json") else b),
                       "carries no nn_smo_ros gain-network metadata "
                       f"(expected '{top}/extra/metadata.json'"),
        "bad_json.pt": (_archive(good, lambda n, b: b"{" if n.endswith("metadata.json") else b),
                        "has corrupt metadata"),
        "no_width.pt": (_archive(good, lambda n, b: json.dumps(
            {**json.loads(b),
             "gain_network": {k: v for k, v in json.loads(b)["gain_network"].items()
                              if k != "hidden_width"}}).encode()
            if n.endswith("metadata.json") else b),
            "has invalid metadata: 'gain_network.hidden_width' must be an integer, got missing"),
        "huge.pt": (_archive(good, lambda n, b: json.dumps(
            {**json.loads(b),
             "gain_network": {**json.loads(b)["gain_network"], "hidden_width": 10 ** 6}}
        ).encode() if n.endswith("metadata.json") else b),
            "describing a network of at least 1000004000000 weights (hidden_width 1000000, "
            "hidden_layers 2), more than its"),
        "trailing.pt": (good + b"trailing bytes", "bytes or a comment follow the zip directory"),
        "prefixed.pt": (b"#!/bin/sh\n" + good, "bytes precede the zip archive"),
        "twice.pt": (_archive(good, add=((f"{top}/constants.pkl", b"\x80\x02)."),)),
                     "a member name occurs twice"),
        "extra.pt": (_archive(good, add=((f"{top}/extra/run.sh", b"rm -rf"),)),
                     "unexpected member(s) extra/run.sh"),
        "elsewhere.pt": (_archive(good, add=(("other/data.pkl", b""),)),
                         "member 'other/data.pkl' is not a file in the archive's one folder "
                         f"'{top}/'"),
        "pickle.pt": (_archive(good, lambda n, b: (b"\x80\x02cos\nsystem\nq\x00."
                                                   if n.endswith("/data.pkl") else b)),
                      "has a pickle 'data.pkl' that imports 'os.system'"),
    }
    for name, (data, message) in cases.items():
        (tmp_path / name).write_bytes(data)
        with pytest.raises(ModelFileError) as err:
            load_model(tmp_path / name)
        assert f"'{tmp_path / name}'" in str(err.value) and message in str(err.value), \
            (name, str(err.value))


def test_every_shipped_model_passes_the_code_check():
    """Models written by the earlier exporters (no output_init, no high_gain) load too."""
    shipped = sorted((REPO / "models").rglob("*.pt"))
    assert len(shipped) >= 20
    for path in shipped:
        module, metadata = load_model(path)
        assert metadata["plant"]["name"] and isinstance(module, torch.jit.ScriptModule), path


def test_export_from_another_process_state_loads(trained, tmp_path):
    """
    Check that an export from another process state loads.

    Code is compared up to what torch varies between processes: mangled class names
    (other architectures scripted first) and the order of Final constants (hash seed).
    """
    plant, _, meta, _ = trained
    for width in (3, 5):  # a GainNetwork of a new architecture is now mangled in this process
        save_model(GainNetwork(3, 1, 2, hidden_width=width).double(), meta, tmp_path / "other.pt")
    net = GainNetwork(3, 1, 2, features=("t", "u", "y", "s"), hidden_width=7).double()
    path = save_model(net, build_metadata(plant, net, 0.1, "euler", {}, {}),
                      tmp_path / "mangled.pt")
    assert any("___torch_mangle_" in n for n in zipfile.ZipFile(path).namelist())
    load_model(path)

    def swap(name: str, data: bytes) -> bytes:
        text = data.decode("utf-8") if name.endswith(".py") else ""
        if "in_features : Final[int]" in text:
            lines = text.splitlines(keepends=True)
            i, j = [k for k, line in enumerate(lines) if "_features : Final[int]" in line]
            lines[i], lines[j] = lines[j], lines[i]
            return "".join(lines).encode()
        return data
    swapped = tmp_path / "swapped.pt"
    swapped.write_bytes(_archive(path.read_bytes(), swap))
    module, _ = load_model(swapped)
    args = (torch.zeros(2, 1, dtype=torch.float64), torch.zeros(2, 2, dtype=torch.float64),
            torch.ones(2, 1, dtype=torch.float64), torch.zeros(2, 1, dtype=torch.float64),
            torch.zeros(2, 3, dtype=torch.float64))
    with torch.no_grad():
        assert torch.equal(module(*args), net(*args))


# ---- hostile files: the loader runs in a subprocess, with a timeout --------------------------
class LoopingSetstate(torch.nn.Module):
    """A module whose ``__setstate__`` (run by torch.jit.load) never returns."""

    def __init__(self) -> None:
        super().__init__()
        # weighs like a model
        self.weight = torch.nn.Parameter(torch.zeros(5000, dtype=torch.float64))

    def forward(self, t: Tensor, u: Tensor, y: Tensor, yhat: Tensor, xhat: Tensor) -> Tensor:
        return torch.zeros(xhat.shape[0], 3, 1, dtype=xhat.dtype)

    @torch.jit.export
    def __getstate__(self) -> Tuple[Tensor, bool]:
        return (self.weight, self.training)

    @torch.jit.export
    def __setstate__(self, state: Tuple[Tensor, bool]) -> None:
        self.weight = state[0]
        self.training = state[1]
        i = 0
        while True:
            i += 1


class ForeignForward(torch.nn.Module):
    """A module whose ``forward`` is not a gain network's (and says so when it runs)."""

    def __init__(self) -> None:
        super().__init__()
        self.weight = torch.nn.Parameter(torch.zeros(5000, dtype=torch.float64))

    def forward(self, t: Tensor, u: Tensor, y: Tensor, yhat: Tensor, xhat: Tensor) -> Tensor:
        print("FOREIGN CODE RAN")
        return torch.zeros(xhat.shape[0], 3, 1, dtype=xhat.dtype)


# Loads argv[1] as the observer node does, then calls the module once as its first tick does.
_LOAD_AND_RUN = """
import sys, time
import torch
from nn_smo_ros.core.model_file import ModelFileError, load_model
start = time.perf_counter()
try:
    module, _ = load_model(sys.argv[1])
except ModelFileError as err:
    print(f"REFUSED after {1e3 * (time.perf_counter() - start):.1f} ms: {err}")
    sys.exit(3)
z = torch.zeros(1, 1, dtype=torch.float64)
module(z, torch.zeros(1, 0, dtype=torch.float64), z, z, torch.zeros(1, 3, dtype=torch.float64))
print("LOADED AND RAN")
"""


def _load_in_subprocess(path: Path, timeout: float = 90.0) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(Path(nn_smo_ros.__file__).resolve().parents[1])}
    try:  # run() SIGKILLs on timeout: a loop inside torch.jit.load ignores SIGTERM and SIGINT
        return subprocess.run([sys.executable, "-c", _LOAD_AND_RUN, str(path)], env=env,
                              capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        pytest.fail(f"loading {path.name} hung for {timeout:.0f} s: its code ran")


def _hostile(module: torch.nn.Module, path: Path) -> Path:
    """Script ``module`` and save it with a shipped model's metadata, as a forger would."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", category=DeprecationWarning)
        torch.jit.save(torch.jit.script(module), str(path),
                       _extra_files={"metadata.json": _metadata_of(SHIPPED)})
    return path


def test_looping_setstate_is_refused_before_it_runs(tmp_path):
    path = _hostile(LoopingSetstate(), tmp_path / "looping.pt")
    assert path.stat().st_size < 64 * 1024
    start = time.monotonic()
    r = _load_in_subprocess(path)
    assert r.returncode == 3 and "REFUSED" in r.stdout, (r.stdout, r.stderr)
    assert f"model file '{path}' has code 'code/__torch__/" in r.stdout, r.stdout
    assert "defining __setstate__, which torch runs while it reads the file" in r.stdout
    refused_ms = float(r.stdout.split("REFUSED after ")[1].split(" ms")[0])
    assert refused_ms < 5000, r.stdout  # measured: 80-160 ms, the first export's scripting
    assert time.monotonic() - start < 90


def test_foreign_forward_is_refused_and_never_runs(tmp_path, trained):
    foreign = _hostile(ForeignForward(), tmp_path / "foreign.pt")
    # Subtler: a genuine export with one line added to its forward, all else untouched.
    edited = tmp_path / "edited.pt"
    touched = []

    def add_print(name, data):
        # Wherever this process's scripting put GainNetwork's forward (after other tests
        # scripted modules, its classes carry ___torch_mangle_N names in other members).
        if "/code/" in name and b"    parts = annotate(" in data:
            touched.append(name)
            return data.replace(b"    parts = annotate(",
                                b"    print(\"FOREIGN CODE RAN\")\n    parts = annotate(", 1)
        return data
    edited.write_bytes(_archive(trained[3].read_bytes(), add_print))
    assert len(touched) == 1, touched  # the edit happened, once
    for path, differs in ((foreign, "(has ForeignForward; lacks GainNetwork, Linear"),
                          (edited, "(changes GainNetwork)")):
        r = _load_in_subprocess(path)
        assert "FOREIGN CODE RAN" not in r.stdout + r.stderr, (r.stdout, r.stderr)
        assert r.returncode == 3, (r.stdout, r.stderr)
        assert (f"model file '{path}' has TorchScript code that this nn_smo_ros does not "
                f"export for its architecture {differs}") in r.stdout, r.stdout
        assert "refused before any of it runs" in r.stdout


def test_sha256_is_checked(trained):
    path = trained[3]
    load_model(path, sha256_of(path))
    load_model(path, sha256_of(path).upper())
    with pytest.raises(ModelFileError, match="has SHA-256 .* but the configuration expects 00ff"):
        load_model(path, "00ff")


def test_the_bytes_hashed_are_the_bytes_loaded(tmp_path):
    """
    Check that the bytes hashed are the bytes loaded.

    The model file is a FIFO: its first reader gets the model whose SHA-256 is
    configured; a second open (a loader that hashes, then reads again to load) would get
    another model after 20 s, as if the file were swapped between the check and the use.
    The loader must open it once and load what it hashed.
    """
    from nn_smo_ros.core.model_file import load_model_file
    good = SHIPPED.read_bytes()
    swapped = (REPO / "models/paper/harmonic_oscillator_x1.pt").read_bytes()
    assert good != swapped and len(good) < 64 * 1024  # fits a pipe's buffer: no reader needed
    fifo = tmp_path / "model.pt"
    os.mkfifo(fifo)
    opens = []
    loaded_done = threading.Event()

    def serve():
        for content in (good, swapped):
            if content is swapped and loaded_done.wait(20):
                return  # the loader finished with one open
            with open(fifo, "wb") as f:  # blocks until a reader opens
                opens.append(len(content))
                f.write(content)
    writer = threading.Thread(target=serve, daemon=True)
    writer.start()
    try:
        loaded = load_model_file(fifo, hashlib.sha256(good).hexdigest())
    finally:
        loaded_done.set()
        if writer.is_alive():  # still waiting for a first reader: release it
            fd = os.open(fifo, os.O_RDONLY | os.O_NONBLOCK)
            writer.join(5)
            os.close(fd)
    assert len(opens) == 1, f"the loader opened the model file {len(opens)} times"
    assert loaded.sha256 == hashlib.sha256(good).hexdigest()
    assert loaded.metadata == json.loads(_metadata_of(SHIPPED))
    expected, _ = load_model(SHIPPED)
    assert all(torch.equal(a, b) for a, b in zip(loaded.module.state_dict().values(),
                                                 expected.state_dict().values()))


def test_failed_save_keeps_the_existing_model(trained, monkeypatch):
    _, net, meta, path = trained
    before = path.read_bytes()

    def broken_save(*args, **kwargs):
        raise OSError("disk full")
    monkeypatch.setattr(torch.jit, "save", broken_save)
    with pytest.raises(OSError, match="disk full"):
        save_model(net, meta, path)
    assert path.read_bytes() == before
    assert sorted(p.name for p in path.parent.iterdir()) == ["tank.pt"]  # no temporary left


def _riccati_file(tmp_path: Path, smc: bool = True, recursion: str = "jacobian"
                  ) -> Tuple[RiccatiGain, Path]:
    plant = make_plant("reverse_duffing")
    gain = RiccatiGain(2, 1, q=1e-2, r=1e-3, p0=2.0, k0=0.8 if smc else 0.0,
                       boundary_layer=0.4, alpha=0.01, coefficients={"a": 1.0, "b": 1.0},
                       recursion=recursion)
    with torch.no_grad():
        gain.log_coefficient_scale.copy_(torch.tensor([0.1, -0.05], dtype=torch.float64))
        gain.log_q.add_(torch.tensor([0.0, 2.0], dtype=torch.float64))
    meta = build_riccati_metadata(plant, gain, 0.01, "rk4", {"best_loss": -3.0})
    return gain, save_model(gain, meta, tmp_path / "duffing_riccati.pt")


@pytest.mark.parametrize("smc, recursion", [(True, "jacobian"), (False, "jacobian"),
                                            (True, "unscented")])
def test_a_riccati_gain_round_trips_with_its_calibrated_model(tmp_path, smc, recursion):
    gain, path = _riccati_file(tmp_path, smc, recursion)
    loaded = load_model_file(path)
    meta = loaded.metadata
    assert meta["format"] == RICCATI_FORMAT
    assert meta["riccati_gain"]["coefficients"] == {"a": 1.0, "b": 1.0}  # the datasheet's
    assert meta["riccati_gain"]["values"] == gain.values()
    again = riccati_gain_from_model(loaded.module, meta)
    assert again.values() == gain.values()
    assert again.values()["coefficients"]["a"] == pytest.approx(1.0 * math.exp(0.1), rel=1e-15)
    assert again.smc is smc
    assert again.recursion == recursion == meta["riccati_gain"]["recursion"]
    # It is checked against the configured plant as a gain network is.
    assert check_model(meta, make_plant("reverse_duffing"), 0.01, "rk4") == []
    with pytest.raises(ModelMismatchError, match="plant: model 'reverse_duffing'"):
        check_model(meta, make_plant("sanfelice"), 0.01, "rk4")
    # A gain network's loader refuses it by name, and the Riccati loader a gain network.
    with pytest.raises(ModelFileError, match="not the 'nn_smo_ros.riccati_gain/1'"):
        riccati_gain_from_model(*load_model(SHIPPED))


@pytest.mark.filterwarnings("ignore:`torch.jit:DeprecationWarning")
def test_a_riccati_file_with_edited_code_is_refused_and_never_runs(tmp_path):
    _, path = _riccati_file(tmp_path)
    edited = tmp_path / "edited.pt"
    touched = []

    def add_print(name, data):
        if "/code/" in name and name.endswith(".py") and b"return torch.cat(" in data:
            touched.append(name)
            return data.replace(b"    return torch.cat(",
                                b"    print(\"FOREIGN CODE RAN\")\n    return torch.cat(", 1)
        return data
    edited.write_bytes(_archive(path.read_bytes(), add_print))
    assert len(touched) == 1, touched
    r = _load_in_subprocess(edited)
    assert "FOREIGN CODE RAN" not in r.stdout + r.stderr, (r.stdout, r.stderr)
    assert r.returncode == 3, (r.stdout, r.stderr)
    assert "(changes RiccatiGain)" in r.stdout and "refused before any of it runs" in r.stdout
    # Metadata that says another shape than the file's code is refused too.
    with zipfile.ZipFile(path) as z:
        top = z.namelist()[0].split("/")[0]
    meta = json.loads(_metadata_of(path))
    meta["riccati_gain"]["smc"] = False  # the code holds log_k0: a file of SMC on
    lying = tmp_path / "lying.pt"
    lying.write_bytes(_archive(path.read_bytes(), lambda n, b: (
        json.dumps(meta).encode() if n == f"{top}/extra/metadata.json" else b)))
    with pytest.raises(ModelFileError, match="TorchScript code that this nn_smo_ros does not"):
        load_model_file(lying)
    meta["riccati_gain"]["coefficients"] = {"a": "one"}
    lying.write_bytes(_archive(path.read_bytes(), lambda n, b: (
        json.dumps(meta).encode() if n == f"{top}/extra/metadata.json" else b)))
    with pytest.raises(ModelFileError, match="'riccati_gain.coefficients' must map"):
        load_model_file(lying)
    meta["riccati_gain"]["coefficients"] = {"a": 1.0, "b": 1.0}
    meta["riccati_gain"]["recursion"] = "sigma"
    lying.write_bytes(_archive(path.read_bytes(), lambda n, b: (
        json.dumps(meta).encode() if n == f"{top}/extra/metadata.json" else b)))
    with pytest.raises(ModelFileError, match=r"'riccati_gain.recursion' must be one of "
                                             r"\['jacobian', 'unscented'\], got \"sigma\""):
        load_model_file(lying)


def test_a_riccati_file_from_before_the_unscented_recursion_still_loads_as_the_jacobian_s():
    # Written by nn_smo_ros 76dcd11 (the recursion did not exist): same code, no metadata.
    path = Path(__file__).resolve().parent / "fixtures/riccati_before_recursion.pt"
    loaded = load_model_file(path)
    assert "recursion" not in loaded.metadata["riccati_gain"]
    gain = riccati_gain_from_model(loaded.module, loaded.metadata)
    assert gain.recursion == "jacobian" and gain.smc
    assert gain.values()["coefficients"] == pytest.approx(
        {"a": math.exp(0.1), "b": math.exp(-0.05)}, rel=1e-15)
