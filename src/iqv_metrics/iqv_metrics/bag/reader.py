"""Reading recordings robustly, and the scenario manifest written into them (pure: no rclpy).

:func:`read_recording` reads every schema, channel, message, metadata record
and attachment of an MCAP file, whatever state it is in:

- a complete file (summary and footer present) is read with mcap's
  ``StreamReader`` (chunk CRCs validated);
- a file without summary, cut short, whose last chunk is incomplete (a
  SIGKILLed recorder, a full disk, a partial copy), or that fails a CRC is read
  with a tolerant record-by-record scan that checks each record's length
  against the bytes that are there. A chunk that fails its CRC is skipped
  alone and the scan goes on with the next record; a record that cannot be
  parsed at all is skipped up to the next chunk the summary's chunk index
  lists (when the file has a readable summary), else the scan stops there,
  keeping everything before it. ``Recording.truncated``,
  ``Recording.skipped`` and ``Recording.problems`` say what was dropped.
  Schemas and channels that only a skipped chunk defined (the first chunk
  defines most) come from the summary, its CRC checked, or from the writer's
  ``iqv_channel`` records (:mod:`iqv_metrics.bag.channel_table`), so the
  messages of the other chunks are kept. A file short of its closing magic or
  footer is truncated; a damaged magic or summary is a skipped region.

Integrity rules (docs/recording.md): the data-section CRC in DataEnd covers
every byte before it; the manifest record carries its own CRC
(``manifest_crc32``) so that a damaged manifest is recognised even in a file
without DataEnd. A manifest that fails its CRC, or, in a file whose manifest
has no CRC of its own, a data-section CRC mismatch that no chunk explains,
makes :meth:`Recording.manifest` raise :class:`RecordingReadError`: its
parameters cannot be trusted.

Messages are kept serialized; :meth:`Recording.decoded` decodes a topic with
mcap-ros2-support's CDR decoder (attribute access like rclpy messages, no
ROS installation needed).
"""

from __future__ import annotations

import io
import json
import os
import struct
import subprocess
import zlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Message,
    Metadata,
    Schema,
    Statistics,
)
from mcap.stream_reader import StreamReader, breakup_chunk

from iqv_metrics.bag.channel_table import CHANNEL_RECORD, parse_channel_record
from iqv_metrics.bag.collector import collector_paused
from iqv_metrics.bag.writer import MANIFEST_CRC_KEY, MANIFEST_RECORD, SCENARIO_ATTACHMENT, manifest_crc32

MAGIC = b"\x89MCAP0\r\n"

__all__ = [
    "MANIFEST_RECORD",
    "RawMessage",
    "Recording",
    "RecordingReadError",
    "SkippedRegion",
    "build_manifest",
    "read_recording",
    "software_version",
]


class RecordingReadError(RuntimeError):
    """The file is not a readable MCAP recording (message names the file and the cause)."""


@dataclass(frozen=True)
class RawMessage:
    channel_id: int
    topic: str
    log_time: int  # ns, receive time
    publish_time: int  # ns
    sequence: int
    data: bytes


@dataclass(frozen=True)
class SkippedRegion:
    """Bytes of the file not used: a chunk or summary failing its CRC, an unparsable record, a bad magic."""

    start: int  # byte offset
    end: int  # byte offset (exclusive)
    reason: str
    log_start_ns: int | None = None  # the chunk's message log times, from the chunk index
    log_end_ns: int | None = None


