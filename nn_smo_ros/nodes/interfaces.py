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

"""ROS interface types by name (``pkg/msg/Type``), for the recorder and the player."""
from __future__ import annotations

import importlib


def import_message_type(type_name: str):
    """
    Import the Python class of ``pkg/msg/Type``.

    ImportError naming the type if it is not installed.
    """
    parts = type_name.split("/")
    if len(parts) != 3 or parts[1] != "msg":
        raise ImportError(f"'{type_name}' is not a message type name (expected pkg/msg/Type)")
    try:
        return getattr(importlib.import_module(f"{parts[0]}.msg"), parts[2])
    except (ImportError, AttributeError):
        raise ImportError(f"message type '{type_name}' is not installed here "
                          f"(no Python module {parts[0]}.msg with {parts[2]})") from None


def starts_with_header(msg_type) -> bool:
    """Whether the type's first field is a ``std_msgs/Header`` named ``header``."""
    fields = list(msg_type.get_fields_and_field_types().items())
    return bool(fields) and fields[0] == ("header", "std_msgs/Header")
