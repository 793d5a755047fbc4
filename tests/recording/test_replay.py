"""replay_node: timing with a rate factor, /clock from the log, selection, remapping, offset, loop."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("rclpy")

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from iqv_metrics.bag.reader import read_recording
from iqv_metrics.bag.replay_node import header_stamp_ns, make_plan, parse_remaps

from procs import NodeProcess, wait_until
from synth import short_scenario, write_run

REPLAY = "iqv_metrics.bag.replay_node"
RELIABLE = QoSProfile(
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
    history=HistoryPolicy.KEEP_LAST,
)
LOG_PERIOD_NS = 20_000_000  # one sample every 20 ms of log time


def replay_to_end(ros_node: Any, proc: NodeProcess) -> None:
    """Spin the test's node until the replay exits, then 0.5 s more for its last messages; it must exit 0."""
    try:
        wait_until(
            lambda: proc.proc.poll() is not None,
            30.0,
            lambda: ros_node.test_executor.spin_once(timeout_sec=0.01),
            "the replay to finish",
        )
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            ros_node.test_executor.spin_once(timeout_sec=0.01)
        assert proc.wait() == 0, proc.output
    finally:
        proc.kill()


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> Path:
    p = tmp_path_factory.mktemp("replay") / "run.mcap"
    write_run(p, short_scenario(duration=1.5), log_period_ns=LOG_PERIOD_NS)  # 51 samples over 1.0 s of log time
    return p


def test_plan(recording: Path) -> None:
    rec = read_recording(recording)
    plan = make_plan(
        rec, rate=2.0, start_offset=0.0, topics=["/odom"], exclude=[], remap={"/odom": "/x/odom"}, clock="auto"
    )
    assert plan.clock_mode == "recorded" and set(plan.topics) == {"/x/odom", "/clock"}
    odom = [e for e in plan.events if e[1] == "/x/odom"]
    assert len(odom) == 51
    assert odom[-1][0] - odom[0][0] == pytest.approx(50 * LOG_PERIOD_NS * 1e-9 / 2.0)
    plan = make_plan(rec, rate=1.0, start_offset=0.5, topics=[], exclude=["/clock"], remap={}, clock="log_time")
    assert "/clock" not in plan.topics and plan.clock_mode == "log_time"
    assert min(e[0] for e in plan.events) >= 0.0 and len([e for e in plan.events if e[1] == "/odom"]) == 26
    for bad in ({"rate": 0.0}, {"start_offset": -1.0}, {"clock": "sundial"}, {"topics": ["/nope"]}):
        kw: dict[str, Any] = dict(rate=1.0, start_offset=0.0, topics=[], exclude=[], remap={}, clock="auto")
        kw.update(bad)
        with pytest.raises(ValueError):
            make_plan(rec, **kw)
    assert parse_remaps(["/a:=/b"]) == {"/a": "/b"}
    odom_msg = next(m for m in rec.messages if m.topic == "/odom" and m.sequence == 3)
    assert header_stamp_ns(odom_msg.data) == 2 * 30_000_000
    by_publish = make_plan(
        rec, rate=1.0, start_offset=0.0, topics=[], exclude=[], remap={}, clock="auto", timing="publish_time"
    )
    assert [e[2].publish_time for e in by_publish.events] == sorted(m.publish_time for m in rec.messages)
    with pytest.raises(ValueError):
        parse_remaps(["/a=/b"])


def test_replay_rate_clock_selection_and_remap(ros_node, recording: Path) -> None:
    from nav_msgs.msg import Odometry
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    got_odom: list[tuple[float, int]] = []
    got_clock: list[int] = []
    got_internals: list[object] = []
    ros_node.create_subscription(
        Odometry,
        "/rp/odom",
        lambda m: got_odom.append((time.monotonic(), m.header.stamp.sec * 10**9 + m.header.stamp.nanosec)),
        RELIABLE,
    )
    ros_node.create_subscription(
        Clock, "/clock", lambda m: got_clock.append(m.clock.sec * 10**9 + m.clock.nanosec), RELIABLE
    )
    ros_node.create_subscription(JointState, "/controller/internals", got_internals.append, RELIABLE)
    rate = 2.0
    proc = NodeProcess(
        REPLAY,
        {
            "recording": str(recording),
            "rate": rate,
            "topics": ["/odom", "/clock"],
            "remap": ["/odom:=/rp/odom"],
            "wait_for_topics": ["/rp/odom", "/clock"],
        },
    )
    replay_to_end(ros_node, proc)
    dt_ns = 30_000_000
    assert [s for _, s in got_odom] == [k * dt_ns for k in range(51)], proc.output
    assert got_clock == [k * dt_ns for k in range(51)]  # the recorded /clock, in order
    assert got_internals == []  # not selected
    span = got_odom[-1][0] - got_odom[0][0]
    assert span == pytest.approx(50 * LOG_PERIOD_NS * 1e-9 / rate, abs=0.12), span


