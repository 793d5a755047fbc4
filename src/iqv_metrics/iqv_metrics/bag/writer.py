"""MCAP writer in rosbag2's layout (pure Python: no rclpy).

What a file written here holds, matching what rosbag2_storage_mcap (Jazzy,
bag metadata version 9) writes, so that ``ros2 bag info/play``, Foxglove and
the mcap libraries open it:

- header profile ``ros2``;
- one Schema per message type: name ``pkg/msg/Type``, encoding ``ros2msg``,
  data = the full concatenated definition built exactly as rosbag2_cpp's
  ``LocalMessageDefinitionSource::get_full_text`` does (see
  :func:`message_definition`);
- one Channel per topic: message encoding ``cdr``, metadata
  ``offered_qos_profiles`` (the YAML text rosbag2's
  ``serialize_rclcpp_qos_vector`` emits) and ``topic_type_hash`` (``RIHS01_...``);
- Message records with log_time = receive time, publish_time = the
  publisher's source timestamp (when known), sequence = the publication
  sequence number (when known);
- Metadata records named ``rosbag2`` with key ``serialized_metadata`` (the
  BagMetadata YAML of rosbag2_storage's ``convert<BagMetadata>::encode``), one
  at the start and one at finish, as rosbag2's SequentialWriter does (the last
  one wins for readers);
- the scenario manifest as a Metadata record named ``iqv_manifest`` (with its
  own CRC, key ``manifest_crc32``) and the scenario YAML text as an attachment
  ``scenario.yaml``;
- for each topic, a Metadata record named ``iqv_channel`` repeating its Channel
  and Schema records outside the chunks, with a CRC of its own
  (:mod:`iqv_metrics.bag.channel_table`): a file without summary then survives
  a damaged first chunk;
- CRCs everywhere MCAP has them: each chunk, each attachment, the summary and
  the data section (DataEnd), so that a damaged byte anywhere is detected.

Data goes into chunks (mcap's Writer) that are closed when they reach
``chunk_size`` bytes or when ``flush_interval`` seconds have passed since the
last flush, and then written to the OS: a process killed with SIGKILL leaves a
file that readers can use up to its last complete chunk.
"""

from __future__ import annotations

import errno
import json
import os
import re
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from mcap.records import Channel, Schema
from mcap.writer import CompressionType
from mcap.writer import Writer as _McapWriter

from iqv_metrics.bag.channel_table import CHANNEL_RECORD, channel_record, record_crc32
from iqv_metrics.bag.yaml_cpp import yaml_cpp_dump

__all__ = [
    "DEFINITION_SEPARATOR",
    "DefinitionNotFoundError",
    "QosProfile",
    "RecordingError",
    "Rosbag2McapWriter",
    "TopicInfo",
    "bag_metadata_yaml",
    "message_definition",
    "serialize_qos_profiles",
    "type_description_hash",
    "yaml_cpp_dump",
]

#: Line of 80 '=' that precedes each dependency in a ros2msg definition (rosbag2 delimiter()).
DEFINITION_SEPARATOR = "=" * 80 + "\n"
#: rosbag2_storage BagMetadata version written by Jazzy (rosbag2 0.26).
BAG_METADATA_VERSION = 9
ROS_DISTRO_DEFAULT = "jazzy"
MANIFEST_RECORD = "iqv_manifest"
#: Key of the manifest record holding the CRC-32 (8 hex digits) of its other keys and values.
MANIFEST_CRC_KEY = "manifest_crc32"
SCENARIO_ATTACHMENT = "scenario.yaml"
#: RMW_DURATION_INFINITE in nanoseconds (sec 9223372036, nsec 854775807 in YAML).
DURATION_INFINITE_NS = 9223372036854775807


# ---------------------------------------------------------------------------
# Errors
# ---------------------------------------------------------------------------
def manifest_crc32(record: Mapping[str, str]) -> int:
    """CRC-32 of a manifest record's keys and values except ``manifest_crc32`` (sorted, as UTF-8 JSON)."""
    return record_crc32(record, MANIFEST_CRC_KEY)


class RecordingError(RuntimeError):
    """The recording cannot be created or written (message names the file and the cause)."""


class DefinitionNotFoundError(LookupError):
    """No .msg / .idl file for a type in any share directory searched."""