@dataclass
class Recording:
    path: Path
    size_bytes: int
    profile: str
    library: str
    schemas: dict[int, Schema]
    channels: dict[int, Channel]
    messages: list[RawMessage]
    metadata: list[Metadata]
    attachments: list[Attachment]
    has_summary: bool  # a footer was reached (the writer finished cleanly)
    truncated: bool  # data was dropped at the end (incomplete record or chunk)
    problems: list[str] = field(default_factory=list)
    reader: str = "stream"  # which path read it: "stream" (mcap StreamReader) or "tolerant"
    skipped: list[SkippedRegion] = field(default_factory=list)
    #: the DataEnd CRC: True matched, False mismatched, None absent (0, no DataEnd, or not computable)
    data_crc_ok: bool | None = None

    @property
    def intact(self) -> bool:
        """Finished by its writer and every byte used: nothing truncated, skipped or failing a CRC."""
        return self.has_summary and not self.truncated and not self.skipped and self.data_crc_ok is not False

    # -- topics --------------------------------------------------------------
    def topic_types(self) -> dict[str, str]:
        out: dict[str, str] = {}
        for ch in self.channels.values():
            schema = self.schemas.get(ch.schema_id)
            out[ch.topic] = schema.name if schema is not None else ""
        return out

    def message_counts(self) -> dict[str, int]:
        counts: dict[str, int] = {ch.topic: 0 for ch in self.channels.values()}
        for m in self.messages:
            counts[m.topic] = counts.get(m.topic, 0) + 1
        return counts

    def find_topic(self, name: str) -> str | None:
        """The recorded topic called ``name``, or ending in ``/name`` (namespaced runs)."""
        topics = {ch.topic for ch in self.channels.values()}
        if name in topics:
            return name
        bare = name.lstrip("/")
        if "/" + bare in topics:
            return "/" + bare
        matches = sorted(t for t in topics if t.endswith("/" + bare))
        return matches[0] if len(matches) == 1 else None

    def messages_on(self, topic: str) -> list[RawMessage]:
        return [m for m in self.messages if m.topic == topic]

    def decoded(self, topic: str, fast: bool = True) -> list[tuple[RawMessage, Any]]:
        """(raw, decoded) for every message on ``topic``, in file order.

        mcap-ros2-support's decoder (generic, from the schema in the file); with
        ``fast`` the node set's hot types (Odometry, WrenchStamped, JointState)
        go through :mod:`iqv_metrics.bag.cdr_fast` instead, which gives the same
        values several times faster and falls back to the generic decoder for
        any message it does not recognise.
        """
        from mcap_ros2.decoder import DecoderFactory

        from iqv_metrics.bag.cdr_fast import fast_decoder

        factory = DecoderFactory()
        out: list[tuple[RawMessage, Any]] = []
        decoders: dict[int, Callable[[bytes], Any]] = {}
        with collector_paused():  # every decoded message stays alive in ``out``
            for m in self.messages:
                if m.topic != topic:
                    continue
                dec = decoders.get(m.channel_id)
                if dec is None:
                    ch = self.channels[m.channel_id]
                    schema = self.schemas.get(ch.schema_id)
                    d = factory.decoder_for(ch.message_encoding, schema)
                    if d is None:
                        raise RecordingReadError(
                            f"{self.path}: cannot decode topic {topic}: message encoding "
                            f"{ch.message_encoding!r}, schema encoding {schema.encoding if schema else None!r} "
                            "(need cdr / ros2msg)"
                        )
                    f = fast_decoder(schema.name, schema.data) if fast and schema is not None else None
                    dec = decoders[m.channel_id] = f(d) if f is not None else d
                out.append((m, dec(m.data)))
        return out

    # -- manifest ------------------------------------------------------------
    def metadata_named(self, name: str) -> list[dict[str, str]]:
        return [dict(md.metadata) for md in self.metadata if md.name == name]

    def manifest_problem(self) -> str | None:
        """Why the manifest cannot be trusted (see the module doc), or None."""
        records = self.metadata_named(MANIFEST_RECORD)
        if not records:
            return None
        record = records[-1]
        stored = record.get(MANIFEST_CRC_KEY)
        if stored is not None:
            if stored != f"{manifest_crc32(record):08x}":
                return (
                    f"{self.path}: the {MANIFEST_RECORD} record fails its CRC (stored {stored}, computed "
                    f"{manifest_crc32(record):08x}): the recorded vessel and scenario cannot be trusted"
                )
            return None
        if self.data_crc_ok is False and not self.skipped:
            return (
                f"{self.path}: the data-section CRC does not match and no chunk explains it, so a record "
                f"outside the chunks (the {MANIFEST_RECORD} among them) is damaged: the recorded vessel "
                "and scenario cannot be trusted"
            )
        return None

    def manifest(self) -> dict[str, Any] | None:
        """The scenario manifest (values JSON-decoded where they are JSON), or None.

        Raises :class:`RecordingReadError` when the manifest is damaged (:meth:`manifest_problem`).
        """
        records = self.metadata_named(MANIFEST_RECORD)
        if not records:
            return None
        problem = self.manifest_problem()
        if problem is not None:
            raise RecordingReadError(problem)
        out: dict[str, Any] = {}
        for k, v in records[-1].items():
            if k == MANIFEST_CRC_KEY:
                continue
            if k == "scenario_yaml":
                out[k] = v
                continue
            try:
                out[k] = json.loads(v)
            except ValueError:
                out[k] = v
        return out

    def scenario_yaml(self) -> str | None:
        for att in reversed(self.attachments):
            if att.name == SCENARIO_ATTACHMENT:
                return att.data.decode("utf-8")
        try:
            man = self.manifest()
        except RecordingReadError:
            return None
        return man.get("scenario_yaml") if man else None

    def bag_metadata(self) -> str | None:
        """The last ``rosbag2`` serialized_metadata YAML text."""
        records = self.metadata_named("rosbag2")
        return records[-1].get("serialized_metadata") if records else None

    def time_span_s(self) -> float:
        if not self.messages:
            return 0.0
        times = [m.log_time for m in self.messages]
        return (max(times) - min(times)) * 1e-9


