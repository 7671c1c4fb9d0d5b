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

"""``player.*``: bag_player."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Tuple

from ..schema import ParamSpec
from ..schema import parameter as _p

PARAMETERS: Tuple[ParamSpec, ...] = (
    _p("player.bag", "str[]", [], "Bag directories or .mcap files to play, in order"),
    _p("player.rate", "float", 1.0, "Playback rate factor (2 = twice as fast)",
       low=1e-3, high=1e4),
    _p("player.loop", "bool", False, "Play again from the start when the end is reached"),
    _p("player.topics", "str[]", [], "Topics to play; [] = all"),
    _p("player.remap", "str[]", [], "Topic remappings 'from:=to' (bag topic names)"),
    _p("player.clock", "float", 0.0, "Publish /clock with the bag time at this rate (Hz); 0 = no",
       low=0.0),
    _p("player.delay", "float", 0.5,
       "Wait this long (s) after every played topic has its subscribers, before the first "
       "message: a publisher sees a subscriber before that subscriber has matched the "
       "publisher, and a volatile subscriber misses what came before (ros2 bag play --delay)",
       low=0.0),
    _p("player.wait_for_subscribers", "int", 1,
       "Start only once every played topic has at least this many subscribers (0 = play at "
       "once, as ros2 bag play does); see player.wait_for_topics for per-topic counts",
       low=0),
    _p("player.wait_for_topics", "str[]", [],
       "Per-topic subscriber counts 'TOPIC=N' (the bag's name or the remapped one) that "
       "override player.wait_for_subscribers, e.g. '/measured_output=2' when a recorder "
       "and an observer must both listen"),
    _p("player.wait_timeout", "float", 0.0,
       "Give up waiting for subscribers after this long (s) and play anyway, with a warning "
       "naming the topics still short; 0 = wait until they come", low=0.0),
)


@dataclass(frozen=True)
class PlayerParameters:
    """The ``player.*`` values, validated and typed (``Config.player``)."""

    bag: Tuple[str, ...]
    rate: float
    loop: bool
    topics: Tuple[str, ...]
    remap: Tuple[str, ...]
    clock: float
    delay: float
    wait_for_subscribers: int
    wait_for_topics: Tuple[str, ...]
    wait_timeout: float