# ---------------------------------------------------------------------------
# Message definitions, as rosbag2_cpp's LocalMessageDefinitionSource builds them
# ---------------------------------------------------------------------------
# Reference: ros2/rosbag2, rosbag2_cpp/src/rosbag2_cpp/message_definitions/
# local_message_definition_source.cpp (Jazzy). The root type's file text comes
# first; then, depth first, every dependency not yet emitted, each preceded by
# "\n" + 80 '=' + "\n" + "MSG: <dep as written, e.g. std_msgs/Header>\n".
# Dependencies of one file are visited in std::set order (byte-wise sorted).
# If a .msg file is missing anywhere in the tree, the whole definition falls
# back to .idl files with "IDL: " headers and a delimiter before the root too.
_MSG_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_IDL_INCLUDE = re.compile(r"(?:^|\n)#include\s+(?:\"|<)([a-zA-Z0-9_/]+)\.idl(?:\"|>)")
_PRIMITIVE_TYPES = frozenset(
    {
        "bool",
        "byte",
        "char",
        "float32",
        "float64",
        "int8",
        "uint8",
        "int16",
        "uint16",
        "int32",
        "uint32",
        "int64",
        "uint64",
        "string",
    }
)
_ROS_NAME = r"[a-zA-Z][a-zA-Z0-9_]*"
_TYPE_NO_NS = re.compile(rf"^({_ROS_NAME})/({_ROS_NAME})$")
_TYPE_WITH_NS = re.compile(rf"^({_ROS_NAME})/({_ROS_NAME})/({_ROS_NAME})$")
_MAX_RECURSION_DEPTH = 50  # ROSBAG2_CPP_LOCAL_MESSAGE_DEFINITION_SOURCE_MAX_RECURSION_DEPTH


def share_directories() -> list[Path]:
    """Where package share directories are looked for, in order.

    The ament index (``AMENT_PREFIX_PATH``), then the active virtual
    environment and the interpreter prefix (the pip wheels ship their .msg
    files in ``$VIRTUAL_ENV/share/<pkg>/msg``).
    """
    prefixes: list[str] = []
    for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if p:
            prefixes.append(p)
    for env_prefix in (os.environ.get("VIRTUAL_ENV"), sys.prefix):
        if env_prefix:
            prefixes.append(env_prefix)
    out: list[Path] = []
    for p in prefixes:
        d = Path(p) / "share"
        if d not in out:
            out.append(d)
    return out


def _package_share(package: str, search: Sequence[Path] | None) -> Path | None:
    for base in search if search is not None else share_directories():
        candidate = base / package
        if candidate.is_dir():
            return candidate
    return None


def _split_type(type_name: str) -> tuple[str, str, str]:
    m = _TYPE_NO_NS.match(type_name)
    if m:
        return m.group(1), "msg", m.group(2)
    m = _TYPE_WITH_NS.match(type_name)
    if m:
        return m.group(1), m.group(2), m.group(3)
    raise ValueError(f"invalid message type name {type_name!r}: expected pkg/Type or pkg/msg/Type")


def _read_definition_file(type_name: str, ext: str, search: Sequence[Path] | None) -> tuple[str, str]:
    package, namespace, name = _split_type(type_name)
    share = _package_share(package, search)
    path = share / namespace / f"{name}{ext}" if share is not None else None
    if path is None or not path.is_file():
        raise DefinitionNotFoundError(type_name)
    # rosbag2 reads the bytes as they are; .msg files are UTF-8 text.
    return path.read_bytes().decode("utf-8"), package


def _dependencies(fmt: str, text: str, package: str) -> list[str]:
    deps: set[str] = set()
    if fmt == "msg":
        for m in _MSG_FIELD_TYPE.finditer(text):
            t = m.group(1)
            if t in _PRIMITIVE_TYPES:
                continue
            deps.add(t if "/" in t else f"{package}/{t}")
    else:
        deps.update(m.group(1) for m in _IDL_INCLUDE.finditer(text))
    # std::set<std::string> iterates in byte-wise lexicographic order.
    return sorted(deps, key=lambda s: s.encode("utf-8"))


def _full_text(root: str, fmt: str, search: Sequence[Path] | None) -> str:
    ext = ".msg" if fmt == "msg" else ".idl"
    header = "MSG: " if fmt == "msg" else "IDL: "
    cache: dict[str, tuple[str, list[str]]] = {}
    seen: set[str] = set()

    def spec(type_name: str) -> tuple[str, list[str]]:
        if type_name not in cache:
            text, package = _read_definition_file(type_name, ext, search)
            cache[type_name] = (text, _dependencies(fmt, text, package))
        return cache[type_name]

    def append(type_name: str, depth: int) -> str:
        if depth <= 0:
            raise RecursionError(f"reached max recursion depth resolving definition of {root}")
        text, deps = spec(type_name)
        parts = [text]
        for dep in deps:
            if dep not in seen:
                seen.add(dep)
                parts.append("\n" + DEFINITION_SEPARATOR + header + dep + "\n")
                parts.append(append(dep, depth - 1))
        return "".join(parts)

    body = append(root, _MAX_RECURSION_DEPTH)
    if fmt == "idl":
        body = DEFINITION_SEPARATOR + header + root + "\n" + body
    return body