# ---------------------------------------------------------------------------
# Reading
# ---------------------------------------------------------------------------
def read_recording(path: str | os.PathLike[str], topics: Sequence[str] | None = None) -> Recording:
    """Read a recording; keep only ``topics`` (exact names) if given.

    Raises :class:`RecordingReadError` if the file is missing, empty or not MCAP.
    """
    p = Path(path)
    try:
        size = p.stat().st_size
    except OSError as exc:
        raise RecordingReadError(f"cannot read recording {p}: {exc.strerror or exc}") from exc
    if p.is_dir():
        candidates = sorted(p.glob("*.mcap"))
        if len(candidates) != 1:
            raise RecordingReadError(f"{p} is a directory with {len(candidates)} .mcap files; name one")
        return read_recording(candidates[0], topics)
    try:
        f = open(p, "rb")
    except OSError as exc:
        raise RecordingReadError(f"cannot read recording {p}: {exc.strerror or exc}") from exc
    with f, collector_paused():  # every record read stays alive in the Recording
        head = f.read(len(MAGIC))
        magic_ok = head == MAGIC
        if not magic_ok and not _header_follows(f, size):
            what = "empty" if size == 0 else "not an MCAP file (bad magic)"
            raise RecordingReadError(f"recording {p} is {what}")
        complete = False
        if size >= 2 * len(MAGIC) + 9 + 20:
            f.seek(size - len(MAGIC))
            complete = f.read(len(MAGIC)) == MAGIC
        want = set(topics) if topics is not None else None
        problem = None
        if complete and magic_ok:
            f.seek(0)
            try:
                return _scan_stream(p, size, f, want)
            except (McapError, struct.error, ValueError, EOFError, KeyError) as exc:
                problem = f"mcap StreamReader failed ({type(exc).__name__}: {exc}); read tolerantly"
        chunks, spares = (_read_summary(f, size) if complete else None) or ([], [])
        f.seek(0)
        rec = _scan_tolerant(p, size, f, want, chunks, spares, magic_ok=magic_ok)
        if problem:
            rec.problems.insert(0, problem)
        return rec


def _header_follows(f: io.BufferedReader, size: int) -> bool:
    """Whether a Header record follows the 8 bytes where the magic should be (a damaged magic)."""
    f.seek(len(MAGIC))
    head = f.read(9)
    if len(head) < 9 or head[0] != Opcode.HEADER:
        return False
    length = int.from_bytes(head[1:], "little")
    if length > min(size - len(MAGIC) - 9, 1 << 16):
        return False
    try:
        Header.read(ReadDataStream(io.BytesIO(f.read(length))))
    except (McapError, struct.error, ValueError, UnicodeDecodeError, EOFError):
        return False
    return True


