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

"""Sharding a fleet (``fleet.shard: I/N``): every plant in exactly one shard."""
from pathlib import Path

import pytest

from nn_smo_ros.core.shards import parse_shard, shard_of
from nn_smo_ros.launch_support import fleet_shard_specs

REPO = Path(__file__).resolve().parent.parent


@pytest.mark.parametrize("plants", [1, 5, 12, 1000])
@pytest.mark.parametrize("count", [1, 2, 3, 7])
def test_the_shards_partition_the_fleet_evenly_in_its_order(plants, count):
    names = [f"/plant{i}" for i in range(plants)]
    shards = [shard_of(names, f"{i}/{count}") for i in range(count)]
    assert sorted(sum(shards, [])) == sorted(names)  # each plant once
    sizes = [len(s) for s in shards]
    assert max(sizes) - min(sizes) <= 1
    for s in shards:
        assert s == sorted(s, key=names.index)  # the list's order
    assert shard_of(names, "") == names == shard_of(names, " 0 / 1 ")


@pytest.mark.parametrize("text, match", [
    ("2/2", r"the shard index must be 0 to 1 for 2 shards"),
    ("0/0", r"must be 0 to -1 for 0 shards"),
    ("1", r"'1' is not 'I/N'"),
    ("a/b", r"is not 'I/N' \(e.g. '0/2'"),
    ("-1/2", r"is not 'I/N'"),
])
def test_a_bad_shard_is_refused_naming_what_was_expected(text, match):
    with pytest.raises(ValueError, match=match):
        parse_shard(text)


def test_the_launch_starts_one_node_a_shard():
    text = (REPO / "launch/fleet_shards.launch.py").read_text()
    assert "fleet_shard_specs(" in text and "generate_launch_description" in text
    specs = fleet_shard_specs("sin_cos_oscillator.yaml", 3, count=10)
    assert [(s.executable, s.name) for s in specs] == [
        ("fleet_observer_node", f"fleet_observer_{i}") for i in range(3)]
    assert [s.parameters for s in specs] == [{"fleet.count": 10, "fleet.shard": f"{i}/3"}
                                             for i in range(3)]
    assert specs[0].params_file == (REPO / "config/sin_cos_oscillator.yaml").resolve()
    with pytest.raises(ValueError, match="3 shards for a fleet of 2 plants"):
        fleet_shard_specs("sin_cos_oscillator.yaml", 3, count=2)
    with pytest.raises(ValueError, match="3 shards for a fleet of 0 plants"):
        fleet_shard_specs("sin_cos_oscillator.yaml", 3)  # the file names no fleet
