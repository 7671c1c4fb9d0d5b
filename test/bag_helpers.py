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
Bags for the tests, written by an independent writer (rosbags) or by ours.

Messages are serialized with rosbags' CDR serializer, so a test of our reader never
relies on our own encoding.
"""
from pathlib import Path
from typing import Dict, Optional, Sequence

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
JOINT_STATE = "sensor_msgs/msg/JointState"


def joint_state_cdr(t: float, names: Sequence[str], values: Sequence[float]) -> bytes:
    """Return a sensor_msgs/JointState stamped ``t`` (s), serialized to CDR by rosbags."""
    T = TYPESTORE.types
    ns = int(round(t * 1e9))
    msg = T[JOINT_STATE](
        header=T["std_msgs/msg/Header"](
            stamp=T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9),
            frame_id=""),
        name=list(names), position=np.asarray(values, dtype=np.float64),
        velocity=np.zeros(0), effort=np.zeros(0))
    return bytes(TYPESTORE.serialize_cdr(msg, JOINT_STATE))


def decode(data: bytes, type_name: str = JOINT_STATE):
    """Decode CDR bytes with rosbags."""
    return TYPESTORE.deserialize_cdr(data, type_name)


def write_rosbags_bag(path: Path, topics: Dict[str, Dict], t0: float = 100.0) -> Path:
    """
    Write a rosbag2 (v9, MCAP) bag with rosbags' writer.

    ``topics``: name -> {"t": (K,), "names": [...], "values": (K, d)} (JointState), or
    name -> {"type": "std_msgs/msg/String", "count": K}. Log time = t0 + stamp. A JointState
    topic's "format" (default "cdr") is its declared serialization format (the bytes stay
    CDR).
    """
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        records = []
        for name, spec in topics.items():
            if spec.get("type", JOINT_STATE) == JOINT_STATE:
                conn = writer.add_connection(name, JOINT_STATE, typestore=TYPESTORE,
                                             serialization_format=spec.get("format", "cdr"))
                for t, v in zip(spec["t"], spec["values"]):
                    records.append((t0 + t, conn, joint_state_cdr(t, spec["names"], v)))
            else:
                conn = writer.add_connection(name, spec["type"], typestore=TYPESTORE)
                msg = TYPESTORE.types[spec["type"]](data="hello")
                for k in range(spec["count"]):
                    records.append((t0 + k * 0.01, conn,
                                    bytes(TYPESTORE.serialize_cdr(msg, spec["type"]))))
        for t, conn, data in sorted(records, key=lambda r: r[0]):
            writer.write(conn, int(round(t * 1e9)), data)
    return path


def simulated_topics(cfg, x0: Sequence[float], horizon: float, seed: int = 0,
                     jitter: float = 0.0,
                     nan_at: Optional[Sequence[int]] = None) -> Dict[str, Dict]:
    """Return the simulator's three topics for one run of ``cfg``'s plant, as arrays."""
    import torch
    from nn_smo_ros.experiment import simulate_measurements

    traj = simulate_measurements(cfg, torch.tensor([x0], dtype=torch.float64), horizon, seed)
    t = traj.t.numpy()
    if jitter:
        t = t + np.random.default_rng(seed).uniform(-jitter, jitter, t.shape)
    y = traj.y[0].numpy().copy()
    for k in nan_at or ():
        y[k] = np.nan
    plant = cfg.plant
    topics = {"/measured_output": {"t": t, "names": plant.output_names, "values": y},
              "/true_state": {"t": t, "names": plant.state_names, "values": traj.x[0].numpy()}}
    if plant.p:
        topics["/input"] = {"t": t, "names": plant.input_names, "values": traj.u.numpy()}
    return topics