def message_definition(type_name: str, search: Sequence[Path] | None = None) -> tuple[str, str]:
    """(schema encoding, full definition text) for ``pkg/msg/Type``, as rosbag2 writes it.

    Encoding is ``ros2msg`` (or ``ros2idl`` when some .msg file is missing and
    only .idl files exist, as rosbag2 falls back). Raises
    :class:`DefinitionNotFoundError` if neither exists.
    """
    _split_type(type_name)
    try:
        return "ros2msg", _full_text(type_name, "msg", search)
    except DefinitionNotFoundError:
        pass
    return "ros2idl", _full_text(type_name, "idl", search)


def type_description_hash(type_name: str, search: Sequence[Path] | None = None) -> str:
    """The type's ``RIHS01_...`` hash from the ``<Type>.json`` type description that
    rosidl generates next to the .msg file; "" if there is none (rosbag2 then
    records an empty hash too)."""
    package, namespace, name = _split_type(type_name)
    share = _package_share(package, search)
    if share is None:
        return ""
    path = share / namespace / f"{name}.json"
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return ""
    full = f"{package}/{namespace}/{name}"
    for entry in doc.get("type_hashes", []):
        if entry.get("type_name") == full:
            return str(entry.get("hash_string", ""))
    return ""


def normalize_type_name(type_name: str) -> str:
    """'nav_msgs/Odometry' or 'nav_msgs/msg/Odometry' -> 'nav_msgs/msg/Odometry'."""
    package, namespace, name = _split_type(type_name)
    return f"{package}/{namespace}/{name}"


# ---------------------------------------------------------------------------
# QoS profiles and bag metadata, as rosbag2_storage serialises them (version 9)
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class QosProfile:
    """A publisher's offered QoS, the fields rosbag2 stores (policy names as rmw's *_to_str)."""

    history: str = "unknown"  # keep_last | keep_all | system_default | unknown
    depth: int = 0
    reliability: str = "reliable"  # reliable | best_effort | system_default | unknown
    durability: str = "volatile"  # volatile | transient_local | system_default | unknown
    deadline_ns: int = DURATION_INFINITE_NS
    lifespan_ns: int = DURATION_INFINITE_NS
    liveliness: str = "automatic"  # automatic | manual_by_topic | system_default | unknown
    liveliness_lease_duration_ns: int = DURATION_INFINITE_NS
    avoid_ros_namespace_conventions: bool = False

    def to_yaml_node(self) -> dict[str, Any]:
        def t(ns: int) -> dict[str, int]:
            return {"sec": int(ns) // 1_000_000_000, "nsec": int(ns) % 1_000_000_000}

        return {
            "history": self.history,
            "depth": int(self.depth),
            "reliability": self.reliability,
            "durability": self.durability,
            "deadline": t(self.deadline_ns),
            "lifespan": t(self.lifespan_ns),
            "liveliness": self.liveliness,
            "liveliness_lease_duration": t(self.liveliness_lease_duration_ns),
            "avoid_ros_namespace_conventions": bool(self.avoid_ros_namespace_conventions),
        }


def serialize_qos_profiles(profiles: Iterable[QosProfile]) -> str:
    """The channel metadata value ``offered_qos_profiles`` (rosbag2 serialize_rclcpp_qos_vector)."""
    return yaml_cpp_dump([p.to_yaml_node() for p in profiles])


@dataclass
class TopicInfo:
    name: str
    type: str  # pkg/msg/Type
    channel_id: int
    schema_id: int
    offered_qos_profiles: list[QosProfile]
    type_description_hash: str
    serialization_format: str = "cdr"
    message_count: int = 0


def bag_metadata_yaml(
    *,
    topics: Sequence[TopicInfo],
    relative_path: str,
    starting_time_ns: int,
    duration_ns: int,
    message_count: int,
    files: bool,
    custom_data: Mapping[str, str] | None = None,
    ros_distro: str = ROS_DISTRO_DEFAULT,
) -> str:
    """``serialized_metadata`` of the ``rosbag2`` metadata record (convert<BagMetadata>::encode, v9)."""
    node: dict[str, Any] = {
        "version": BAG_METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": int(duration_ns)},
        "starting_time": {"nanoseconds_since_epoch": int(starting_time_ns)},
        "message_count": int(message_count),
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t.name,
                    "type": t.type,
                    "serialization_format": t.serialization_format,
                    "offered_qos_profiles": [q.to_yaml_node() for q in t.offered_qos_profiles],
                    "type_description_hash": t.type_description_hash,
                },
                "message_count": int(t.message_count),
            }
            for t in topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [relative_path],
        "files": [
            {
                "path": relative_path,
                "starting_time": {"nanoseconds_since_epoch": int(starting_time_ns)},
                "duration": {"nanoseconds": int(duration_ns)},
                "message_count": int(message_count),
            }
        ]
        if files
        else [],
        "custom_data": dict(custom_data) if custom_data else None,
        "ros_distro": ros_distro,
    }
    return yaml_cpp_dump(node)