def _read_summary(f: io.BufferedReader, size: int) -> tuple[list[ChunkIndex], list[Schema | Channel]] | None:
    """The summary's chunk index (where every chunk starts) and its schemas and channels
    (both empty for a file without summary); None when the footer or the summary CRC fails."""
    footer_len = 9 + 20
    try:
        f.seek(size - len(MAGIC) - footer_len)
        raw = f.read(footer_len)
        opcode, length = struct.unpack("<BQ", raw[:9])
        if opcode != Opcode.FOOTER or length != 20:
            return None
        footer = Footer.read(ReadDataStream(io.BytesIO(raw[9:])))
        footer_pos = size - len(MAGIC) - footer_len
        if footer.summary_start == 0:
            return [], []
        if not len(MAGIC) <= footer.summary_start <= footer_pos:
            return None
        f.seek(footer.summary_start)
        summary = f.read(footer_pos - footer.summary_start)
        if footer.summary_crc and zlib.crc32(raw[: 9 + 16], zlib.crc32(summary)) != footer.summary_crc:
            return None
        chunks: list[ChunkIndex] = []
        spares: list[Schema | Channel] = []
        pos = 0
        while pos + 9 <= len(summary):
            opcode, length = struct.unpack_from("<BQ", summary, pos)
            parse = {Opcode.CHUNK_INDEX: ChunkIndex.read, Opcode.SCHEMA: Schema.read, Opcode.CHANNEL: Channel.read}
            if opcode in parse:
                r = parse[opcode](ReadDataStream(io.BytesIO(summary[pos + 9 : pos + 9 + length])))
                (chunks if isinstance(r, ChunkIndex) else spares).append(r)
            pos += 9 + length
        return sorted(chunks, key=lambda c: c.chunk_start_offset), spares
    except (McapError, struct.error, ValueError, UnicodeDecodeError, EOFError, OSError):
        return None


