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


"""Saved results: compact JSON, gzip where the name says so, the same file written again."""
import gzip
import json

import numpy as np
import pytest

from nn_smo_ros.results_file import dump_json, load_json, saved_json


def test_a_compressed_result_reads_back_and_is_the_same_file_written_again(tmp_path):
    data = {"methods": {"ekf": {"rmse": [1e-17, 2.5, float("nan")], "n": np.int64(3)}},
            "value": np.float64(0.1)}
    first = dump_json(data, tmp_path / "a" / "cell.json.gz")
    second = dump_json(data, tmp_path / "b" / "cell.json.gz")
    assert first.read_bytes() == second.read_bytes()  # no name or time in the header
    text = gzip.decompress(first.read_bytes()).decode()
    assert text == json.dumps(json.loads(text), separators=(",", ":"))  # compact
    back = load_json(first)
    assert back["methods"]["ekf"]["rmse"][:2] == [1e-17, 2.5] and back["value"] == 0.1
    assert np.isnan(back["methods"]["ekf"]["rmse"][2]) and back["methods"]["ekf"]["n"] == 3
    plain = dump_json(data, tmp_path / "cell.json", indent=2)
    assert plain.read_text().startswith('{\n  "methods"')
    assert json.dumps(load_json(plain)) == json.dumps(back)  # the same numbers, NaN included
    with pytest.raises(gzip.BadGzipFile):
        load_json(plain.rename(tmp_path / "not.json.gz"))


def test_an_older_uncompressed_result_is_found_where_no_compressed_one_is(tmp_path):
    assert saved_json(tmp_path, "rossler") == tmp_path / "rossler.json.gz"  # to be written
    (tmp_path / "rossler.json").write_text("{}")
    assert saved_json(tmp_path, "rossler") == tmp_path / "rossler.json"
    dump_json({}, tmp_path / "rossler.json.gz")
    assert saved_json(tmp_path, "rossler") == tmp_path / "rossler.json.gz"
