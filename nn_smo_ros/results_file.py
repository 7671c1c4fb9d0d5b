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
The JSON files the bench and the benchmarks write their results to, and read back.

A name ending in ``.gz`` is gzip-compressed: the large saved results under ``docs/`` (each
comparison's per-run metrics, the soak's series) are about a fifth of their size so, and
the compression is deterministic (no file name or time in its header), so the same result
written again is the same file.
"""
from __future__ import annotations

import gzip
import json
from pathlib import Path
from typing import Any, Optional


def dump_json(data: Any, path: Path, indent: Optional[int] = None) -> Path:
    """
    Write ``data`` as JSON at ``path`` (folders created); return the path.

    Compact unless ``indent``; numbers that JSON lacks (NumPy's) as floats; gzip-compressed
    where the name ends in ``.gz``.
    """
    path = Path(path)
    text = json.dumps(data, default=float, indent=indent,
                      separators=None if indent else (",", ":"))
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix == ".gz":
        path.write_bytes(gzip.compress(text.encode(), compresslevel=9, mtime=0))
    else:
        path.write_text(text)
    return path


def load_json(path: Path) -> Any:
    """Return the JSON at ``path``, gzip-compressed where its name ends in ``.gz``."""
    path = Path(path)
    if path.suffix == ".gz":
        return json.loads(gzip.decompress(path.read_bytes()))
    return json.loads(path.read_text())


def saved_json(folder: Path, stem: str) -> Path:
    """
    Return where the result ``<stem>`` lies in ``folder``.

    ``<stem>.json.gz``, or an older uncompressed ``<stem>.json`` where only that exists.
    """
    compressed = Path(folder) / f"{stem}.json.gz"
    plain = compressed.with_suffix("")
    return plain if plain.is_file() and not compressed.is_file() else compressed