class _Collector:
    def __init__(self, path: Path, size: int, want: set[str] | None) -> None:
        self.path = path
        self.size = size
        self.want = want
        self.profile = ""
        self.library = ""
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.messages: list[RawMessage] = []
        self.metadata: list[Metadata] = []
        self.attachments: list[Attachment] = []
        self.saw_footer = False
        self.saw_data_end = False
        self.data_section_crc = 0
        self.problems: list[str] = []
        self._keep: dict[int, bool] = {}
        # second copies of the definitions (the summary's, the iqv_channel records), used for the ids
        # no readable chunk or record of the data section defines: id -> (record, where it comes from)
        self._spare_schemas: dict[int, tuple[Schema, str]] = {}
        self._spare_channels: dict[int, tuple[Channel, str]] = {}
        self._unresolved: list[int] = []  # indices in messages of those on a channel not (yet) defined

    def add_spares(self, records: Sequence[Schema | Channel], source: str) -> None:
        """Definitions to fall back on (first source wins) for ids the data section leaves undefined."""
        for r in records:
            if isinstance(r, Schema):
                self._spare_schemas.setdefault(r.id, (r, source))
            else:
                self._spare_channels.setdefault(r.id, (r, source))

    def add(self, record: Any) -> None:
        if isinstance(record, Message):
            ch = self.channels.get(record.channel_id)
            if ch is None:  # its definition was in a damaged chunk, or comes later: resolved in result()
                self._unresolved.append(len(self.messages))
                self.messages.append(
                    RawMessage(
                        record.channel_id, "", record.log_time, record.publish_time, record.sequence, record.data
                    )
                )
                return
            keep = self._keep.get(record.channel_id)
            if keep is None:
                keep = self._keep[record.channel_id] = self.want is None or ch.topic in self.want
            if keep:
                self.messages.append(
                    RawMessage(
                        record.channel_id, ch.topic, record.log_time, record.publish_time, record.sequence, record.data
                    )
                )
        elif isinstance(record, Channel):
            self.channels.setdefault(record.id, record)
        elif isinstance(record, Schema):
            if record.id != 0:
                self.schemas.setdefault(record.id, record)
        elif isinstance(record, Metadata):
            self.metadata.append(record)
            if record.name == CHANNEL_RECORD:
                try:
                    self.add_spares(parse_channel_record(record.metadata), f"an {CHANNEL_RECORD} record")
                except ValueError as exc:
                    self.problems.append(f"an {CHANNEL_RECORD} record is damaged ({exc}): not used")
        elif isinstance(record, Attachment):
            self.attachments.append(record)
        elif isinstance(record, Header):
            self.profile, self.library = record.profile, record.library
        elif isinstance(record, DataEnd):
            self.saw_data_end = True
            self.data_section_crc = record.data_section_crc
        elif isinstance(record, Footer):
            self.saw_footer = True

    def _resolve(self) -> None:
        """Define from the spares what the data section left undefined; place the messages held back."""
        taken: dict[int, str] = {}  # channel or schema id -> the source it was taken from
        for cid, (spare_channel, source) in self._spare_channels.items():
            if cid not in self.channels:
                self.channels[cid] = spare_channel
                taken[cid] = source
        for sid in {c.schema_id for c in self.channels.values()} - self.schemas.keys():
            spare = self._spare_schemas.get(sid)
            if spare is not None:
                self.schemas[sid] = spare[0]
        placed: dict[int, int] = {}  # channel id -> messages placed on it here
        drop: set[int] = set()
        for i in self._unresolved:
            m = self.messages[i]
            found = self.channels.get(m.channel_id)
            if found is None or (self.want is not None and found.topic not in self.want):
                drop.add(i)
            else:
                self.messages[i] = RawMessage(m.channel_id, found.topic, m.log_time, m.publish_time, m.sequence, m.data)
            placed[m.channel_id] = placed.get(m.channel_id, 0) + 1
        if drop:
            self.messages = [m for i, m in enumerate(self.messages) if i not in drop]
        for cid, n in sorted(placed.items()):
            found = self.channels.get(cid)
            if found is None:
                self.problems.append(f"{n} messages on channel {cid} skipped: no readable record defines the channel")
            elif cid in taken:
                self.problems.append(
                    f"channel {cid} ({found.topic}) is defined in no readable chunk: its Channel and Schema records "
                    f"taken from {taken[cid]}, {n} messages on it recovered"
                )
        self._unresolved = []

    def result(self, truncated: bool, reader: str) -> Recording:
        self._resolve()
        return Recording(
            path=self.path,
            size_bytes=self.size,
            profile=self.profile,
            library=self.library,
            schemas=self.schemas,
            channels=self.channels,
            messages=self.messages,
            metadata=self.metadata,
            attachments=self.attachments,
            has_summary=self.saw_footer,
            truncated=truncated,
            problems=self.problems,
            reader=reader,
        )


def _scan_stream(path: Path, size: int, f: io.BufferedReader, want: set[str] | None) -> Recording:
    col = _Collector(path, size, want)
    for record in StreamReader(f, validate_crcs=True).records:
        col.add(record)
    if not col.saw_footer:
        raise ValueError("no footer")
    if _read_summary(f, size) is None:  # StreamReader does not check the summary CRC
        raise ValueError("the summary fails its CRC")
    rec = col.result(truncated=False, reader="stream")
    rec.data_crc_ok = True if col.data_section_crc else None  # StreamReader checked it
    return rec


_PARSERS: dict[int, Callable[[ReadDataStream, int], Any]] = {
    Opcode.HEADER: lambda s, n: Header.read(s),
    Opcode.SCHEMA: lambda s, n: Schema.read(s),
    Opcode.CHANNEL: lambda s, n: Channel.read(s),
    Opcode.MESSAGE: lambda s, n: Message.read(s, n),
    Opcode.CHUNK: lambda s, n: Chunk.read(s),
    Opcode.METADATA: lambda s, n: Metadata.read(s),
    Opcode.ATTACHMENT: lambda s, n: Attachment.read(s),
    Opcode.DATA_END: lambda s, n: DataEnd.read(s),
    Opcode.FOOTER: lambda s, n: Footer.read(s),
    Opcode.STATISTICS: lambda s, n: Statistics.read(s),
}


