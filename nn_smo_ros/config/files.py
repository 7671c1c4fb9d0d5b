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

"""Parameter files (ROS 2 YAML) and the package's installed files."""
from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import yaml

from .schema import ConfigError, ParamSpec
from .settings import Config

PACKAGE = "nn_smo_ros"


def flatten(tree: Mapping[str, Any], prefix: str = "") -> Dict[str, Any]:
    """Nested dict -> dotted keys, as ROS reads a parameter file."""
    out: Dict[str, Any] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten(value, name + "."))
        else:
            out[name] = value
    return out


def read_parameter_file(path: os.PathLike, node_name: str = "") -> Dict[str, Any]:
    """
    Dotted parameters from a ROS 2 parameter file.

    Sections ``/**`` (all nodes) are merged first, then the section of ``node_name``
    (with or without a leading slash), as ``--params-file`` does.
    """
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"configuration file '{path}' does not exist") from None
    except yaml.YAMLError as err:
        raise ConfigError(f"configuration file '{path}' is not valid YAML: {err}") from err
    if not isinstance(doc, dict):
        raise ConfigError(f"configuration file '{path}' must map node names to "
                          "'ros__parameters:' sections (e.g. '/**:')")
    merged: Dict[str, Any] = {}
    sections = [k for k in doc if k in ("/**", "**")]
    if node_name:
        sections += [k for k in doc if k.lstrip("/") == node_name.lstrip("/")]
    for key in sections:
        section = doc[key]
        if not isinstance(section, dict) or "ros__parameters" not in section:
            raise ConfigError(f"configuration file '{path}': section '{key}' "
                              "has no 'ros__parameters'")
        merged.update(flatten(section["ros__parameters"] or {}))
    if not sections:
        raise ConfigError(f"configuration file '{path}' has no '/**' section"
                          + (f" and no '{node_name}' section" if node_name else ""))
    return merged


def load_config(path: Optional[os.PathLike], node_name: str = "",
                overrides: Optional[Mapping[str, Any]] = None,
                extra_specs: Sequence[ParamSpec] = ()) -> Config:
    """Read and validate a parameter file (or defaults only, when ``path`` is None)."""
    values = read_parameter_file(path, node_name) if path else {}
    values.update(overrides or {})
    return Config(values, extra_specs, source=str(path) if path else "defaults")


def parse_override(text: str) -> Tuple[str, Any]:
    """``name=value`` from the command line, the value read as YAML (``k0=2.5``, ``x0=[1,2]``)."""
    name, sep, raw = text.partition("=")
    if not sep or not name:
        raise ConfigError(f"override '{text}' must look like name=value (e.g. observer.k0=2.5)")
    return name.strip(), yaml.safe_load(raw)


# ---- installed files -------------------------------------------------------------------
def share_directories() -> List[Path]:
    """Where this package's config/ and models/ may be: ament index, prefix, source tree."""
    dirs: List[Path] = []
    try:
        from ament_index_python.packages import get_package_share_directory
        dirs.append(Path(get_package_share_directory(PACKAGE)))
    except Exception:  # noqa: BLE001 - not on AMENT_PREFIX_PATH (pip install, source tree)
        pass
    dirs.append(Path(sys.prefix) / "share" / PACKAGE)
    dirs.append(Path(__file__).resolve().parents[2])  # a source checkout
    return [d for d in dirs if d.is_dir()]


def resolve_share_file(name: str, subdir: str) -> Path:
    """
    Resolve ``name``: the path as given if it exists, else ``<share>/<subdir>/<name>``.

    ConfigError if neither exists.
    """
    candidate = Path(name).expanduser()
    if candidate.is_file():
        return candidate
    tried = [candidate]
    if not candidate.is_absolute():
        for share in share_directories():
            p = share / subdir / name
            tried.append(p)
            if p.is_file():
                return p
    raise ConfigError(f"cannot find '{name}'; looked at " + ", ".join(str(p) for p in tried))
