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
Gain-network model files: TorchScript with the metadata embedded.

A model file is a ``torch.jit.script``-ed :class:`GainNetwork` saved with a JSON document
``metadata.json`` in its extra files. The metadata says which plant (name, output, parameters),
sizes, ``dt`` and integrator the network was trained for, its architecture, feature
normalisation, the training configuration and final loss, so that a loader can refuse a
model that does not fit the configured plant instead of silently estimating garbage.

A TorchScript file is code: ``torch.jit.load`` runs a scripted class's ``__setstate__`` while
it reads the file, and the module's ``forward`` is whatever the file says. :func:`load_model`
therefore reads the file once, hashes those bytes, and before any of it runs checks, with
:mod:`zipfile` and :mod:`pickletools` (neither runs anything), that the archive holds exactly
the code this package's exporter writes for the architecture its metadata names (a fresh
:class:`GainNetwork` of that architecture, scripted and saved in memory); only the weights
are the file's own. See docs/faults.md, "Model files and plugin plants are code".
"""
from __future__ import annotations

import functools
import hashlib
import io
import json
import math
import os
import pickletools
import re
import struct
import tempfile
import warnings
import zipfile
from pathlib import Path
from typing import (TYPE_CHECKING, Any, Dict, List, Mapping, NamedTuple, NoReturn, Optional,
                    Tuple, Union)

import torch

from .choices import RECURSIONS
from .errors import ModelFileError, ModelMismatchError
from .gain_network import GainNetwork
from .systems import Plant

if TYPE_CHECKING:
    from .riccati import RiccatiGain

FORMAT = "nn_smo_ros.gain_network/1"
#: The learned Riccati gain's constants (:class:`.riccati.RiccatiGain`), issue 17.
RICCATI_FORMAT = "nn_smo_ros.riccati_gain/1"
FORMATS = (FORMAT, RICCATI_FORMAT)
METADATA_FILE = "metadata.json"


def _script(module: torch.nn.Module) -> torch.jit.ScriptModule:
    # torch.jit is deprecated in torch 2.13 but remains the C++-loadable format we ship;
    # silence exactly that warning here, nothing else.
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", category=DeprecationWarning, message=r".*torch\.jit.*")
        return torch.jit.script(module)


def _jit_load(source: Union[str, io.BytesIO]) -> torch.jit.ScriptModule:
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", category=DeprecationWarning, message=r".*torch\.jit.*")
        return torch.jit.load(source, map_location="cpu")


def _jit_save(module: torch.jit.ScriptModule, path: Union[str, io.BytesIO],
              extra: Dict[str, str]) -> None:
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", category=DeprecationWarning, message=r".*torch\.jit.*")
        torch.jit.save(module, path, _extra_files=extra)


def package_version() -> str:
    """Return the installed nn_smo_ros version (or 'source' when run from a checkout)."""
    try:
        from importlib.metadata import version
        return version("nn_smo_ros")
    except Exception:  # noqa: BLE001 - not installed: running from the source tree
        return "source"


def _common_metadata(fmt: str, plant: Plant, dt: float, integrator: str) -> Dict[str, Any]:
    """Return the fields of both kinds' metadata: format, versions, the plant, dt, integrator."""
    return {
        "format": fmt,
        "package_version": package_version(),
        "torch_version": torch.__version__,
        "plant": plant.identity,
        "n": plant.n, "m": plant.m, "p": plant.p,
        "state_names": list(plant.state_names),
        "output_names": list(plant.output_names),
        "input_names": list(plant.input_names),
        "dt": float(dt),
        "integrator": integrator,
    }


def build_metadata(plant: Plant, gain_network: GainNetwork, dt: float, integrator: str,
                   observer: Mapping[str, Any], training: Mapping[str, Any]) -> Dict[str, Any]:
    """Metadata document for a model file (see module docstring)."""
    return {
        **_common_metadata(FORMAT, plant, dt, integrator),
        "observer": dict(observer),
        "gain_network": {**gain_network.spec(),
                         "feature_mean": gain_network.feature_mean.tolist(),
                         "feature_scale": gain_network.feature_scale.tolist()},
        "training": dict(training),
    }


def trained_settings(metadata: Mapping[str, Any]) -> Dict[str, Any]:
    """
    Return the parameter overrides that run a gain-network model file as it was trained.

    Its ``observer.mode`` (nn or nn_smc), SMC gains and integrator, from ``metadata``, for
    a configuration whose own model is another design (the configurations run the learned
    Riccati gain; the gain networks are shipped under ``models/gain_network``).
    """
    observer = metadata["observer"]
    return {"observer.mode": observer["mode"], "observer.k0": observer["k0"],
            "observer.alpha": observer["alpha"],
            "observer.boundary_layer": observer["boundary_layer"],
            "observer.integrator": metadata["integrator"], "training.design": "gain_network"}