def _scan_tolerant(
    path: Path,
    size: int,
    f: io.BufferedReader,
    want: set[str] | None,
    chunks: Sequence[ChunkIndex] = (),
    spares: Sequence[Schema | Channel] = (),
    *,
    magic_ok: bool = True,
) -> Recording:
    """Record-by-record scan that never reads past the file and skips only what is damaged.

    A chunk failing its CRC (or decompression) is skipped and the scan goes on at the
    next record. A record that cannot be parsed is skipped up to the next chunk the
    chunk index lists; without one, the scan stops there. The data-section CRC is
    computed on the way and compared with DataEnd's, the summary's with the footer's.
    Schemas and channels that no readable chunk defines are taken from ``spares`` (the
    summary as :func:`_read_summary` read it), the summary the scan reaches (when its CRC
    matches) or the ``iqv_channel`` records. ``magic_ok=False``: the leading magic is damaged.
    """
    col = _Collector(path, size, want)
    col.add_spares(spares, "the summary")
    skipped: list[SkippedRegion] = []
    if not magic_ok:
        skipped.append(SkippedRegion(0, len(MAGIC), "leading magic damaged"))
        col.problems.append("the leading magic is damaged (a Header record follows it): read as MCAP")
    by_offset = {c.chunk_start_offset: c for c in chunks}
    f.seek(len(MAGIC))
    pos = len(MAGIC)
    truncated = False
    crc: int | None = zlib.crc32(MAGIC)  # None once bytes were skipped by offset (not computable)
    data_crc_ok: bool | None = None
    summary_crc: int | None = 0  # of the bytes after DataEnd; None once some were skipped
    summary_at = 0
    summary_defs: list[Schema | Channel] = []  # the summary's, used once its CRC is checked

    def resync(reason: str) -> int | None:
        """Byte offset of the next chunk after pos (the chunk index), recording the skipped bytes."""
        nxt = next((c.chunk_start_offset for c in chunks if c.chunk_start_offset > pos), None)
        skipped.append(SkippedRegion(pos, nxt if nxt is not None else size, reason))
        return nxt

    while not col.saw_footer:
        head = f.read(9)
        if len(head) == 0:
            truncated = True
            col.problems.append(
                f"file ends at byte {pos} after its data section, without the footer (the writer did not finish)"
                if col.saw_data_end
                else f"file ends at byte {pos} without a summary (writer did not finish)"
            )
            break
        if len(head) < 9:
            truncated = True
            col.problems.append(f"incomplete record header at byte {pos}; {size - pos} trailing bytes dropped")
            break
        opcode, length = struct.unpack("<BQ", head)
        problem = None
        if length > size - pos - 9:
            problem = (
                f"record (opcode 0x{opcode:02x}) at byte {pos} declares {length} bytes but only {size - pos - 9} remain"
            )
        elif opcode not in _KNOWN_OPCODES:
            problem = f"unknown record opcode 0x{opcode:02x} at byte {pos}"
        if problem is None:
            body = f.read(length)
            parser = _PARSERS.get(opcode)
            try:
                record = parser(ReadDataStream(io.BytesIO(body)), length) if parser is not None else None
            except (McapError, struct.error, ValueError, UnicodeDecodeError, EOFError) as exc:
                problem = f"corrupt record (opcode 0x{opcode:02x}) at byte {pos}: {type(exc).__name__}: {exc}"
        if problem is not None:
            nxt = resync(problem)
            if nxt is None:
                truncated = True
                col.problems.append(f"{problem}; dropped from there (no later chunk known)")
                break
            col.problems.append(f"{problem}; skipped to the next chunk at byte {nxt}")
            crc = None
            summary_crc = None if col.saw_data_end else summary_crc
            pos = nxt
            f.seek(pos)
            continue
        if isinstance(record, DataEnd):
            summary_at = pos + 9 + length
            if crc is not None and record.data_section_crc != 0:
                data_crc_ok = record.data_section_crc == crc
                if not data_crc_ok:
                    col.problems.append(
                        f"data-section CRC mismatch (DataEnd says {record.data_section_crc:08x}, the bytes give "
                        f"{crc:08x})"
                    )
        elif col.saw_data_end:
            if isinstance(record, Footer):
                summary_crc = None if summary_crc is None else zlib.crc32(head + body[:16], summary_crc)
                if record.summary_crc == 0 or summary_crc == record.summary_crc:
                    col.add_spares(summary_defs, "the summary")
                else:
                    skipped.append(SkippedRegion(summary_at, pos, "the summary fails its CRC"))
                    col.problems.append(f"the summary (bytes {summary_at} .. {pos}) fails its CRC: not used")
            elif summary_crc is not None:
                summary_crc = zlib.crc32(body, zlib.crc32(head, summary_crc))
        elif crc is not None:
            crc = zlib.crc32(body, zlib.crc32(head, crc))
        if isinstance(record, Chunk):
            _add_chunk(col, record, pos, length, by_offset.get(pos), skipped)
        elif col.saw_data_end and isinstance(record, (Schema, Channel)):
            summary_defs.append(record)
        elif record is not None:
            col.add(record)
        pos += 9 + length
    if col.saw_footer:
        truncated = _check_closing_magic(f, pos, size, col.problems, skipped)
    rec = col.result(truncated=truncated, reader="tolerant")
    rec.skipped = skipped
    rec.data_crc_ok = data_crc_ok
    return rec


