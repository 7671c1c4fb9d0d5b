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

"""``recorder.*``: bag_recorder."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Tuple

from ..schema import ParamSpec
from ..schema import parameter as _p

PARAMETERS: Tuple[ParamSpec, ...] = (
    _p("recorder.output", "str", "",
       "Bag directory to create; '' = rosbag2_YYYY_MM_DD-HH_MM_SS in the working directory"),
    _p("recorder.topics", "str[]", [],
       "Topics to record; [] = every topic of the plant and the observer"),
    _p("recorder.all_topics", "bool", False, "Record every topic discovered on the graph"),
    _p("recorder.max_bag_size", "int", 0,
       "Split the bag when a file reaches this many bytes; 0 = no", low=0),
    _p("recorder.max_bag_duration", "float", 0.0,
       "Split the bag after this many seconds per file; 0 = no", low=0.0),
    _p("recorder.chunk_size", "int", 1 << 20, "MCAP chunk size (bytes)", low=1024),
    _p("recorder.flush_period", "float", 1.0,
       "Close the open chunk and sync the file this often (s): a killed recorder loses at "
       "most this much", low=0.01),
    _p("recorder.discovery_period", "float", 0.2, "How often new topics are looked for (s)",
       low=0.01),
)


@dataclass(frozen=True)
class RecorderParameters:
    """The ``recorder.*`` values, validated and typed (``Config.recorder``)."""

    output: str
    topics: Tuple[str, ...]
    all_topics: bool
    max_bag_size: int
    max_bag_duration: float
    chunk_size: int
    flush_period: float
    discovery_period: float
