"""Recovery from damage: a bit flipped in any chunk loses that chunk's messages only; a file cut short
of its footer or magic, or with a damaged magic or summary, is read and reported as not intact.

Recordings are written by the project's writer (the recorder node's, through ``synth.write_run``)
and damaged byte by byte. What each damaged file should still hold comes from the intact file
parsed with the mcap library (its chunk records, its summary's channels), not from our reader.
"""

from __future__ import annotations

import io
import json
import random
import struct
from pathlib import Path

import pytest
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Message, Metadata
from mcap.stream_reader import StreamReader, breakup_chunk

from iqv_metrics.bag.channel_table import CHANNEL_RECORD, parse_channel_record
from iqv_metrics.bag.reader import read_recording
from iqv_metrics.evaluation import evaluate_cli

from synth import short_scenario, write_run

MAGIC = b"\x89MCAP0\r\n"


def _chunks(data: bytes) -> list[tuple[int, int, list[Message]]]:
    """(start, end, messages) of every chunk of an intact file, parsed with the mcap library's records."""
    out = []
    pos = len(MAGIC)
    while pos < len(data) - len(MAGIC):
        opcode, length = data[pos], int.from_bytes(data[pos + 1 : pos + 9], "little")
        if opcode == 0x06:  # Chunk
            chunk = Chunk.read(ReadDataStream(io.BytesIO(data[pos + 9 : pos + 9 + length])))
            msgs = [r for r in breakup_chunk(chunk, validate_crc=True) if isinstance(r, Message)]
            out.append((pos, pos + 9 + length, msgs))
        if opcode == 0x0F:  # DataEnd
            break
        pos += 9 + length
    return out


def _channels(data: bytes) -> dict[int, Channel]:
    """The channels of an intact file, from the mcap library's own summary reader."""
    summary = make_reader(io.BytesIO(data)).get_summary()
    assert summary is not None
    return dict(summary.channels)


def _library_fails(path: Path) -> bool:
    try:
        for _ in StreamReader(str(path), validate_crcs=True).records:
            pass
    except (McapError, ValueError, EOFError, struct.error):  # struct.error: a magic cut short
        return True
    return False


def _flip(data: bytes, at: int, tmp: Path, name: str) -> Path:
    damaged = bytearray(data)
    damaged[at] ^= 0x04
    out = tmp / name
    out.write_bytes(bytes(damaged))
    return out


def _view(rec) -> list[tuple[str, int, int, bytes]]:
    return [(m.topic, m.sequence, m.log_time, m.data) for m in rec.messages]


def _expected(chunks, channels: dict[int, Channel], lost: int | None) -> list[tuple[str, int, int, bytes]]:
    """The messages of every chunk but ``lost``, in file order."""
    return [
        (channels[m.channel_id].topic, m.sequence, m.log_time, m.data)
        for i, (_, _, msgs) in enumerate(chunks)
        if i != lost
        for m in msgs
    ]


def _samples(chunks, channels: dict[int, Channel], lost: int | None) -> int:
    """Samples with both odometry and internals outside chunk ``lost`` (write_run numbers sample k as k+1)."""
    seqs: dict[str, set[int]] = {"/odom": set(), "/controller/internals": set()}
    for topic, seq, _, _ in _expected(chunks, channels, lost):
        if topic in seqs:
            seqs[topic].add(seq)
    return len(seqs["/odom"] & seqs["/controller/internals"])


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> tuple[Path, bytes]:
    """A 20 s run as the recorder writes it: 64 KiB chunks (16 of them), summary and footer."""
    path = tmp_path_factory.mktemp("finished") / "run.mcap"
    write_run(path, short_scenario(duration=20.0), chunk_size=64 * 1024)
    return path, path.read_bytes()


@pytest.fixture(scope="module")
def killed(tmp_path_factory) -> tuple[Path, bytes]:
    """The same run left by a killed recorder: every chunk on disk, no summary, no footer."""
    path = tmp_path_factory.mktemp("killed") / "run.mcap"
    write_run(path, short_scenario(duration=20.0), chunk_size=64 * 1024, finish=False)
    return path, path.read_bytes()


