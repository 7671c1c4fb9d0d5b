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
The parameter reference, generated from the schema (:data:`nn_smo_ros.config.PARAMETERS`).

``python -m nn_smo_ros.parameter_docs`` prints it; ``--output docs/parameters.md`` writes
the documented copy, which a test keeps equal to the schema. One table per group, in the
schema's order: name, type, default, allowed values and description.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Dict, List, Optional

from .config import GROUP_DESCRIPTIONS, NODE_PARAMETERS, PARAMETERS, ParamSpec

#: What each group configures (the first line of its module in nn_smo_ros.config.groups).
GROUPS: Dict[str, str] = GROUP_DESCRIPTIONS


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _default(spec: ParamSpec) -> str:
    value = spec.default
    if isinstance(value, bool):
        return "`true`" if value else "`false`"
    if isinstance(value, str):
        return f"`'{value}'`" if value else "`''`"
    if isinstance(value, (list, tuple)):
        return f"`{list(value)}`"
    return f"`{value}`"


def _allowed(spec: ParamSpec) -> str:
    if spec.choices:
        return ", ".join(f"`{c}`" for c in spec.choices)
    if spec.low is not None and spec.high is not None:
        return f"{spec.low:g} … {spec.high:g}"
    if spec.low is not None:
        return f"≥ {spec.low:g}"
    if spec.high is not None:
        return f"≤ {spec.high:g}"
    return ""


def _declared_by(group: str) -> str:
    """Which nodes declare ``group``: all of it, or the names they pick."""
    nodes = []
    for node, selection in NODE_PARAMETERS.items():
        if group in selection:
            nodes.append(f"`{node}`")
        else:
            picked = [n for n in selection if n.startswith(group + ".")]
            if picked:
                nodes.append(f"`{node}` ({', '.join(f'`{n}`' for n in picked)})")
    return ("Declared by " + ", ".join(nodes) if nodes else "Declared by no node") + \
        "; the offline tools read every group."


def parameters_markdown() -> str:
    """Return the whole reference as markdown (one ``##`` section per parameter group)."""
    groups: Dict[str, List[ParamSpec]] = {}
    for spec in PARAMETERS:
        groups.setdefault(spec.name.split(".")[0], []).append(spec)
    lines = ["# Parameters", "",
             "Generated from the schema by `python -m nn_smo_ros.parameter_docs --output "
             "docs/parameters.md`; do not edit by hand (a test compares the two).", "",
             "Every executable reads these as ROS parameters (`--ros-args --params-file "
             "config/<system>.yaml`, `-p name:=value`) and the offline tools read the same "
             "YAML (`--config`, `--set name=value`). Values are checked at start-up: a wrong "
             "type, a value out of range or an unknown name (a typo) stops the node with "
             "an error naming it. Each node declares only the parameters it uses, so a "
             "parameter file can be shared by all of them and by the tools; the others "
             "are left undeclared, and ROS ignores them. Plant parameters "
             "(`plant.params.<name>`, floats) are declared from the plant's own defaults: "
             "the coefficients of the observer's model. `simulation.plant_params.<name>` "
             "sets the simulated plant's own (the truth, where it differs from the model: "
             "a model mismatch); see [plants](plants.md).", ""]
    lines += [f"- [`{g}.*`](#{g}): {GROUPS.get(g, '')}" for g in groups]
    for group, specs in groups.items():
        lines += ["", f"## {group}", "", GROUPS.get(group, ""), "", _declared_by(group),
                  "",
                  "| parameter | type | default | allowed | description |",
                  "|---|---|---|---|---|"]
        lines += [f"| `{s.name}` | {s.kind} | {_cell(_default(s))} | {_cell(_allowed(s))} | "
                  f"{_cell(s.description)} |" for s in specs]
    return "\n".join(lines) + "\n"


def main(argv: Optional[List[str]] = None) -> int:
    """``python -m nn_smo_ros.parameter_docs [--output FILE]``."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--output", type=Path, default=None,
                        help="file to write (default: print to stdout)")
    args = parser.parse_args(argv)
    text = parameters_markdown()
    if args.output is None:
        sys.stdout.write(text)
    else:
        args.output.write_text(text)
        print(f"wrote {args.output} ({len(PARAMETERS)} parameters)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