# ---------------------------------------------------------------------------
# The writer
# ---------------------------------------------------------------------------
_COMPRESSION = {"none": CompressionType.NONE, "zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4}


def _library_identifier() -> str:
    try:
        from importlib.metadata import version

        mcap_version = version("mcap")
    except Exception:  # pragma: no cover - metadata missing in odd installs
        mcap_version = "unknown"
    return f"iqv_metrics rosbag2-layout writer; mcap-python {mcap_version}"


def _describe_os_error(path: Path, exc: OSError, action: str) -> str:
    reason = exc.strerror or str(exc)
    hint = ""
    if exc.errno == errno.ENOSPC:
        hint = " (the disk is full)"
    elif exc.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        hint = " (no permission to write there, or a read-only file system)"
    elif exc.errno == errno.ENOENT:
        hint = " (the directory does not exist)"
    return f"cannot {action} recording {path}: {reason}{hint}"


class _GuardedStream:
    """File wrapper that turns OS errors into RecordingError (with the path)."""

    def __init__(self, raw: IO[bytes], path: Path) -> None:
        self._raw = raw
        self._path = path
        self._pos = 0

    def write(self, data: bytes) -> int:
        try:
            n = self._raw.write(data)
        except OSError as exc:
            raise RecordingError(_describe_os_error(self._path, exc, "write")) from exc
        self._pos += len(data)
        return n if n is not None else len(data)

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        try:
            self._raw.flush()
        except OSError as exc:
            raise RecordingError(_describe_os_error(self._path, exc, "write")) from exc

    def fsync(self) -> None:
        try:
            os.fsync(self._raw.fileno())
        except OSError as exc:
            if exc.errno in (errno.EINVAL, errno.EROFS):  # special files (e.g. /dev/full) cannot sync
                return
            raise RecordingError(_describe_os_error(self._path, exc, "write")) from exc

    def close(self) -> None:
        try:
            self._raw.close()
        except OSError as exc:
            raise RecordingError(_describe_os_error(self._path, exc, "close")) from exc


class Rosbag2McapWriter:
    """Writes one MCAP file in rosbag2's layout.

    ``overwrite=False`` refuses an existing file (exclusive create). Errors
    opening or writing raise :class:`RecordingError`. ``finish()`` may be
    called more than once; the writer is a context manager.

    Chunks are closed at ``chunk_size`` bytes or ``flush_interval`` s (checked on
    every write and by :meth:`poll`), whichever comes first; ``fsync=True``
    additionally syncs the file to disk at every flush.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        overwrite: bool = False,
        chunk_size: int = 768 * 1024,
        flush_interval: float = 1.0,
        compression: str = "none",
        fsync: bool = False,
        ros_distro: str | None = None,
        custom_data: Mapping[str, str] | None = None,
        definition_search: Sequence[Path] | None = None,
        wall_clock_ns: Callable[[], int] = time.time_ns,
        monotonic: Callable[[], float] = time.monotonic,
    ) -> None:
        if compression not in _COMPRESSION:
            raise ValueError(f"compression: expected one of {', '.join(_COMPRESSION)}, got {compression!r}")
        if not chunk_size > 0:
            raise ValueError(f"chunk_size: expected a positive number of bytes, got {chunk_size}")
        if not flush_interval > 0:
            raise ValueError(f"flush_interval: expected a positive number of seconds, got {flush_interval}")
        self.path = Path(path)
        self._flush_interval = float(flush_interval)
        self._fsync = bool(fsync)
        self._monotonic = monotonic
        self._wall_clock_ns = wall_clock_ns
        self._ros_distro = ros_distro or os.environ.get("ROS_DISTRO") or ROS_DISTRO_DEFAULT
        self._custom_data = dict(custom_data or {})
        self._search = definition_search
        self._finished = False
        self._failed: RecordingError | None = None
        self._topics: dict[str, TopicInfo] = {}
        self._by_channel: dict[int, TopicInfo] = {}
        self._schemas: dict[str, Schema] = {}  # type name -> its schema as registered
        self.message_count = 0
        self._start_ns: int | None = None
        self._end_ns: int | None = None
        self._chunk_messages = 0

        mode = "wb" if overwrite else "xb"
        try:
            raw = open(self.path, mode, buffering=1024 * 1024)
        except FileExistsError as exc:
            raise RecordingError(
                f"recording {self.path} already exists; refusing to overwrite it "
                "(choose another path, or allow overwriting)"
            ) from exc
        except OSError as exc:
            raise RecordingError(_describe_os_error(self.path, exc, "create")) from exc
        self._stream = _GuardedStream(raw, self.path)
        try:
            self._writer = _McapWriter(
                self._stream,  # type: ignore[arg-type]
                chunk_size=chunk_size,
                compression=_COMPRESSION[compression],
                enable_crcs=True,
                enable_data_crcs=True,  # DataEnd: guards the records outside chunks (the manifest)
            )
            self._writer.start(profile="ros2", library=_library_identifier())
            # rosbag2's SequentialWriter::open writes the (still empty) bag metadata first.
            self._write_bag_metadata(final=False)
            self._flush_now()
        except RecordingError as exc:
            self._fail(exc)
            raise
        self._last_flush = self._monotonic()

    # -- context manager ---------------------------------------------------
    def __enter__(self) -> Rosbag2McapWriter:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.finish()

    # -- registration ------------------------------------------------------
    @property
    def topics(self) -> dict[str, TopicInfo]:
        return dict(self._topics)

    def add_topic(
        self,
        topic: str,
        type_name: str,
        *,
        offered_qos_profiles: Sequence[QosProfile] = (),
        type_hash: str | None = None,
        definition: tuple[str, str] | None = None,
    ) -> int:
        """Register a topic (and its type's schema once); returns the channel id.

        ``definition`` = (encoding, text) overrides the lookup of .msg files;
        ``type_hash`` overrides the hash from the type description file.
        """
        self._check_open()
        type_name = normalize_type_name(type_name)
        existing = self._topics.get(topic)
        if existing is not None:
            if existing.type != type_name:
                raise ValueError(f"topic {topic} already registered with type {existing.type}, not {type_name}")
            return existing.channel_id
        try:
            schema = self._schemas.get(type_name)
            if schema is None:
                encoding, text = definition if definition is not None else message_definition(type_name, self._search)
                data = text.encode("utf-8")
                schema_id = self._writer.register_schema(type_name, encoding, data)
                schema = self._schemas[type_name] = Schema(id=schema_id, name=type_name, encoding=encoding, data=data)
            schema_id = schema.id
            qos = list(offered_qos_profiles)
            tht = type_hash if type_hash is not None else type_description_hash(type_name, self._search)
            metadata = {"offered_qos_profiles": serialize_qos_profiles(qos), "topic_type_hash": tht}
            channel_id = self._writer.register_channel(topic, "cdr", schema_id, metadata)
            # the definitions once more outside the chunks (channel_table): they outlive a damaged chunk
            channel = Channel(
                id=channel_id, topic=topic, message_encoding="cdr", metadata=metadata, schema_id=schema_id
            )
            self._writer.add_metadata(CHANNEL_RECORD, channel_record(schema, channel))
        except RecordingError as exc:
            self._fail(exc)
            raise
        info = TopicInfo(topic, type_name, channel_id, schema_id, qos, tht)
        self._topics[topic] = info
        self._by_channel[channel_id] = info
        return channel_id

    # -- data --------------------------------------------------------------
    def write(
        self,
        channel_id: int,
        data: bytes,
        log_time_ns: int,
        publish_time_ns: int | None = None,
        sequence: int = 0,
    ) -> None:
        """Append one serialized (CDR) message; log time = receive time (ns)."""
        self._check_open()
        info = self._by_channel.get(channel_id)
        if info is None:
            raise ValueError(f"unknown channel id {channel_id}; register the topic first")
        log_time_ns = int(log_time_ns)
        try:
            self._writer.add_message(
                channel_id=channel_id,
                log_time=log_time_ns,
                data=data,
                publish_time=log_time_ns if publish_time_ns is None else int(publish_time_ns),
                sequence=int(sequence) & 0xFFFFFFFF,
            )
        except RecordingError as exc:
            self._fail(exc)
            raise
        info.message_count += 1
        self.message_count += 1
        self._chunk_messages += 1
        if self._start_ns is None or log_time_ns < self._start_ns:
            self._start_ns = log_time_ns
        if self._end_ns is None or log_time_ns > self._end_ns:
            self._end_ns = log_time_ns
        if self._monotonic() - self._last_flush >= self._flush_interval:
            self.flush()

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        self._check_open()
        try:
            self._writer.add_metadata(name, {str(k): str(v) for k, v in data.items()})
        except RecordingError as exc:
            self._fail(exc)
            raise

    def add_attachment(self, name: str, media_type: str, data: bytes) -> None:
        self._check_open()
        now = self._wall_clock_ns()
        try:
            self._writer.add_attachment(create_time=now, log_time=now, name=name, media_type=media_type, data=data)
        except RecordingError as exc:
            self._fail(exc)
            raise

    def add_manifest(self, manifest: Mapping[str, Any], scenario_yaml: str | None = None) -> None:
        """The scenario manifest: metadata record ``iqv_manifest`` (values as JSON text) and,
        when given, the scenario YAML as attachment ``scenario.yaml`` (and in the record)."""
        record = {str(k): v if isinstance(v, str) else json.dumps(v, sort_keys=True) for k, v in manifest.items()}
        if scenario_yaml is not None:
            record["scenario_yaml"] = scenario_yaml
        record[MANIFEST_CRC_KEY] = f"{manifest_crc32(record):08x}"
        self.add_metadata(MANIFEST_RECORD, record)
        if scenario_yaml is not None:
            self.add_attachment(SCENARIO_ATTACHMENT, "application/yaml", scenario_yaml.encode("utf-8"))

    # -- flushing ----------------------------------------------------------
    def poll(self) -> None:
        """Flush if the flush interval has passed (call from an idle timer)."""
        if not self._finished and self._failed is None and self._monotonic() - self._last_flush >= self._flush_interval:
            self.flush()

    def flush(self) -> None:
        """Close the open chunk and hand everything to the OS (and to disk if fsync)."""
        self._check_open()
        try:
            if self._chunk_messages:
                self._writer.flush()  # finalizes the chunk, writes its message indexes
                self._chunk_messages = 0
            self._flush_now()
        except RecordingError as exc:
            self._fail(exc)
            raise
        self._last_flush = self._monotonic()

    def _flush_now(self) -> None:
        self._stream.flush()
        if self._fsync:
            self._stream.fsync()

    # -- finishing ---------------------------------------------------------
    def finish(self) -> None:
        """Write the final bag metadata, the summary and the footer; close the file.
        Safe to call twice; after a write error it only closes the file."""
        if self._finished:
            return
        self._finished = True
        try:
            if self._failed is None:
                self._write_bag_metadata(final=True)
                self._writer.finish()
                self._flush_now()
        finally:
            try:
                self._stream.close()
            except RecordingError:
                if self._failed is None:
                    raise

    @property
    def finished(self) -> bool:
        return self._finished

    def _write_bag_metadata(self, final: bool) -> None:
        topics = sorted(self._topics.values(), key=lambda t: t.channel_id)
        if self.message_count:
            start = int(self._start_ns or 0)
            duration = int((self._end_ns or start) - start)
        else:
            # rosbag2 initialises starting_time to time_point::max() and duration to 0.
            start, duration = DURATION_INFINITE_NS, 0
        text = bag_metadata_yaml(
            topics=topics,
            relative_path=self.path.name,
            starting_time_ns=start,
            duration_ns=duration,
            message_count=self.message_count,
            files=final,
            custom_data=self._custom_data,
            ros_distro=self._ros_distro,
        )
        self._writer.add_metadata("rosbag2", {"serialized_metadata": text})

    def _check_open(self) -> None:
        if self._failed is not None:
            raise RecordingError(f"{self._failed} (the recording stopped at the first error)")
        if self._finished:
            raise RecordingError(f"recording {self.path} is already finished")

    def _fail(self, exc: RecordingError) -> None:
        self._failed = exc