def _add_chunk(
    col: _Collector, chunk: Chunk, pos: int, length: int, index: ChunkIndex | None, skipped: list[SkippedRegion]
) -> None:
    """The records of the chunk at byte ``pos``, or, when it fails its CRC, a skipped region."""
    try:
        inner = breakup_chunk(chunk, validate_crc=True)
    except Exception as exc:  # CRC, decompression or parse error: the chunk is damaged
        skipped.append(
            SkippedRegion(
                pos,
                pos + 9 + length,
                f"chunk fails its CRC ({type(exc).__name__}: {exc})",
                chunk.message_start_time if index is None else index.message_start_time,
                chunk.message_end_time if index is None else index.message_end_time,
            )
        )
        col.problems.append(
            f"chunk at byte {pos} ({length} bytes, log time {chunk.message_start_time} .. "
            f"{chunk.message_end_time} ns) fails its CRC: skipped, the chunks after it are read"
        )
        return
    for r in inner:
        col.add(r)


def _check_closing_magic(
    f: io.BufferedReader, pos: int, size: int, problems: list[str], skipped: list[SkippedRegion]
) -> bool:
    """After the footer (ending at byte ``pos``): the closing magic and nothing else. True if cut short."""
    tail = f.read(len(MAGIC))
    if len(tail) < len(MAGIC):
        problems.append(
            f"file ends {len(MAGIC) - len(tail)} byte(s) short of its closing magic (cut after the footer at byte "
            f"{pos}): the records before it are read"
        )
        return True
    if tail != MAGIC:
        skipped.append(SkippedRegion(pos, pos + len(MAGIC), "closing magic damaged"))
        problems.append(f"the closing magic (bytes {pos} .. {pos + len(MAGIC)}) is damaged")
    if size > pos + len(MAGIC):
        skipped.append(SkippedRegion(pos + len(MAGIC), size, "bytes after the closing magic"))
        problems.append(f"{size - pos - len(MAGIC)} bytes after the closing magic not read")
    return False


_KNOWN_OPCODES = frozenset(int(o) for o in Opcode)