def build_riccati_metadata(plant: Plant, gain: "RiccatiGain", dt: float, integrator: str,
                           training: Mapping[str, Any]) -> Dict[str, Any]:
    """
    Metadata document for a Riccati-gain model file (see :func:`build_metadata`).

    ``plant`` is the datasheet's model the gain was trained on; the calibrated
    coefficients are the gain's own (``riccati_gain.values.coefficients``).
    """
    return {
        **_common_metadata(RICCATI_FORMAT, plant, dt, integrator),
        "riccati_gain": {**gain.spec(), "values": gain.values()},
        "training": dict(training),
    }


def _write_atomically(path: Path, write) -> Path:
    """
    Call ``write(tmp)`` on a file next to ``path``, then rename it over ``path``.

    A failure never leaves a half-written file or destroys an existing model.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=str(path.parent))
    os.close(fd)
    try:
        write(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes it private; a model is a shared file
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def save_model(gain_network: torch.nn.Module, metadata: Mapping[str, Any],
               path: os.PathLike) -> Path:
    """
    Script ``gain_network`` and write it with ``metadata`` to ``path``, atomically.

    ``gain_network`` is a :class:`GainNetwork` (metadata of :func:`build_metadata`) or a
    :class:`.riccati.RiccatiGain` (:func:`build_riccati_metadata`).
    """
    scripted = _script(gain_network.eval())
    text = json.dumps(metadata, indent=2, sort_keys=True)
    return _write_atomically(Path(path),
                             lambda tmp: _jit_save(scripted, tmp, {METADATA_FILE: text}))


def copy_model(source: os.PathLike, path: os.PathLike) -> Path:
    """Copy the model file ``source`` to ``path``, atomically (as :func:`save_model`)."""
    data = Path(source).read_bytes()
    return _write_atomically(Path(path), lambda tmp: Path(tmp).write_bytes(data))


def sha256_of(path: os.PathLike) -> str:
    """
    Return the hex SHA-256 of a file.

    For callers that watch a file; :func:`load_model` hashes the bytes it loads instead.
    """
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


class ModelFileWatch:
    """
    Watches a loaded model file for changes on disk.

    It is never reloaded: a node keeps the model it validated at start-up, and says so.

    Cheap to poll: the size and mtime first, the SHA-256 only when they moved.
    ``state`` is ``'unchanged'``, ``'changed on disk (sha256 ...)'`` or ``'missing on
    disk'``; :meth:`check` returns a warning once per new content, else None.
    """

    def __init__(self, path: os.PathLike, loaded_sha256: str) -> None:
        self.path = Path(path)
        self.loaded_sha256 = loaded_sha256
        self.state = "unchanged"
        self._seen = self._signature()
        self._warned: set = set()

    def _signature(self):
        try:
            st = os.stat(self.path)
            return (st.st_size, st.st_mtime_ns)
        except OSError:
            return None

    def check(self) -> Optional[str]:
        """Poll the file; the warning to log if its content changed to something new."""
        seen = self._signature()
        if seen == self._seen:
            return None
        self._seen = seen
        try:
            now = sha256_of(self.path) if seen is not None else None
        except OSError:
            now = None
        if now == self.loaded_sha256:
            self.state = "unchanged"  # touched, or put back: same content
            return None
        self.state = f"changed on disk (sha256 {now})" if now else "missing on disk"
        if now in self._warned:
            return None
        self._warned.add(now)
        what = (f"changed on disk since it was loaded (loaded sha256 {self.loaded_sha256}, "
                f"now {now})" if now else
                f"is gone since it was loaded (loaded sha256 {self.loaded_sha256})")
        return (f"model file {self.path} {what}; still using the loaded model; restart to "
                "use the new one")


# ---- the archive as a trust boundary ----------------------------------------------------
# A gain-network file is about 50 KB (the largest member, a 64 x 64 float64 weight, 32 KB).
# The cap only keeps a hostile file from exhausting memory (a zip bomb, /dev/zero).
_MAX_FILE_BYTES = 256 << 20  # also the most its members may inflate to, all together
_MAX_DIMENSION = 1000  # states, outputs or inputs of a plant (the shipped ones: 2 to 3)
# Of the members besides code/, data/ and extra/ (whose set must be a fresh export's),
# the one whose content differs between saves: a random id, read as a string.
_HARMLESS_IDS = {".data/serialization_id"}
# TorchScript names the second class of a qualified name it compiles in a process (another
# Linear shape, another GainNetwork) '<module>.___torch_mangle_<k>.<Class>', k a
# process-wide counter: the numbers depend on what the process scripted before, so code is
# compared up to a consistent renaming of its classes.
_MANGLE = re.compile(r"\.___torch_mangle_\d+(?=\.)")
_TYPE_REF = re.compile(r"__torch__(?:\.[A-Za-z_]\w*)+")
_CLASS_DEF = re.compile(r"^class ([A-Za-z_]\w*)\(", re.M)
# torch prints a class's Final constants (Linear's in/out_features) in the order of a Python
# set, which changes with PYTHONHASHSEED: their order is not compared.
_CONSTANT_LINE = re.compile(r"^\s+\w+ : Final\[")
# What torch's own unpickler may be asked to build, besides the archive's scripted classes:
# tensors from storages, ordered dicts, typed containers. None of these runs file code.
_DATA_GLOBALS = re.compile(r"torch\._utils _rebuild_tensor_v2|collections OrderedDict"
                           r"|torch\.jit\._pickle (restore_type_tag|build_[a-z]+list)"
                           r"|torch [A-Za-z0-9]*Storage")
_DEBUG_GLOBALS = re.compile(r"torch\.jit\._pickle build_intlist")  # source ranges only
# Pickle opcodes that import or build through a name torch does not write for a module.
_BANNED_OPCODES = {"INST", "OBJ", "STACK_GLOBAL", "EXT1", "EXT2", "EXT4", "PERSID"}
# Earlier exporters whose files this loader accepts, by the SHA-256 of their GainNetwork
# class's code (renamed as _canonical_code does). That text does not depend on the
# architecture, which lives in data.pkl and in torch's Linear and Sequential classes, and
# those are still compared with a fresh export. Both wrote 'free' networks only.
_EARLIER_GAIN_NETWORK_CODE = {
    # before the zero-initialised output layer (commit 26d3980): no output_init attribute;
    # 13 of the shipped models (most of models/paper/).
    "6aa76ca03ab3c1f4f70c02fa5ab2d90b098c6c13b42d506b8f7d4b7e2241996e": "before output_init",
    # before the high-gain structure (commit 291f7c9): forward has no high_gain branch;
    # models/paper/rossler_x2_dt0001.pt and models/sin_cos_oscillator_x1_plus_x2.pt.
    "10f96a67ba520719cdc63812d4598fa11f8c3caea1cf5032ad029dc8f5f1b52e": "before high_gain",
}
_ROOT = "__torch__.nn_smo_ros.core.gain_network.GainNetwork#0"


def _refuse(path: Path, what: str) -> ModelFileError:
    return ModelFileError(f"model file '{path}' {what}")


def _read_once(path: Path) -> bytes:
    """Read the file's bytes once: what is hashed is what is loaded."""
    chunks: List[bytes] = []
    size = 0
    try:
        with open(path, "rb") as f:
            while size <= _MAX_FILE_BYTES:  # a pipe gives its bytes in pieces
                chunk = f.read(min(1 << 20, _MAX_FILE_BYTES + 1 - size))
                if not chunk:
                    break
                chunks.append(chunk)
                size += len(chunk)
    except FileNotFoundError:
        raise _refuse(path, "does not exist") from None
    except IsADirectoryError:
        raise _refuse(path, "is a directory, not a model file") from None
    except OSError as err:
        raise _refuse(path, f"cannot be read: {err.strerror or err}") from None
    if size > _MAX_FILE_BYTES:
        raise _refuse(path, f"is larger than {_MAX_FILE_BYTES >> 20} MiB; a gain-network "
                            "model is about 50 KB")
    return b"".join(chunks)


