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
Sharding a fleet over several processes or hosts: which plants each one observes.

``fleet.shard: I/N`` gives shard ``I`` of ``N`` every ``N``-th plant of the fleet's list,
from the ``I``-th on (round robin), so that every plant is observed by exactly one shard
and the shards' sizes differ by at most one. The list is the same in every shard (one
configuration file, or the same ``fleet.count``), and so is the assignment: nothing is
exchanged between the shards. DDS carries each plant's topics to its shard wherever it runs.
"""
from __future__ import annotations

import re
from typing import List, Sequence, Tuple

_SHARD = re.compile(r"^\s*(\d+)\s*/\s*(\d+)\s*$")


def parse_shard(text: str) -> Tuple[int, int]:
    """
    Return ``(index, count)`` of ``'I/N'`` (``''``: ``(0, 1)``, the whole fleet).

    ValueError, naming what was expected, unless ``0 <= I < N``.
    """
    if not text.strip():
        return 0, 1
    match = _SHARD.match(text)
    if not match:
        raise ValueError(f"fleet.shard '{text}' is not 'I/N' (e.g. '0/2' for the first of two "
                         "shards, '' for the whole fleet)")
    index, count = int(match.group(1)), int(match.group(2))
    if not 0 <= index < count:
        raise ValueError(f"fleet.shard '{text}': the shard index must be 0 to {count - 1} "
                         f"for {count} shards")
    return index, count


def shard_of(names: Sequence[str], shard: str) -> List[str]:
    """Return the plants of ``names`` that shard ``shard`` ('I/N') observes, in order."""
    index, count = parse_shard(shard)
    return list(names[index::count])
