"""Gain-network model files: TorchScript with the metadata embedded.

A model file is a ``torch.jit.script``-ed :class:`GainNetwork` saved with a JSON document
``metadata.json`` in its extra files. The metadata says which plant (name, output, parameters),
sizes, ``dt`` and integrator the network was trained for, its architecture, feature
normalisation, the training configuration and final loss, so that a loader can refuse a
model that does not fit the configured plant instead of silently estimating garbage.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile
import warnings
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Tuple

import torch

from .gain_network import GainNetwork
from .systems import Plant

FORMAT = "nn_smo_ros.gain_network/1"
METADATA_FILE = "metadata.json"


class ModelFileError(ValueError):
    """A model file that is missing, unreadable, or not a gain-network model."""


class ModelMismatchError(ModelFileError):
    """A model file trained for another plant, output, dt or integrator."""


def _script(module: torch.nn.Module) -> torch.jit.ScriptModule:
    # torch.jit is deprecated in torch 2.13 but remains the C++-loadable format we ship;
    # silence exactly that warning here, nothing else.
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", category=DeprecationWarning, message=r".*torch\.jit.*")
        return torch.jit.script(module)


def _jit_load(path: str, extra: Dict[str, Any]) -> torch.jit.ScriptModule:
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", category=DeprecationWarning, message=r".*torch\.jit.*")
        return torch.jit.load(path, map_location="cpu", _extra_files=extra)


def _jit_save(module: torch.jit.ScriptModule, path: str, extra: Dict[str, str]) -> None:
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", category=DeprecationWarning, message=r".*torch\.jit.*")
        torch.jit.save(module, path, _extra_files=extra)


def package_version() -> str:
    """The installed nn_smo_ros version (or 'source' when run from a checkout)."""
    try:
        from importlib.metadata import version
        return version("nn_smo_ros")
    except Exception:  # noqa: BLE001 - not installed: running from the source tree
        return "source"


def build_metadata(plant: Plant, gain_network: GainNetwork, dt: float, integrator: str,
                   observer: Mapping[str, Any], training: Mapping[str, Any]) -> Dict[str, Any]:
    """Metadata document for a model file (see module docstring)."""
    return {
        "format": FORMAT,
        "package_version": package_version(),
        "torch_version": torch.__version__,
        "plant": plant.identity,
        "n": plant.n, "m": plant.m, "p": plant.p,
        "state_names": list(plant.state_names),
        "output_names": list(plant.output_names),
        "input_names": list(plant.input_names),
        "dt": float(dt),
        "integrator": integrator,
        "observer": dict(observer),
        "gain_network": {**gain_network.spec(),
                         "feature_mean": gain_network.feature_mean.tolist(),
                         "feature_scale": gain_network.feature_scale.tolist()},
        "training": dict(training),
    }


def _write_atomically(path: Path, write) -> Path:
    """Call ``write(tmp)`` on a file next to ``path``, then rename it over ``path``: a
    failure never leaves a half-written file or destroys an existing model."""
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


def save_model(gain_network: GainNetwork, metadata: Mapping[str, Any], path: os.PathLike) -> Path:
    """Script ``gain_network`` and write it with ``metadata`` to ``path``, atomically."""
    scripted = _script(gain_network.eval())
    text = json.dumps(metadata, indent=2, sort_keys=True)
    return _write_atomically(Path(path), lambda tmp: _jit_save(scripted, tmp, {METADATA_FILE: text}))


def copy_model(source: os.PathLike, path: os.PathLike) -> Path:
    """Copy the model file ``source`` to ``path``, atomically (as :func:`save_model`)."""
    data = Path(source).read_bytes()
    return _write_atomically(Path(path), lambda tmp: Path(tmp).write_bytes(data))


def sha256_of(path: os.PathLike) -> str:
    """Hex SHA-256 of a file."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def load_model(path: os.PathLike, expected_sha256: str = "") -> Tuple[torch.jit.ScriptModule, Dict[str, Any]]:
    """Load a model file; returns ``(scripted gain network, metadata)``.

    Raises
    ------
    ModelFileError
        The file is missing, its SHA-256 differs from ``expected_sha256`` (when given), it
        is not a TorchScript archive, or it carries no valid gain-network metadata.
    """
    path = Path(path)
    if not path.is_file():
        raise ModelFileError(f"model file '{path}' does not exist")
    if expected_sha256:
        actual = sha256_of(path)
        if actual.lower() != expected_sha256.lower():
            raise ModelFileError(f"model file '{path}' has SHA-256 {actual}, "
                                 f"but the configuration expects {expected_sha256}")
    extra = {METADATA_FILE: ""}
    try:
        module = _jit_load(str(path), extra)
    except Exception as err:  # noqa: BLE001 - torch raises RuntimeError/ValueError variants
        raise ModelFileError(f"model file '{path}' is not a readable TorchScript archive: "
                             f"{str(err).splitlines()[0] if str(err) else type(err).__name__}") from err
    try:
        metadata = json.loads(extra[METADATA_FILE] or "null")
    except json.JSONDecodeError as err:
        raise ModelFileError(f"model file '{path}' has corrupt metadata: {err}") from err
    if not isinstance(metadata, dict) or metadata.get("format") != FORMAT:
        raise ModelFileError(f"model file '{path}' carries no nn_smo_ros gain-network metadata "
                             f"(expected format '{FORMAT}')")
    module.eval()
    return module, metadata