def _not_torchscript(path: Path, why: str) -> ModelFileError:
    return _refuse(path, f"is not a readable TorchScript archive (expected the zip archive "
                         f"torch.jit.save writes): {why}")


def _members(path: Path, data: bytes) -> Tuple[str, Dict[str, bytes]]:
    """
    ``(top folder, {name under it: bytes})`` of the zip archive ``data``.

    Refuses what would let torch's zip reader (miniz) see other members than Python's
    zipfile does: data before the archive or after its directory, duplicate names, names
    outside one top folder.
    """
    try:
        archive = zipfile.ZipFile(io.BytesIO(data))
        infos = archive.infolist()
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, ValueError) as err:
        raise _not_torchscript(path, str(err) or type(err).__name__) from None
    end = data[-22:]
    if end[:4] != b"PK\x05\x06" or end[20:22] != b"\0\0":
        raise _not_torchscript(path, "bytes or a comment follow the zip directory")
    directory = struct.unpack("<I", end[16:20])[0]
    if directory != getattr(archive, "start_dir", directory) or not data.startswith(b"PK\x03\x04"):
        raise _not_torchscript(path, "bytes precede the zip archive")
    names = [i.filename for i in infos]
    if not names:
        raise _not_torchscript(path, "the zip archive is empty")
    if len(set(names)) != len(names):
        raise _not_torchscript(path, "a member name occurs twice")
    declared = sum(i.file_size for i in infos)
    if declared > _MAX_FILE_BYTES:  # a zip bomb: refused before anything is inflated
        raise _not_torchscript(path, f"its members declare {declared} bytes in all")
    top = names[0].split("/", 1)[0]
    members: Dict[str, bytes] = {}
    for info in infos:
        name = info.filename
        inner = name[len(top) + 1:]
        if (not name.startswith(top + "/") or not inner or name.endswith("/") or "\\" in name
                or ".." in name.split("/")):
            raise _not_torchscript(path, f"member '{name}' is not a file in the archive's "
                                         f"one folder '{top}/'")
        if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
            raise _not_torchscript(path, f"member '{name}' uses zip compression "
                                         f"{info.compress_type}; torch writes 0 or 8")
        try:
            members[inner] = archive.read(info)  # checks the CRC and the local header's name
        except (zipfile.BadZipFile, EOFError, ValueError, NotImplementedError,
                RuntimeError) as err:  # RuntimeError: an encrypted member
            raise _not_torchscript(path, f"member '{name}': {err}") from None
    missing = [m for m in ("data.pkl", "constants.pkl", "version") if m not in members]
    if missing or not any(m.startswith("code/") for m in members):
        raise _not_torchscript(path, f"it has no {', '.join(missing) or 'code/'} (a zip "
                                     "archive, but not a TorchScript module)")
    return top, members


