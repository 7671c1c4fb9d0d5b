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
rosbag2 bags in MCAP: writing, reading, message definitions (no rclpy).

What :class:`BagWriter` produces is what ``ros2 bag record -s mcap`` produces: a bag
directory with ``metadata.yaml`` (rosbag2 version 9) and ``<bag>_<i>.mcap`` files with
profile ``ros2``, one ``ros2msg`` schema per type holding the complete message definition
(dependencies appended after 80 ``=`` and ``MSG: pkg/msg/Type`` lines, as rosbag2 does),
``cdr`` channels whose metadata carries the offered QoS, chunked and indexed. Messages
are stored as the serialized bytes received.

:class:`BagReader` reads such bags, bare ``.mcap`` files and bags of other writers. It
reads a damaged file (cut off, or a recorder that was killed) up to its last complete
record and reports how far it got, instead of failing or silently dropping the rest.
"""
from __future__ import annotations

import heapq
import os
import re
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, Iterable, Iterator, List, Optional, Sequence, Tuple

import yaml
from mcap.exceptions import McapError
from mcap.records import Channel, Footer, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from .. import __version__

ROSBAG2_VERSION = 9
SERIALIZATION_FORMAT = "cdr"
_DELIMITER = "=" * 80
_PRIMITIVES = {
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
}
# rosbag2's "infinite" duration in metadata.yaml (rmw's RMW_DURATION_INFINITE).
INFINITE = {"sec": 9223372036, "nsec": 854775807}


class BagError(ValueError):
    """A bag that cannot be written or read as asked; the message says what and where."""


# ---- message definitions ---------------------------------------------------------------
def interface_directories() -> List[Path]:
    """``share/`` folders that hold ``<pkg>/msg/*.msg``: AMENT_PREFIX_PATH, then sys.prefix."""
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes.append(sys.prefix)
    seen, out = set(), []
    for prefix in prefixes:
        share = Path(prefix) / "share"
        if share.is_dir() and share not in seen:
            seen.add(share)
            out.append(share)
    return out


def _normalise_type(name: str, package: str) -> str:
    """
    Normalise a message type name to the full 'std_msgs/msg/Header' form.

    'Header' in pkg 'std_msgs', 'std_msgs/Header' and 'std_msgs/msg/Header' all give
    'std_msgs/msg/Header'.
    """
    parts = name.split("/")
    if len(parts) == 1:
        return f"{package}/msg/{parts[0]}"
    if len(parts) == 2:
        return f"{parts[0]}/msg/{parts[1]}"
    return name


def normalise_type_name(name: str) -> str:
    """
    Return a bag's type name in the ``pkg/msg/Type`` form.

    ``pkg/Type`` (the older form, which ``ros2 bag play`` also plays) gains its ``/msg/``;
    any other name is returned as is.
    """
    return _normalise_type(name, "") if name.count("/") == 1 else name


def _field_types(text: str, package: str) -> List[str]:
    """Return the non-primitive field types of a .msg text, in order of appearance."""
    out = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        words = line.split()
        if len(words) < 2 or "=" in words[1] or (len(words) > 2 and words[2].startswith("=")):
            continue  # a constant (TYPE NAME=VALUE)
        base = re.sub(r"\[.*\]$", "", words[0])  # arrays: T[], T[3], T[<=3]
        base = re.sub(r"<=\d+$", "", base)  # bounded strings
        if base not in _PRIMITIVES:
            out.append(_normalise_type(base, package))
    return out


def message_definition(type_name: str, search: Optional[Sequence[Path]] = None) -> str:
    """
    Return the complete ``ros2msg`` definition of a type, dependencies appended.

    ``type_name`` is ``pkg/msg/Type``. The ``.msg`` files are read from the installed
    interface packages (``share/<pkg>/msg``). Raises :class:`BagError` naming the type and
    the folders searched when a definition is missing.
    """
    dirs = list(search) if search is not None else interface_directories()

    def read(full: str) -> str:
        pkg, _, name = full.split("/")
        for share in dirs:
            path = share / pkg / "msg" / f"{name}.msg"
            if path.is_file():
                return path.read_text()
        raise BagError(f"no message definition for '{full}' (looked for {pkg}/msg/{name}.msg "
                       f"under {', '.join(map(str, dirs)) or 'no share folders'})")

    top = _normalise_type(type_name, type_name.split("/")[0])
    text = read(top).rstrip("\n")
    parts = [text]
    done = {top}
    pending = _field_types(text, top.split("/")[0])
    while pending:
        dep = pending.pop(0)
        if dep in done:
            continue
        done.add(dep)
        dep_text = read(dep).rstrip("\n")
        parts.append(f"{_DELIMITER}\nMSG: {dep}\n{dep_text}")
        pending.extend(_field_types(dep_text, dep.split("/")[0]))
    return "\n".join(parts) + "\n"


# ---- QoS as rosbag2 writes it ----------------------------------------------------------
def qos_profile_dict(history: str = "keep_last", depth: int = 10, reliability: str = "reliable",
                     durability: str = "volatile", liveliness: str = "automatic",
                     deadline: Optional[Dict[str, int]] = None,
                     lifespan: Optional[Dict[str, int]] = None,
                     liveliness_lease_duration: Optional[Dict[str, int]] = None) -> Dict[str, Any]:
    """One offered QoS profile in rosbag2's metadata form (durations as ``{sec, nsec}``)."""
    return {"history": history, "depth": int(depth), "reliability": reliability,
            "durability": durability, "deadline": dict(deadline or INFINITE),
            "lifespan": dict(lifespan or INFINITE), "liveliness": liveliness,
            "liveliness_lease_duration": dict(liveliness_lease_duration or INFINITE),
            "avoid_ros_namespace_conventions": False}


# ---- writing ---------------------------------------------------------------------------
@dataclass
class _Topic:
    name: str
    type: str
    qos: List[Dict[str, Any]]
    type_hash: str
    definition: str
    count: int = 0


@dataclass
class _File:
    path: str
    start: Optional[int] = None
    end: Optional[int] = None
    count: int = 0


def _write_yaml_atomic(path: Path, doc: Dict[str, Any]) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".metadata.", suffix=".yaml")
    try:
        with os.fdopen(fd, "w") as f:
            yaml.safe_dump(doc, f, sort_keys=False, default_flow_style=False)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


class BagWriter:
    """
    Write a rosbag2 MCAP bag directory.

    Parameters
    ----------
    path : bag directory to create; an existing path is refused (nothing is overwritten)
    max_bytes : start a new file once the current one holds about this many bytes (0: never)
    max_duration_s : start a new file after this much log time (s) per file (0: never)
    chunk_bytes : MCAP chunk size; a killed recording loses at most the open chunk
    definitions : type name -> complete message definition (else read from share/)

    """

    def __init__(self, path: os.PathLike, max_bytes: int = 0, max_duration_s: float = 0.0,
                 chunk_bytes: int = 1 << 20,
                 definitions: Optional[Callable[[str], str]] = None) -> None:
        self.path = Path(path)
        if self.path.exists():
            raise BagError(f"'{self.path}' already exists; refusing to overwrite a recording "
                           "(choose another output)")
        self.path.mkdir(parents=True)
        self.max_bytes = int(max_bytes)
        self.max_duration_ns = int(max_duration_s * 1e9)
        self.chunk_bytes = int(chunk_bytes)
        self._definition = definitions or message_definition
        self.topics: Dict[str, _Topic] = {}
        self.files: List[_File] = []
        self._writer: Optional[Writer] = None
        self._stream = None
        self._channels: Dict[str, int] = {}
        self._schemas: Dict[str, int] = {}
        self._sequence: Dict[str, int] = {}
        self._bytes_in_file = 0
        self.closed = False
        self._open_next_file()

    # files
    def _open_next_file(self) -> None:
        name = f"{self.path.name}_{len(self.files)}.mcap"
        self._stream = open(self.path / name, "wb")
        self._writer = Writer(self._stream, chunk_size=self.chunk_bytes,
                              compression=CompressionType.NONE)
        self._writer.start(profile="ros2", library=f"nn_smo_ros {__version__}")
        self._channels, self._schemas, self._sequence = {}, {}, {}
        self._bytes_in_file = 0
        self.files.append(_File(name))
        self.write_metadata()

    def _finish_file(self) -> None:
        self._writer.finish()
        self._stream.flush()
        os.fsync(self._stream.fileno())
        self._stream.close()

    def _channel(self, topic: _Topic) -> int:
        if topic.name not in self._channels:
            if topic.type not in self._schemas:
                self._schemas[topic.type] = self._writer.register_schema(
                    topic.type, "ros2msg", topic.definition.encode())
            self._channels[topic.name] = self._writer.register_channel(
                topic.name, SERIALIZATION_FORMAT, self._schemas[topic.type],
                metadata={"offered_qos_profiles": yaml.safe_dump(topic.qos, sort_keys=False),
                          "topic_type_hash": topic.type_hash})
            self._sequence[topic.name] = 0
        return self._channels[topic.name]

    # public
    def add_topic(self, name: str, type_name: str, offered_qos: Sequence[Dict[str, Any]] = (),
                  type_hash: str = "", definition: Optional[str] = None) -> None:
        """Declare a topic before writing to it (``type_name`` as ``pkg/msg/Type``)."""
        if name in self.topics:
            if self.topics[name].type != type_name:
                raise BagError(f"topic '{name}' is recorded as {self.topics[name].type}; "
                               f"it cannot also be {type_name}")
            return
        self.topics[name] = _Topic(name, type_name, [dict(q) for q in offered_qos], type_hash,
                                   definition or self._definition(type_name))
        self.write_metadata()

    def write(self, topic: str, data: bytes, log_time_ns: int,
              publish_time_ns: Optional[int] = None) -> None:
        """Append one serialized message; may start a new file (splitting)."""
        info = self.topics.get(topic)
        if info is None:
            raise BagError(f"topic '{topic}' was not added to the bag (add_topic first)")
        current = self.files[-1]
        if current.count and (
                (self.max_bytes and self._bytes_in_file >= self.max_bytes)
                or (self.max_duration_ns and log_time_ns - current.start >= self.max_duration_ns)):
            self._finish_file()
            self._open_next_file()
            current = self.files[-1]
        channel = self._channel(info)
        self._writer.add_message(channel, log_time=int(log_time_ns), data=bytes(data),
                                 publish_time=int(publish_time_ns if publish_time_ns is not None
                                                  else log_time_ns),
                                 sequence=self._sequence[topic])
        self._sequence[topic] += 1
        self._bytes_in_file += len(data) + 31  # + message record overhead
        info.count += 1
        current.count += 1
        current.start = log_time_ns if current.start is None else min(current.start, log_time_ns)
        current.end = log_time_ns if current.end is None else max(current.end, log_time_ns)

    @property
    def message_count(self) -> int:
        return sum(f.count for f in self.files)

    def flush(self) -> None:
        """
        Close the open chunk and sync it to disk, then update ``metadata.yaml``.

        What was flushed survives a SIGKILL of the recorder.
        """
        if self.closed:
            return
        self._writer.flush()
        os.fsync(self._stream.fileno())
        self.write_metadata()

    def close(self) -> None:
        """Finish the MCAP file (summary, index, footer) and write the final metadata."""
        if self.closed:
            return
        self._finish_file()
        self.closed = True
        self.write_metadata()

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def metadata(self) -> Dict[str, Any]:
        """Return the ``rosbag2_bagfile_information`` document for the current state."""
        starts = [f.start for f in self.files if f.start is not None]
        ends = [f.end for f in self.files if f.end is not None]
        start = min(starts) if starts else 0
        duration = (max(ends) - start) if ends else 0
        files = [{"path": f.path,
                  "starting_time": {"nanoseconds_since_epoch": f.start or 0},
                  "duration": {"nanoseconds": (f.end - f.start) if f.start is not None else 0},
                  "message_count": f.count} for f in self.files]
        return {"rosbag2_bagfile_information": {
            "version": ROSBAG2_VERSION,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": self.message_count,
            "topics_with_message_count": [
                {"topic_metadata": {"name": t.name, "type": t.type,
                                    "serialization_format": SERIALIZATION_FORMAT,
                                    "offered_qos_profiles": t.qos,
                                    "type_description_hash": t.type_hash},
                 "message_count": t.count} for t in self.topics.values()],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [f.path for f in self.files],
            "files": files,
            "custom_data": {"writer": f"nn_smo_ros {__version__}"},
            "ros_distro": "jazzy",
        }}

    def write_metadata(self) -> None:
        """(Re)write ``metadata.yaml`` atomically."""
        _write_yaml_atomic(self.path / "metadata.yaml", self.metadata())


# ---- reading ---------------------------------------------------------------------------
@dataclass
class TopicInfo:
    """A topic of a bag: type, message count and the QoS it was offered with."""

    name: str
    type: str
    count: int = 0
    encoding: str = SERIALIZATION_FORMAT
    offered_qos: List[Dict[str, Any]] = field(default_factory=list)


@dataclass
class RawMessage:
    """One stored message: its serialized bytes, times in ns, and how to decode it."""

    topic: str
    type: str
    log_time: int
    publish_time: int
    data: bytes
    schema: Optional[Schema]
    channel: Channel


@dataclass
class ReadProblem:
    """How far a damaged file could be read."""

    file: Path
    bytes_read: int
    size: int
    messages_read: int
    last_log_time: Optional[int]
    reason: str

    def describe(self) -> str:
        until = (f", the last at log time {self.last_log_time / 1e9:.3f} s"
                 if self.last_log_time is not None else "")
        return (f"{self.file}: {self.reason}; read {self.messages_read} message(s) from the "
                f"first {self.bytes_read} of {self.size} bytes{until}")


def bag_files(path: os.PathLike) -> List[Path]:
    """
    Return the ``.mcap`` files of a bag directory, or the file.

    A directory's files in metadata order, then any others.
    """
    path = Path(path)
    if path.is_file():
        if path.suffix != ".mcap":
            raise BagError(f"'{path}' is not an MCAP file (expected a bag directory or a .mcap)")
        return [path]
    if not path.is_dir():
        raise BagError(f"bag '{path}' does not exist")
    listed: List[Path] = []
    meta = path / "metadata.yaml"
    if meta.is_file():
        try:
            info = (yaml.safe_load(meta.read_text()) or {}).get("rosbag2_bagfile_information", {})
        except yaml.YAMLError as err:
            raise BagError(f"'{meta}' is not valid YAML: {err}") from None
        if info.get("storage_identifier", "mcap") != "mcap":
            raise BagError(f"bag '{path}' uses storage '{info.get('storage_identifier')}'; "
                           "only MCAP bags are read (convert with 'ros2 bag convert')")
        listed = [path / p for p in info.get("relative_file_paths", []) if (path / p).is_file()]
    others = sorted(p for p in path.glob("*.mcap") if p not in listed)
    files = listed + others
    if not files:
        raise BagError(f"bag directory '{path}' holds no .mcap file")
    return files


class _CountingReader:
    """A read-only stream that knows how many bytes were handed out."""

    def __init__(self, f) -> None:
        self.f = f
        self.count = 0

    def read(self, n: int = -1) -> bytes:
        data = self.f.read(n)
        self.count += len(data)
        return data


def _scan(path: Path) -> Tuple[List[Tuple[int, int, int, bytes]], Dict[int, Schema],
                               Dict[int, Channel], Optional[ReadProblem]]:
    """Every message of one MCAP file, record by record, up to the first damage."""
    messages: List[Tuple[int, int, int, bytes]] = []
    schemas: Dict[int, Schema] = {}
    channels: Dict[int, Channel] = {}
    size = path.stat().st_size
    problem = None
    with open(path, "rb") as f:
        counter = _CountingReader(f)
        good = 0
        saw_footer = False
        try:
            for record in StreamReader(counter, validate_crcs=True).records:
                if isinstance(record, Message):
                    messages.append((record.log_time, record.publish_time, record.channel_id,
                                     record.data))
                elif isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Footer):
                    saw_footer = True
                good = counter.count
        except (McapError, EOFError, ValueError, OSError, KeyError, IndexError) as err:
            if counter.count < size:
                reason = f"corrupt ({type(err).__name__}: {err})"
            elif good == size:
                reason = ("has no footer: it ends after its last complete record (the "
                          "recording was not finished; was the recorder killed?)")
            else:
                reason = "cut off inside a record (the file was truncated)"
            problem = ReadProblem(path, good, size, len(messages),
                                  max((m[0] for m in messages), default=None), reason)
        if problem is None and not saw_footer:
            problem = ReadProblem(path, good, size, len(messages),
                                  max((m[0] for m in messages), default=None),
                                  "has no footer (the recording was not finished)")
    return messages, schemas, channels, problem


class BagReader:
    """
    Read one or more bags (directories or bare ``.mcap`` files).

    ``topics`` maps topic name -> :class:`TopicInfo` (counts from the messages actually
    read); ``problems`` lists damaged files with how far they could be read; iterate
    :meth:`messages` for the stored messages in log-time order.
    """

    def __init__(self, paths: Iterable[os.PathLike]) -> None:
        self.paths = [Path(p) for p in paths]
        if not self.paths:
            raise BagError("no bag given")
        self.files = [f for p in self.paths for f in bag_files(p)]
        self.problems: List[ReadProblem] = []
        self.topics: Dict[str, TopicInfo] = {}
        self._per_file: List[List[RawMessage]] = []
        for path in self.files:
            raw, schemas, channels, problem = _scan(path)
            if problem is not None:
                self.problems.append(problem)
            msgs = []
            for log_time, publish_time, channel_id, data in raw:
                channel = channels.get(channel_id)
                if channel is None:
                    continue  # a message before its channel: not a valid MCAP, skip it
                schema = schemas.get(channel.schema_id)
                # 'pkg/Type' and 'pkg/msg/Type' name one type (ros2 bag play takes both).
                type_name = normalise_type_name(schema.name) if schema is not None else "?"
                info = self.topics.get(channel.topic)
                if info is None:
                    info = self.topics[channel.topic] = TopicInfo(
                        channel.topic, type_name, 0, channel.message_encoding,
                        _qos_from_channel(channel))
                info.count += 1
                msgs.append(RawMessage(channel.topic, type_name, log_time, publish_time, data,
                                       schema, channel))
            msgs.sort(key=lambda m: m.log_time)
            self._per_file.append(msgs)

    @property
    def message_count(self) -> int:
        return sum(len(m) for m in self._per_file)

    def messages(self, topics: Optional[Iterable[str]] = None) -> Iterator[RawMessage]:
        """Yield the stored messages in log-time order (all topics, or the ones named)."""
        wanted = set(topics) if topics is not None else None
        merged = heapq.merge(*self._per_file, key=lambda m: m.log_time)
        return (m for m in merged if wanted is None or m.topic in wanted)

    def start_time(self) -> Optional[int]:
        firsts = [m[0].log_time for m in self._per_file if m]
        return min(firsts) if firsts else None

    def require_serialization(self, supported: Sequence[str] = (SERIALIZATION_FORMAT,)) -> None:
        """
        Raise :class:`BagError` naming each topic whose format is not one of ``supported``.

        A topic's serialization format is its MCAP channel's message encoding.

        The stored bytes are republished or decoded as CDR; read as CDR, bytes of another
        format are garbage. ``ros2 bag play`` refuses such a bag as a whole ("Could not
        find converter for format ..."), whichever topics are selected.
        """
        bad = sorted((t for t in self.topics.values() if t.encoding not in supported),
                     key=lambda t: t.name)
        if bad:
            raise BagError(
                "; ".join(f"topic '{t.name}' is serialized as '{t.encoding}'" for t in bad)
                + f"; only {' or '.join(repr(f) for f in supported)} is supported (what ROS 2 "
                "publishes; ros2 bag play refuses such a bag too: 'Could not find converter "
                f"for format {bad[0].encoding}')")

    def describe_topics(self) -> str:
        """'name (type, N messages)' for every topic, for error messages."""
        if not self.topics:
            return "no topics"
        return "; ".join(f"{t.name} ({t.type}, {t.count} messages)"
                         for t in sorted(self.topics.values(), key=lambda t: t.name))


def _qos_from_channel(channel: Channel) -> List[Dict[str, Any]]:
    text = channel.metadata.get("offered_qos_profiles", "")
    if not text:
        return []
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        return []
    return value if isinstance(value, list) else []
