"""Reading recordings robustly: complete, without summary, truncated anywhere, corrupt, not MCAP."""

from __future__ import annotations

import io
from pathlib import Path

import pytest
from mcap.reader import make_reader

from iqv_metrics.bag.reader import RecordingReadError, _scan_tolerant, read_recording
from iqv_metrics.bag.writer import Rosbag2McapWriter

CLOCK = "rosgraph_msgs/msg/Clock"


def _clock_cdr(k: int) -> bytes:
    return b"\x00\x01\x00\x00" + k.to_bytes(4, "little") + bytes(4)


def _write(path: Path, n: int = 400, chunk_size: int = 512) -> None:
    with Rosbag2McapWriter(path, chunk_size=chunk_size) as w:
        w.add_manifest({"scenario": "x"}, "name: x\n")
        a = w.add_topic("/clock", CLOCK)
        b = w.add_topic("/other", CLOCK)
        for k in range(n):
            w.write(a if k % 3 else b, _clock_cdr(k), 1_000 + k, sequence=k + 1)


def test_complete_file_both_paths_agree(tmp_path: Path) -> None:
    p = tmp_path / "full.mcap"
    _write(p)
    rec = read_recording(p)
    assert rec.reader == "stream" and rec.has_summary and not rec.truncated and not rec.problems
    assert [m.sequence for m in rec.messages] == list(range(1, 401))
    with open(p, "rb") as f:
        tol = _scan_tolerant(p, p.stat().st_size, f, None)
    assert tol.messages == rec.messages and not tol.truncated and tol.has_summary
    assert [m.name for m in tol.metadata] == [m.name for m in rec.metadata]
    assert rec.manifest() == {"scenario": "x", "scenario_yaml": "name: x\n"}
    # an independent reader (mcap's SeekingReader, via the summary) sees the same messages
    with open(p, "rb") as f:
        independent = [(c.topic, m.log_time, m.data) for _, c, m in make_reader(f).iter_messages(log_time_order=False)]
    assert independent == [(m.topic, m.log_time, m.data) for m in rec.messages]
    assert read_recording(p, topics=["/other"]).message_counts()["/other"] == len([k for k in range(400) if k % 3 == 0])