def _field(path: Path, metadata: Mapping[str, Any], key: str,
           kind: Union[type, Tuple[type, ...]], label: str = "") -> Any:
    """``metadata[key]``, refused unless of ``kind`` (a bool is no number)."""
    value = metadata.get(key)
    ok = (isinstance(value, kind)
          and not (kind in (int, float, (int, float)) and isinstance(value, bool)))
    if not ok:
        want = {int: "an integer", float: "a number", (int, float): "a number", str: "a string",
                list: "a list", dict: "an object"}[kind]
        found = "missing" if key not in metadata else f"{json.dumps(value)[:60]}"
        raise _refuse(path, f"has invalid metadata: '{label or key}' must be {want}, got {found}")
    return value


def _metadata(path: Path, top: str, members: Mapping[str, bytes]) -> Dict[str, Any]:
    """Return the metadata document, with the fields the loader and :func:`check_model` use."""
    text = members.get(f"extra/{METADATA_FILE}")
    if text is None:
        raise _refuse(path, f"carries no nn_smo_ros gain-network metadata (expected "
                            f"'{top}/extra/{METADATA_FILE}' with format '{FORMAT}')")
    try:
        metadata = json.loads(text.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise _refuse(path, f"has corrupt metadata: {err}") from None
    if not isinstance(metadata, dict) or metadata.get("format") not in FORMATS:
        found = metadata.get("format") if isinstance(metadata, dict) else type(metadata).__name__
        raise _refuse(path, f"carries no nn_smo_ros gain-network metadata (expected format "
                            f"'{FORMAT}' or '{RICCATI_FORMAT}', found {json.dumps(found)[:60]})")
    for key, least in (("n", 1), ("m", 1), ("p", 0)):
        if _field(path, metadata, key, int) < least:
            raise _refuse(path, f"has invalid metadata: '{key}' must be >= {least}, "
                                f"got {metadata[key]}")
    _field(path, metadata, "dt", (int, float))
    _field(path, metadata, "integrator", str)
    plant = _field(path, metadata, "plant", dict)
    _field(path, plant, "name", str, "plant.name")
    n, m, p = metadata["n"], metadata["m"], metadata["p"]
    if max(n, m, p) > _MAX_DIMENSION:
        raise _refuse(path, f"has invalid metadata: n = {n}, m = {m}, p = {p}; at most "
                            f"{_MAX_DIMENSION} each")
    if metadata["format"] == RICCATI_FORMAT:
        spec = _field(path, metadata, "riccati_gain", dict)
        _field(path, spec, "smc", bool, "riccati_gain.smc")
        _field(path, spec, "alpha", (int, float), "riccati_gain.alpha")
        # Files from before the unscented recursion carry none: the Jacobian's.
        recursion = spec.get("recursion", "jacobian")
        if recursion not in RECURSIONS:
            raise _refuse(path, "has invalid metadata: 'riccati_gain.recursion' must be one "
                                f"of {list(RECURSIONS)}, got {json.dumps(recursion)[:60]}")
        names = _field(path, spec, "coefficients", dict, "riccati_gain.coefficients")
        if len(names) > _MAX_DIMENSION or not all(
                isinstance(k, str) and isinstance(v, (int, float)) and not isinstance(v, bool)
                for k, v in names.items()):
            raise _refuse(path, "has invalid metadata: 'riccati_gain.coefficients' must map "
                                f"at most {_MAX_DIMENSION} names to their nominal values")
        return metadata
    spec = _field(path, metadata, "gain_network", dict)
    features = _field(path, spec, "features", list, "gain_network.features")
    if not all(isinstance(f, str) for f in features):
        raise _refuse(path, "has invalid metadata: 'gain_network.features' must be a list of "
                      "strings")
    for key, kind in (("hidden_width", int), ("hidden_layers", int), ("output_activation", str),
                      ("output_scale", (int, float))):
        _field(path, spec, key, kind, f"gain_network.{key}")
    for key, kind in (("output_init", str), ("structure", str), ("theta_init", (int, float)),
                      ("chain", list)):
        if key in spec:
            _field(path, spec, key, kind, f"gain_network.{key}")
    # The check builds a network of this architecture: sizes no file of this package has
    # are refused before they are allocated. A plant has at most _MAX_DIMENSION states,
    # outputs and inputs (checked above), and the file holds every weight (at least a
    # byte each).
    width, layers = spec["hidden_width"], spec["hidden_layers"]
    out = n * m if spec.get("structure", "free") == "free" else 1
    weights = max(layers - 1, 0) * width * width + max(width, 0) * (1 + out)
    held = sum(len(blob) for name, blob in members.items() if name.startswith("data/"))
    if weights > held:
        raise _refuse(path, f"has metadata describing a network of at least {weights} weights "
                            f"(hidden_width {width}, hidden_layers {layers}), more than its "
                            f"{held} bytes of tensors hold")
    return metadata


def _architecture(metadata: Mapping[str, Any]) -> str:
    """Return the metadata fields that decide the exported code, as a cache key."""
    if metadata["format"] == RICCATI_FORMAT:
        spec = metadata["riccati_gain"]
        return json.dumps({"format": RICCATI_FORMAT, "n": metadata["n"], "m": metadata["m"],
                           "p": metadata["p"], "smc": spec["smc"], "alpha": spec["alpha"],
                           "coefficients": spec["coefficients"]}, sort_keys=True)
    spec = metadata["gain_network"]
    keys = ("features", "hidden_width", "hidden_layers", "output_activation", "output_scale",
            "output_init", "structure", "theta_init", "chain")
    return json.dumps({"n": metadata["n"], "m": metadata["m"], "p": metadata["p"],
                       **{k: spec[k] for k in keys if k in spec}}, sort_keys=True)


def _fresh_gain_network(metadata: Mapping[str, Any]) -> GainNetwork:
    """Build a new float64 :class:`GainNetwork` of the architecture ``metadata`` describes."""
    spec = metadata["gain_network"]
    return GainNetwork(metadata["n"], metadata["m"], metadata["p"], features=spec["features"],
                       hidden_width=spec["hidden_width"], hidden_layers=spec["hidden_layers"],
                       output_activation=spec["output_activation"],
                       output_scale=spec["output_scale"],
                       output_init=spec.get("output_init", "xavier"),
                       structure=spec.get("structure", "free"),
                       theta_init=spec.get("theta_init", 1.0),
                       chain=spec.get("chain", [])).to(torch.float64)


def _pickle_ops(path: Path, name: str, blob: bytes, allowed: "re.Pattern[str]",
                classes: Mapping[str, str]) -> List[Tuple[str, Any]]:
    """
    Return the opcodes of the pickle ``name`` (parsed, never run).

    Refuses any import but ``allowed`` names and the archive's own scripted ``classes``.
    """
    try:
        ops = [(op.name, arg) for op, arg, _ in pickletools.genops(blob)]
    except Exception as err:  # noqa: BLE001 - pickletools raises ValueError and others
        raise _not_torchscript(path, f"member '{name}' is not a valid pickle: {err}") from None
    for op, arg in ops:
        if op in _BANNED_OPCODES:
            raise _refuse(path, f"has a pickle '{name}' with opcode {op}, which torch.jit.save "
                                "never writes")
        if op == "GLOBAL" and not (allowed.fullmatch(arg) or arg.replace(" ", ".") in classes):
            raise _refuse(path, f"has a pickle '{name}' that imports '{arg.replace(' ', '.')}'; "
                                "a gain-network model imports only torch's tensor builders "
                                "and its own scripted classes")
    return ops


def _classes(path: Path, members: Mapping[str, bytes]) -> Dict[str, str]:
    """``{qualified class name: code member defining it}`` over the archive's code/."""
    classes: Dict[str, str] = {}
    for name, blob in members.items():
        if not name.startswith("code/"):
            continue
        if name.endswith(".py.debug_pkl") and name[:-len(".debug_pkl")] in members:
            continue
        if not name.endswith(".py"):
            raise _refuse(path, f"has an unexpected member 'code/…/{name.rsplit('/', 1)[-1]}' "
                                "(torch writes code/**/*.py and their .debug_pkl)")
        try:
            text = blob.decode("utf-8")
        except UnicodeDecodeError:
            raise _refuse(path, f"has code '{name}' that is not UTF-8 text") from None
        namespace = name[len("code/"):-len(".py")].replace("/", ".")
        for cls in _CLASS_DEF.findall(text):
            classes[f"{namespace}.{cls}"] = name
    return classes


def _canonical_code(members: Mapping[str, bytes], classes: Mapping[str, str],
                    roots: List[str]) -> List[Tuple[Tuple[str, ...], str]]:
    """
    Return the code members with every scripted class renamed in walk order.

    A class is renamed by the order in which a walk from ``roots`` (data.pkl's classes, in
    its order) through the code meets it: two archives give the same list iff their code is
    the same up to torch's mangle numbers.

    Returns sorted ``(labels of the classes a member defines, its renamed text)``; a class
    the walk never meets keeps a '?'-marked name, so that unreachable code differs too.
    """
    labels: Dict[str, str] = {}
    count: Dict[str, int] = {}
    pending = list(reversed(roots))
    while pending:  # depth-first, references in text order
        q = pending.pop()
        if q in labels or q not in classes:
            continue
        base = _MANGLE.sub("", q)
        labels[q] = f"{base}#{count.get(base, 0)}"
        count[base] = count.get(base, 0) + 1
        text = members[classes[q]].decode("utf-8")
        pending.extend(reversed([r for r in _TYPE_REF.findall(text) if r not in labels]))
    files: Dict[str, List[str]] = {}
    for q, name in classes.items():
        files.setdefault(name, []).append(labels.get(q, "?" + q))
    code = [(tuple(sorted(files.get(name, []))),
             _sorted_constants(_TYPE_REF.sub(lambda m: labels.get(m.group(0), m.group(0)),
                                             blob.decode("utf-8"))))
            for name, blob in members.items() if name.startswith("code/") and name.endswith(".py")]
    return sorted(code)


def _sorted_constants(text: str) -> str:
    """``text`` with each run of consecutive Final-constant declarations sorted."""
    out: List[str] = []
    run: List[str] = []
    for line in text.splitlines(keepends=True):
        if _CONSTANT_LINE.match(line):
            run.append(line)
            continue
        out += sorted(run) + [line]
        run = []
    return "".join(out + sorted(run))


def _data_roots(ops: List[Tuple[str, Any]]) -> List[str]:
    return [arg.replace(" ", ".") for op, arg in ops
            if op == "GLOBAL" and arg.startswith("__torch__")]


class _Reference(NamedTuple):
    """What the exporter writes for one architecture, less the weights."""

    code: List[Tuple[Tuple[str, ...], str]]
    members: Dict[str, bytes]  # the members besides code/, data/ and extra/


def _fresh_riccati_gain(metadata: Mapping[str, Any]) -> "RiccatiGain":
    """Build a new :class:`.riccati.RiccatiGain` of the shape ``metadata`` describes."""
    from .riccati import RiccatiGain
    spec = metadata["riccati_gain"]
    return RiccatiGain(metadata["n"], metadata["m"], k0=1.0 if spec["smc"] else 0.0,
                       alpha=spec["alpha"], coefficients=spec["coefficients"],
                       recursion=spec.get("recursion", "jacobian"))


@functools.lru_cache(maxsize=32)
def _reference(architecture: str) -> _Reference:
    metadata = json.loads(architecture)
    if metadata.get("format") == RICCATI_FORMAT:
        module: torch.nn.Module = _fresh_riccati_gain({**metadata, "riccati_gain": metadata})
    else:
        metadata = {"n": metadata.pop("n"), "m": metadata.pop("m"), "p": metadata.pop("p"),
                    "gain_network": metadata}
        module = _fresh_gain_network(metadata)
    buffer = io.BytesIO()
    _jit_save(_script(module.eval()), buffer, {})
    _, members = _members(Path("<fresh export>"), buffer.getvalue())
    classes = _classes(Path("<fresh export>"), members)
    ops = _pickle_ops(Path("<fresh export>"), "data.pkl", members["data.pkl"], _DATA_GLOBALS,
                      classes)
    return _Reference(_canonical_code(members, classes, _data_roots(ops)),
                      {k: v for k, v in members.items()
                       if not k.startswith(("code/", "data/", "extra/"))})


def _code_digest(code: List[Tuple[Tuple[str, ...], str]]) -> Optional[str]:
    """SHA-256 of the GainNetwork class's renamed code (None if the archive has none)."""
    text = dict(code).get((_ROOT,))
    return None if text is None else hashlib.sha256(text.encode("utf-8")).hexdigest()


def _check_archive(path: Path, members: Mapping[str, bytes], metadata: Mapping[str, Any]) -> None:
    """
    Refuse an archive whose code is not what this package's exporter writes.

    That is, what it writes for the architecture in ``metadata`` (see the module
    docstring); nothing of the archive runs here.
    """
    classes = _classes(path, members)
    for name in sorted(set(classes.values())):
        if "__setstate__" in members[name].decode("utf-8"):
            # Said by name (the comparison below refuses it too): torch runs it inside
            # torch.jit.load, where not even SIGTERM stops a loop.
            raise _refuse(path, f"has code '{name}' defining __setstate__, which torch runs "
                                "while it reads the file; the exporter writes none. Refused "
                                "before any of it runs")
    ops = _pickle_ops(path, "data.pkl", members["data.pkl"], _DATA_GLOBALS, classes)
    for name, blob in members.items():
        if name.endswith(".debug_pkl"):  # source ranges of the code, for error messages
            _pickle_ops(path, name, blob, _DEBUG_GLOBALS, {})
    try:  # the exporter's own code runs here, none of the file's
        reference = _reference(_architecture(metadata))
    except Exception as err:  # noqa: BLE001 - GainNetwork or torch refuse the architecture
        raise _refuse(path, f"has metadata describing no valid gain network: {err}") from None
    others = {k for k in members if not k.startswith(("code/", "data/", "extra/"))}
    unexpected = sorted(others - set(reference.members)
                        | {k for k in members
                           if k.startswith("extra/") and k != f"extra/{METADATA_FILE}"}
                        | {k for k in members if k.startswith("data/")
                           and not re.fullmatch(r"data/\d+", k)})
    if unexpected:
        raise _refuse(path, f"has unexpected member(s) {', '.join(unexpected)} (a gain-network "
                            f"model has {', '.join(sorted(reference.members))}, code/, data/<n> "
                            f"and extra/{METADATA_FILE})")
    code = _canonical_code(members, classes, _data_roots(ops))
    rest = [entry for entry in code if entry[0] != (_ROOT,)]
    reference_rest = [entry for entry in reference.code if entry[0] != (_ROOT,)]
    earlier = (metadata["format"] == FORMAT and rest == reference_rest
               and _code_digest(code) in _EARLIER_GAIN_NETWORK_CODE
               and metadata["gain_network"].get("structure", "free") == "free")
    if code != reference.code and not earlier:
        _refuse_code(path, metadata, code, reference.code)
    # torch writes the lowest file-format version the code's operators need: the same code
    # has the same; and constants.pkl holds the code's tensor constants (none, '()').
    for name in sorted(set(reference.members) - _HARMLESS_IDS - {"data.pkl"}):
        if name not in members:
            raise _refuse(path, f"has no '{name}' member (torch.jit.save writes one)")
        if members[name] != reference.members[name]:
            raise _refuse(path, f"has a '{name}' member that differs from the exporter's "
                                f"({members[name][:40]!r}, expected "
                                f"{reference.members[name][:40]!r})")


def _refuse_code(path: Path, metadata: Mapping[str, Any], code: List[Tuple[Tuple[str, ...], str]],
                 expected: List[Tuple[Tuple[str, ...], str]]) -> NoReturn:
    def short(labels: Tuple[str, ...]) -> str:  # '...linear.Linear#1' -> 'Linear#1'
        return "+".join(label.rsplit(".", 1)[-1].replace("#0", "").lstrip("?")
                        for label in labels) or "(no class)"
    theirs, ours = dict(code), dict(expected)
    parts = [f"{what} {', '.join(sorted(short(k) for k in keys))}" for what, keys in (
        ("has", set(theirs) - set(ours)), ("lacks", set(ours) - set(theirs)),
        ("changes", {k for k in set(theirs) & set(ours) if theirs[k] != ours[k]})) if keys]
    raise _refuse(path, f"has TorchScript code that this nn_smo_ros does not export for its "
                        f"architecture ({'; '.join(parts)}); refused before any of it runs. "
                        f"(Written with torch {metadata.get('torch_version', '?')} and "
                        f"nn_smo_ros {metadata.get('package_version', '?')}; this is torch "
                        f"{torch.__version__})")


class LoadedModel(NamedTuple):
    """A model file as :func:`load_model_file` loaded it."""

    module: torch.jit.ScriptModule  # the scripted gain network, in eval mode
    metadata: Dict[str, Any]
    sha256: str  # hex SHA-256 of the bytes that were checked and loaded


def load_model_file(path: os.PathLike, expected_sha256: str = "") -> LoadedModel:
    """
    Load a model file, refusing one whose code is not this package's exporter's.

    The file is read once; its SHA-256 (checked against ``expected_sha256`` when given) is
    of those bytes, and those bytes are what is validated and then loaded from memory.

    Raises
    ------
    ModelFileError
        The file is missing or unreadable, its SHA-256 differs from ``expected_sha256``,
        it is not a TorchScript archive, it carries no valid gain-network metadata, or its
        code is not what :func:`save_model` writes for that architecture.

    """
    path = Path(path)
    data = _read_once(path)
    actual = hashlib.sha256(data).hexdigest()
    if expected_sha256 and actual != expected_sha256.lower():
        raise ModelFileError(f"model file '{path}' has SHA-256 {actual}, "
                             f"but the configuration expects {expected_sha256}")
    top, members = _members(path, data)
    metadata = _metadata(path, top, members)
    _check_archive(path, members, metadata)
    try:
        module = _jit_load(io.BytesIO(data))
    except Exception as err:  # noqa: BLE001 - torch raises RuntimeError/ValueError variants
        raise _not_torchscript(path, str(err).splitlines()[0] if str(err)
                               else type(err).__name__) from err
    module.eval()
    return LoadedModel(module, metadata, actual)


def load_model(path: os.PathLike,
               expected_sha256: str = "") -> Tuple[torch.jit.ScriptModule, Dict[str, Any]]:
    """
    Load a model file; returns ``(scripted gain network, metadata)``.

    See :func:`load_model_file` (which also returns the SHA-256 of what it loaded).

    Raises
    ------
    ModelFileError
        The file is missing, its SHA-256 differs from ``expected_sha256`` (when given), it
        is not a TorchScript archive, it carries no valid gain-network metadata, or its code
        is not what this package's exporter writes.

    """
    loaded = load_model_file(path, expected_sha256)
    return loaded.module, loaded.metadata


def _close(a: float, b: float) -> bool:
    return math.isclose(float(a), float(b), rel_tol=1e-9, abs_tol=1e-12)


def model_mismatches(metadata: Mapping[str, Any], plant: Plant, dt: Optional[float] = None,
                     integrator: Optional[str] = None) -> List[str]:
    """List what differs between a model's metadata and the configured plant (empty if it fits)."""
    diffs: List[str] = []
    mp = metadata.get("plant", {})
    if mp.get("name") != plant.name:
        diffs.append(f"plant: model '{mp.get('name')}', configured '{plant.name}'")
    if mp.get("output") != plant.output_variant:
        diffs.append(f"output: model '{mp.get('output')}', configured '{plant.output_variant}'")
    # A model written before its plant declared a coefficient was trained with the default
    # (the equation as the paper writes it, without the coefficient).
    trained = {**plant.default_params, **mp.get("params", {})}
    for key in sorted(set(trained) | set(plant.params)):
        a, b = trained.get(key), plant.params.get(key)
        if a is None or b is None or not _close(a, b):
            diffs.append(f"plant parameter {key}: model {a}, configured {b}")
    for key, value in (("n", plant.n), ("m", plant.m), ("p", plant.p)):
        if metadata.get(key) != value:
            diffs.append(f"{key}: model {metadata.get(key)}, configured {value}")
    if dt is not None and not _close(metadata.get("dt", math.nan), dt):
        diffs.append(f"dt: model {metadata.get('dt')} s, configured {dt} s")
    if integrator is not None and metadata.get("integrator") != integrator:
        diffs.append(f"integrator: model '{metadata.get('integrator')}', "
                     f"configured '{integrator}'")
    return diffs


#: How :func:`model_mismatches` begins a difference of a plant coefficient.
PARAMETER_DIFFERENCE = "plant parameter "


def check_model(metadata: Mapping[str, Any], plant: Plant, dt: Optional[float] = None,
                integrator: Optional[str] = None, source: str = "model",
                accept_params: bool = False) -> List[str]:
    """
    Raise :class:`ModelMismatchError` listing every difference, if there is any.

    With ``accept_params``, differences of the plant's coefficients alone are accepted:
    they are returned (for a warning) instead of raised; any other difference still raises.
    """
    diffs = model_mismatches(metadata, plant, dt, integrator)
    accepted = [d for d in diffs if d.startswith(PARAMETER_DIFFERENCE)] if accept_params else []
    refused = [d for d in diffs if d not in accepted]
    if refused:
        only_params = all(d.startswith(PARAMETER_DIFFERENCE) for d in refused)
        raise ModelMismatchError(
            f"{source} does not fit the configured plant: " + "; ".join(refused)
            + (" (observer.accept_model_params: true uses it anyway)" if only_params else ""))
    return accepted


def riccati_gain_from_model(module: torch.nn.Module, metadata: Mapping[str, Any]
                            ) -> "RiccatiGain":
    """Rebuild the eager :class:`.riccati.RiccatiGain` of a loaded Riccati-gain model file."""
    if metadata.get("format") != RICCATI_FORMAT:
        raise ModelFileError(f"the model file holds a '{metadata.get('format')}', not the "
                             f"'{RICCATI_FORMAT}' a Riccati observer needs")
    gain = _fresh_riccati_gain(metadata)
    gain.load_state_dict(module.state_dict())
    return gain


def gain_network_from_model(module: torch.nn.Module, metadata: Mapping[str, Any]) -> GainNetwork:
    """Rebuild an eager :class:`GainNetwork` from a loaded model (for fine-tuning, fast paths)."""
    net = _fresh_gain_network(metadata)
    # A scripted file also carries the buffers the eager module does not save (the
    # high-gain placement of a 'free' network): its own state is what it saves.
    own = net.state_dict()
    net.load_state_dict({k: v for k, v in module.state_dict().items() if k in own})
    return net