# ---------------------------------------------------------------------------
# The scenario manifest
# ---------------------------------------------------------------------------
def software_version() -> dict[str, str]:
    """Versions of the packages and, when run from a git checkout, the commit."""
    out: dict[str, str] = {}
    try:
        from importlib.metadata import PackageNotFoundError, version
    except ImportError:  # pragma: no cover
        return out
    for pkg in ("iqv_metrics", "iqv_controller", "iqv_vessel_sim", "iqv_trajectory", "mcap", "mcap-ros2-support"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            continue
    for where in (Path(__file__).resolve().parent, Path.cwd()):
        try:
            git = subprocess.run(
                ["git", "-C", str(where), "describe", "--always", "--dirty", "--tags"],
                capture_output=True,
                text=True,
                timeout=5,
                check=False,
            )
        except (OSError, subprocess.SubprocessError):
            break
        if git.returncode == 0 and git.stdout.strip():
            out["git"] = git.stdout.strip()
            break
    return out


def build_manifest(
    scenario: Any, scenario_path: str | os.PathLike[str] | None = None, extra: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """The manifest of a run: everything needed to evaluate it without the config files.

    ``scenario`` is an :class:`iqv_metrics.scenario.Scenario`. Keys: scenario
    (name), scenario_file, vessel (the true parameters and limits, resolved),
    controller (type, W, gains and options as configured), W, trajectory,
    start_pose, start_velocity, disturbance, current, dt, duration, coupling,
    integrator, plant_saturation, plant_thrusters (the allocator's weights, or false),
    seed (none: the runs are deterministic), software (versions), scenario_config
    (the validated scenario mapping).
    """
    raw = dict(scenario.raw)
    man: dict[str, Any] = {
        "format": "iqv_manifest/1",
        "scenario": scenario.name,
        "scenario_file": str(scenario_path) if scenario_path is not None else "",
        "vessel": scenario.vessel.to_dict(),
        "controller": raw.get("controller", {}),
        "W": scenario.W,
        "trajectory": raw.get("trajectory", {}),
        "start_pose": list(scenario.start_pose),
        "start_velocity": list(scenario.start_velocity),
        "disturbance": raw.get("disturbance", {"type": "none"}),
        "current": raw.get("current", {"type": "none"}),
        "dt": scenario.dt,
        "duration": scenario.duration,
        "coupling": scenario.coupling,
        "integrator": scenario.integrator,
        "plant_saturation": scenario.plant_saturation,
        "plant_thrusters": (
            scenario.plant_thrusters.to_dict() if getattr(scenario, "plant_thrusters", None) is not None else False
        ),
        "seed": None,
        "software": software_version(),
        "scenario_config": raw,
    }
    if extra:
        man.update(extra)
    return man


def write_manifest_file(
    path: str | os.PathLike[str],
    scenario: Any,
    scenario_path: str | os.PathLike[str] | None = None,
    extra: Mapping[str, Any] | None = None,
) -> Path:
    """The JSON file recorder_node's ``manifest_file`` reads: {manifest, scenario_yaml}."""
    import yaml

    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    doc = {
        "manifest": build_manifest(scenario, scenario_path, extra),
        "scenario_yaml": (
            f"# scenario: {scenario_path or scenario.name} (validated, defaults filled)\n"
            + yaml.safe_dump(dict(scenario.raw), sort_keys=False)
        ),
    }
    p.write_text(json.dumps(doc, indent=1, sort_keys=True), encoding="utf-8")
    return p


def reference_key(manifest: Mapping[str, Any]) -> str | None:
    """``coupling/vehicle/trajectory/disturbance`` as in tests/data/reference_values.json, if derivable."""
    try:
        vehicle = str(manifest["vessel"]["name"]).lower()
        traj = str(manifest["trajectory"].get("type", "")).lower()
        dist = manifest.get("disturbance") or {}
        dtype = str(dist.get("type", "none")).lower() if isinstance(dist, Mapping) else "none"
        coupling = str(manifest.get("coupling", "sampled"))
    except (KeyError, AttributeError, TypeError):
        return None
    short = {"constant": "const", "sinusoids": "var"}.get(dtype, dtype)
    return f"{coupling}/{vehicle}/{traj}/{short}"