def test_replay_offset_loop_and_clock_from_log_time(ros_node, recording: Path) -> None:
    from nav_msgs.msg import Odometry
    from rosgraph_msgs.msg import Clock

    stamps: list[int] = []
    clocks: list[int] = []
    ros_node.create_subscription(
        Odometry, "/lp/odom", lambda m: stamps.append(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec), RELIABLE
    )
    ros_node.create_subscription(
        Clock, "/clock", lambda m: clocks.append(m.clock.sec * 10**9 + m.clock.nanosec), RELIABLE
    )
    proc = NodeProcess(
        REPLAY,
        {
            "recording": str(recording),
            "rate": 4.0,
            "start_offset": 0.5,
            "loop": True,
            "topics": ["/odom"],
            "remap": ["/odom:=/lp/odom"],
            "clock": "log_time",
            "clock_rate": 50.0,
            "wait_for_topics": ["/lp/odom"],
        },
    )
    try:
        wait_until(
            lambda: len(stamps) >= 60,
            30.0,
            lambda: ros_node.test_executor.spin_once(timeout_sec=0.01),
            "two passes of the loop",
        )
        assert proc.stop() == 0, proc.output
    finally:
        proc.kill()
    first_pass = [k * 30_000_000 for k in range(25, 51)]  # log time >= 0.5 s: samples 25..50
    assert stamps[:26] == first_pass and stamps[26:52] == first_pass, proc.output
    log0 = read_recording(recording).messages[0].log_time
    assert clocks and min(clocks) >= log0 + 500_000_000 - 1
    within_pass = clocks[: clocks.index(max(clocks)) + 1]
    assert within_pass == sorted(within_pass)  # the synthesized clock runs forward within a pass


def test_bad_recording_exits_nonzero(tmp_path: Path) -> None:
    proc = NodeProcess(REPLAY, {"recording": str(tmp_path / "none.mcap")})
    assert proc.wait() == 1 and "cannot read recording" in proc.output
    proc = NodeProcess(REPLAY, {})
    assert proc.wait() == 1 and "recording: the path" in proc.output


def test_replay_of_a_recording_whose_first_chunk_is_damaged(ros_node, tmp_path: Path) -> None:
    """The replay publishes every /odom message outside the damaged chunk (before: none, exit 1)."""
    import io

    from mcap.data_stream import ReadDataStream
    from mcap.reader import make_reader
    from mcap.records import Chunk, Message
    from mcap.stream_reader import breakup_chunk
    from nav_msgs.msg import Odometry

    path = tmp_path / "run.mcap"
    write_run(path, short_scenario(duration=1.5), log_period_ns=LOG_PERIOD_NS, chunk_size=16384)
    data = path.read_bytes()
    summary = make_reader(io.BytesIO(data)).get_summary()
    assert summary is not None and len(summary.chunk_indexes) >= 3
    odom_id = next(c.id for c in summary.channels.values() if c.topic == "/odom")
    first, *rest = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
    expected = []  # /odom stamps of the intact chunks, by the mcap library (write_run numbers sample k as k+1)
    for ci in rest:
        body = data[ci.chunk_start_offset + 9 : ci.chunk_start_offset + ci.chunk_length]
        for r in breakup_chunk(Chunk.read(ReadDataStream(io.BytesIO(body)))):
            if isinstance(r, Message) and r.channel_id == odom_id:
                expected.append((r.sequence - 1) * 30_000_000)
    assert 0 < len(expected) < 51
    damaged = bytearray(data)
    damaged[first.chunk_start_offset + first.chunk_length // 2] ^= 0x20
    bad = tmp_path / "first_chunk_damaged.mcap"
    bad.write_bytes(bytes(damaged))
    stamps: list[int] = []
    ros_node.create_subscription(
        Odometry, "/dp/odom", lambda m: stamps.append(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec), RELIABLE
    )
    proc = NodeProcess(
        REPLAY,
        {
            "recording": str(bad),
            "rate": 4.0,
            "topics": ["/odom"],
            "remap": ["/odom:=/dp/odom"],
            "clock": "none",
            "wait_for_topics": ["/dp/odom"],
        },
    )
    replay_to_end(ros_node, proc)
    assert stamps == expected, proc.output
    assert "fails its CRC" in proc.output and "taken from the summary" in proc.output