def _close(a: float, b: float) -> bool:
    return math.isclose(float(a), float(b), rel_tol=1e-9, abs_tol=1e-12)


def model_mismatches(metadata: Mapping[str, Any], plant: Plant, dt: Optional[float] = None,
                     integrator: Optional[str] = None) -> List[str]:
    """What differs between a model's metadata and the configured plant (empty if it fits)."""
    diffs: List[str] = []
    mp = metadata.get("plant", {})
    if mp.get("name") != plant.name:
        diffs.append(f"plant: model '{mp.get('name')}', configured '{plant.name}'")
    if mp.get("output") != plant.output_variant:
        diffs.append(f"output: model '{mp.get('output')}', configured '{plant.output_variant}'")
    for key in sorted(set(mp.get("params", {})) | set(plant.params)):
        a, b = mp.get("params", {}).get(key), plant.params.get(key)
        if a is None or b is None or not _close(a, b):
            diffs.append(f"plant parameter {key}: model {a}, configured {b}")
    for key, value in (("n", plant.n), ("m", plant.m), ("p", plant.p)):
        if metadata.get(key) != value:
            diffs.append(f"{key}: model {metadata.get(key)}, configured {value}")
    if dt is not None and not _close(metadata.get("dt", math.nan), dt):
        diffs.append(f"dt: model {metadata.get('dt')} s, configured {dt} s")
    if integrator is not None and metadata.get("integrator") != integrator:
        diffs.append(f"integrator: model '{metadata.get('integrator')}', configured '{integrator}'")
    return diffs


def check_model(metadata: Mapping[str, Any], plant: Plant, dt: Optional[float] = None,
                integrator: Optional[str] = None, source: str = "model") -> None:
    """Raise :class:`ModelMismatchError` listing every difference, if there is any."""
    diffs = model_mismatches(metadata, plant, dt, integrator)
    if diffs:
        raise ModelMismatchError(f"{source} does not fit the configured plant: " + "; ".join(diffs))


def gain_network_from_model(module: torch.nn.Module, metadata: Mapping[str, Any]) -> GainNetwork:
    """Rebuild an eager :class:`GainNetwork` from a loaded model (for fine-tuning, fast paths)."""
    spec = metadata["gain_network"]
    net = GainNetwork(metadata["n"], metadata["m"], metadata["p"], features=spec["features"],
                      hidden_width=spec["hidden_width"], hidden_layers=spec["hidden_layers"],
                      output_activation=spec["output_activation"],
                      output_scale=spec["output_scale"],
                      structure=spec.get("structure", "free"),
                      theta_init=spec.get("theta_init", 1.0),
                      chain=spec.get("chain", [])).to(torch.float64)
    # A scripted file also carries the buffers the eager module does not save (the
    # high-gain placement of a 'free' network): its own state is what it saves.
    own = net.state_dict()
    net.load_state_dict({k: v for k, v in module.state_dict().items() if k in own})
    return net