def test_flip_in_each_chunk_loses_that_chunk_only(tmp_path: Path, finished) -> None:
    path, data = finished
    chunks, channels = _chunks(data), _channels(data)
    assert len(chunks) >= 10 and read_recording(path).intact
    assert _view(read_recording(path)) == _expected(chunks, channels, None)
    first = chunks[0][0]
    # the first chunk holds every Schema and Channel record: a flip in its first Schema (its name) and
    # one in its messages; then the middle of every other chunk
    records_start = first + 9 + 8 + 8 + 8 + 4 + 4 + 8  # chunk header: times, size, crc, compression "", length
    assert data[records_start] == 0x03 and b"rosgraph_msgs/msg/Clock" in data[records_start : records_start + 80]
    flips = [(0, records_start + 9 + 2 + 4 + 3), (0, (first + chunks[0][1]) // 2)]
    flips += [(i, (start + end) // 2) for i, (start, end, _) in enumerate(chunks) if i > 0]
    for i, at in flips:
        bad = _flip(data, at, tmp_path, f"chunk{i}.mcap")
        assert _library_fails(bad)
        rec = read_recording(bad)
        assert [r.start for r in rec.skipped] == [chunks[i][0]], (i, rec.problems)
        assert _view(rec) == _expected(chunks, channels, i), i
        assert rec.topic_types() == read_recording(path).topic_types()
        assert not rec.intact
    assert any("taken from the summary" in p for p in read_recording(tmp_path / "chunk0.mcap").problems)


def test_iqv_metrics_evaluates_a_run_whose_first_chunk_is_damaged(tmp_path: Path, capsys, finished) -> None:
    path, data = finished
    chunks, channels = _chunks(data), _channels(data)
    bad = _flip(data, (chunks[0][0] + chunks[0][1]) // 2, tmp_path, "first.mcap")
    rc = evaluate_cli.main([str(bad), "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == evaluate_cli.EXIT_PARTIAL  # evaluated, incomplete; before: exit 2, no samples
    assert out["samples"] == _samples(chunks, channels, 0) > 0.9 * _samples(chunks, channels, None)
    assert out["recording"]["complete"] is False and len(out["recording"]["skipped"]) == 1
    assert (
        out["coverage"]["t0"] > 0.0
        and out["coverage"]["missing_samples"] == _samples(chunks, channels, None) - (out["samples"])
    )
    assert evaluate_cli.main([str(bad), "--json", "--allow-partial"]) == 0


def test_random_flips_lose_at_most_the_chunk_they_hit(tmp_path: Path, finished) -> None:
    path, data = finished
    chunks, channels = _chunks(data), _channels(data)
    rng = random.Random(20261220)
    for n, at in enumerate(sorted(rng.randrange(len(MAGIC), len(data)) for _ in range(12))):
        hit = next((i for i, (start, end, _) in enumerate(chunks) if start <= at < end), None)
        rec = read_recording(_flip(data, at, tmp_path, f"random{n}.mcap"))
        assert _view(rec) == _expected(chunks, channels, hit), (at, hit, rec.problems)
        assert not rec.intact, at


def test_killed_recorder_file_recovers_from_its_channel_records(tmp_path: Path, killed) -> None:
    path, data = killed
    chunks = _chunks(data)
    intact = read_recording(path)
    assert not intact.has_summary and _view(intact)
    channels = dict(intact.channels)
    # the writer's iqv_channel records agree with the Channel records inside the first chunk
    first = Chunk.read(ReadDataStream(io.BytesIO(data[chunks[0][0] + 9 : chunks[0][1]])))
    in_chunk = {r.id: r for r in breakup_chunk(first) if isinstance(r, Channel)}
    copies = [parse_channel_record(m.metadata) for m in intact.metadata if m.name == CHANNEL_RECORD]
    assert {c.id: c for _, c in copies} == in_chunk and len(copies) == 4
    bad = _flip(data, (chunks[0][0] + chunks[0][1]) // 2, tmp_path, "killed_first.mcap")
    rec = read_recording(bad)
    assert _view(rec) == _expected(chunks, channels, 0)  # before: no messages at all
    assert rec.schemas.keys() == intact.schemas.keys()
    assert any(f"taken from an {CHANNEL_RECORD} record" in p for p in rec.problems)
    # the copy of /odom damaged too: /odom's messages are lost, the other topics' are not
    both = bytearray(bad.read_bytes())
    both[_odom_record_byte(data)] ^= 0x01
    worse = tmp_path / "killed_first_and_odom.mcap"
    worse.write_bytes(bytes(both))
    rec = read_recording(worse)
    assert _view(rec) == [v for v in _expected(chunks, channels, 0) if v[0] != "/odom"]
    assert any(f"an {CHANNEL_RECORD} record is damaged" in p for p in rec.problems)
    assert any("skipped: no readable record defines the channel" in p for p in rec.problems)


def _odom_record_byte(data: bytes) -> int:
    """A byte of the schema text in the /odom iqv_channel record (a top-level record, outside the chunks)."""
    pos = len(MAGIC)
    while True:
        opcode, length = data[pos], int.from_bytes(data[pos + 1 : pos + 9], "little")
        if opcode == 0x0C:  # Metadata
            md = Metadata.read(ReadDataStream(io.BytesIO(data[pos + 9 : pos + 9 + length])))
            if md.name == CHANNEL_RECORD and md.metadata["topic"] == "/odom":
                return data.index(b"This represents an estimate", pos, pos + 9 + length) + 3
        pos += 9 + length


@pytest.mark.parametrize("cut", [1, 4, 8])
def test_file_cut_short_of_its_closing_magic_is_not_complete(tmp_path: Path, capsys, finished, cut: int) -> None:
    path, data = finished
    short = tmp_path / "short.mcap"
    short.write_bytes(data[:-cut])
    assert _library_fails(short)
    rec = read_recording(short)
    assert rec.truncated and not rec.intact  # before: complete (intact)
    assert _view(rec) == _view(read_recording(path)) and rec.data_crc_ok is True and rec.has_summary
    assert any(f"{cut} byte(s) short of its closing magic" in p for p in rec.problems)
    rc = evaluate_cli.main([str(short), "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == evaluate_cli.EXIT_PARTIAL and out["complete"] is False and out["recording"]["complete"] is False
    assert out["recording"]["truncated"] is True and out["coverage"]["missing_samples"] == 0
    assert evaluate_cli.main([str(short)]) == evaluate_cli.EXIT_PARTIAL
    assert "0 samples missing; file cut short" in capsys.readouterr().out


def test_missing_footer_damaged_magic_or_summary_is_not_complete(tmp_path: Path, finished) -> None:
    path, data = finished
    everything = _view(read_recording(path))
    footer = len(data) - len(MAGIC) - 9 - 20
    assert data[footer] == 0x02  # Footer opcode
    cases = {
        "no_footer": data[:footer],  # ends where the footer should begin
        "cut_in_footer": data[: footer + 12],
        "closing_magic": data[:-3] + bytes([data[-3] ^ 0x01]) + data[-2:],
        "appended": data + b"\x00" * 5,
        "leading_magic": bytes([data[0], data[1] ^ 0x02]) + data[2:],
    }
    summary_start = int.from_bytes(data[footer + 9 : footer + 17], "little")
    at = data.index(b"This represents an estimate", summary_start)  # the summary's copy of Odometry's schema
    cases["summary"] = data[:at] + bytes([data[at] ^ 0x08]) + data[at + 1 :]
    for name, damaged in cases.items():
        bad = tmp_path / f"{name}.mcap"
        bad.write_bytes(damaged)
        rec = read_recording(bad)
        assert not rec.intact and _view(rec) == everything, (name, rec.problems)
        assert rec.problems, name
        # the mcap library checks neither the summary CRC nor what follows the closing magic
        assert name in ("summary", "appended") or _library_fails(bad), name
    assert read_recording(tmp_path / "no_footer.mcap").truncated
    assert [(r.start, r.reason) for r in read_recording(tmp_path / "leading_magic.mcap").skipped] == [
        (0, "leading magic damaged")
    ]
    summary = read_recording(tmp_path / "summary.mcap").skipped
    assert [(r.start, r.end) for r in summary] == [(summary_start, footer)]


def test_writer_repeats_each_channel_outside_the_chunks(finished) -> None:
    """One iqv_channel record per topic, equal to what the mcap library reads from the summary."""
    path, data = finished
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    copies = [parse_channel_record(m.metadata) for m in read_recording(path).metadata if m.name == CHANNEL_RECORD]
    assert sorted(c.id for _, c in copies) == sorted(summary.channels)
    for schema, channel in copies:
        assert channel == summary.channels[channel.id]
        assert schema == summary.schemas[channel.schema_id]
    bad = dict(read_recording(path).metadata_named(CHANNEL_RECORD)[0])
    bad["topic"] = "/elsewhere"
    with pytest.raises(ValueError, match="record_crc32: stored"):
        parse_channel_record(bad)