def test_truncated_anywhere_reads_every_complete_chunk(tmp_path: Path) -> None:
    p = tmp_path / "full.mcap"
    _write(p)
    data = p.read_bytes()
    with open(p, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and len(summary.chunk_indexes) > 10
    chunk_ends = sorted((ci.chunk_start_offset + ci.chunk_length, ci.message_end_time) for ci in summary.chunk_indexes)
    full = read_recording(p).messages
    cut_points = (
        list(range(8, len(data), max(1, len(data) // 97))) + [e for e, _ in chunk_ends] + [e - 1 for e, _ in chunk_ends]
    )
    for cut in sorted(set(cut_points)):
        q = tmp_path / "cut.mcap"
        q.write_bytes(data[:cut])
        rec = read_recording(q)
        assert rec.messages == full[: len(rec.messages)], cut  # a prefix, in order
        complete = [end_time for end, end_time in chunk_ends if end <= cut]
        if complete:
            assert rec.messages and rec.messages[-1].log_time >= max(complete), cut
        assert rec.truncated or rec.has_summary
        if cut < len(data):
            assert rec.reader == "tolerant"


def test_corrupt_chunk_is_skipped_alone(tmp_path: Path) -> None:
    p = tmp_path / "full.mcap"
    _write(p)
    with open(p, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    ci = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)[5]
    data = bytearray(p.read_bytes())
    data[ci.chunk_start_offset + ci.chunk_length - 10] ^= 0xFF  # flip a byte inside chunk 5's records
    q = tmp_path / "corrupt.mcap"
    q.write_bytes(bytes(data))
    rec = read_recording(q)
    assert rec.reader == "tolerant" and not rec.truncated and not rec.intact
    assert [r.start for r in rec.skipped] == [ci.chunk_start_offset]
    assert any("fails its CRC" in pr for pr in rec.problems)
    times = [m.log_time for m in rec.messages]
    assert not any(ci.message_start_time <= t <= ci.message_end_time for t in times)
    assert times[-1] > ci.message_end_time  # the chunks after the damaged one are read
    assert len(rec.messages) == len(read_recording(p).messages) - sum(
        1 for m in read_recording(p).messages if ci.message_start_time <= m.log_time <= ci.message_end_time
    )


def test_not_mcap_and_empty(tmp_path: Path) -> None:
    (tmp_path / "empty.mcap").write_bytes(b"")
    (tmp_path / "text.mcap").write_text("hello, this is not a recording at all")
    with pytest.raises(RecordingReadError, match="is empty"):
        read_recording(tmp_path / "empty.mcap")
    with pytest.raises(RecordingReadError, match="not an MCAP file"):
        read_recording(tmp_path / "text.mcap")
    with pytest.raises(RecordingReadError, match="cannot read recording"):
        read_recording(tmp_path / "missing.mcap")


def test_rosbag2_directory(tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    bag.mkdir()
    _write(bag / "bag_0.mcap", n=5)
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    assert len(read_recording(bag).messages) == 5


def test_file_without_summary_written_by_mcap(tmp_path: Path) -> None:
    """A file another writer produced without summary or chunk indexes reads completely."""
    from mcap.writer import CompressionType, IndexType, Writer

    buf = io.BytesIO()
    w = Writer(
        buf,
        compression=CompressionType.NONE,
        use_chunking=False,
        use_summary_offsets=False,
        repeat_channels=False,
        repeat_schemas=False,
        use_statistics=False,
        index_types=IndexType(0),
    )
    w.start(profile="ros2")
    sid = w.register_schema(CLOCK, "ros2msg", b"builtin_interfaces/Time clock\n")
    cid = w.register_channel("/clock", "cdr", sid)
    for k in range(7):
        w.add_message(cid, k, _clock_cdr(k), k)
    w.finish()
    p = tmp_path / "plain.mcap"
    p.write_bytes(buf.getvalue())
    rec = read_recording(p)
    assert len(rec.messages) == 7 and not rec.truncated


def test_no_collection_while_reading_and_the_collector_left_as_found(tmp_path: Path) -> None:
    """Reading pauses the garbage collector (every record read stays alive, so a collection would free
    nothing and rescan what was read): no collection while a file is read and decoded. Afterwards it is
    on again, the frozen objects are those frozen before (a node's start-up objects stay frozen), a
    collector that was off stays off, and the messages decode as before."""
    import gc

    p = tmp_path / "full.mcap"
    _write(p, n=6000)
    collections: list[int] = []

    def count(phase: str, info: dict[str, int]) -> None:
        if phase == "start":
            collections.append(info["generation"])

    assert gc.isenabled()
    gc.callbacks.append(count)
    try:
        rec = read_recording(p)
        decoded = rec.decoded("/clock")
    finally:
        gc.callbacks.remove(count)
    # without the pause the collector runs dozens of times here (37), each over what was read so far
    assert collections == [], f"{len(collections)} collections while reading"
    assert gc.isenabled() and gc.get_freeze_count() == 0
    assert [msg.clock.sec for _, msg in decoded] == [k for k in range(6000) if k % 3]
    rec = read_recording(tmp_path / "full.mcap")
    assert len(rec.decoded("/other")) == 2000 and gc.isenabled()
    gc.freeze()
    try:
        frozen = gc.get_freeze_count()
        read_recording(p).decoded("/other")
        assert gc.isenabled() and gc.get_freeze_count() == frozen  # not given back by the reader
    finally:
        gc.unfreeze()
    gc.disable()
    try:
        read_recording(p)
        assert not gc.isenabled()
    finally:
        gc.enable()
    with pytest.raises(RecordingReadError):
        read_recording(tmp_path / "missing.mcap")
    assert gc.isenabled()
