"""recorder_node over real DDS: round trip, clean finish on SIGINT/SIGTERM, SIGKILL, overwrite, disk errors."""

from __future__ import annotations

import os
import random
import signal
import time
from pathlib import Path

import pytest
import yaml

pytest.importorskip("rclpy")

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

from iqv_metrics.bag import writer as mw
from iqv_metrics.bag.reader import read_recording
from iqv_metrics.bag.recorder_node import qos_profile_from_rclpy

from msgutil import NODE_SET_TYPES, assert_same, message_class, random_message
from procs import ROOT, NodeProcess, wait_until

RECORDER = "iqv_metrics.bag.recorder_node"
QOS = QoSProfile(
    depth=200,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
    history=HistoryPolicy.KEEP_LAST,
)


def _spin(node, t: float = 0.02) -> None:
    node.test_executor.spin_once(timeout_sec=t)


#: stamp (s) of the probe messages that wait for a best-effort match, above the test's own stamps
PROBE = 1000


def _wait_matched(node, pubs, timeout: float = 15.0) -> None:
    wait_until(
        lambda: all(p.get_subscription_count() > 0 for p in pubs),
        timeout,
        lambda: _spin(node),
        "the recorder to subscribe",
    )


def test_round_trip_every_node_set_type(ros_node, tmp_path: Path) -> None:
    """Messages published by rclpy come back equal through mcap-ros2-support's and rclpy's decoders."""
    out = tmp_path / "rt.mcap"
    topics = [f"/rt/t{i}" for i in range(len(NODE_SET_TYPES))]
    scenario = ROOT / "config" / "scenarios" / "sirene_linear_const.yaml"
    rec = NodeProcess(RECORDER, {"output": str(out), "topics": topics, "scenario_file": str(scenario)})
    try:
        pubs = [
            ros_node.create_publisher(message_class(t), topic, QOS)
            for t, topic in zip(NODE_SET_TYPES, topics, strict=True)
        ]
        _wait_matched(ros_node, pubs)
        rng = random.Random(11)
        sent: dict[str, list] = {t: [] for t in topics}
        for _ in range(5):
            for t, topic, pub in zip(NODE_SET_TYPES, topics, pubs, strict=True):
                msg = random_message(t, rng)
                pub.publish(msg)
                sent[topic].append(msg)
            _spin(ros_node, 0.01)
        expected_qos = {
            topic: [qos_profile_from_rclpy(e.qos_profile) for e in ros_node.get_publishers_info_by_topic(topic)]
            for topic in topics
        }
        time.sleep(0.5)
        assert rec.stop(signal.SIGINT) == 0, rec.output
    finally:
        rec.kill()
    r = read_recording(out)
    assert r.has_summary and not r.truncated and r.profile == "ros2"
    decoded = {topic: r.decoded(topic) for topic in topics}
    for t, topic in zip(NODE_SET_TYPES, topics, strict=True):
        got = decoded[topic]
        assert len(got) == len(sent[topic]), (topic, rec.output)
        cls = message_class(t)
        for msg, (raw, dec) in zip(sent[topic], got, strict=True):
            assert_same(msg, dec, topic)  # mcap-ros2-support's decoder
            assert_same(msg, deserialize_message(raw.data, cls), topic)  # rclpy's own deserialisation
        ch = next(c for c in r.channels.values() if c.topic == topic)
        schema = r.schemas[ch.schema_id]
        assert schema.name == t and schema.encoding == "ros2msg"
        assert schema.data.decode() == mw.message_definition(t)[1]
        assert ch.metadata["topic_type_hash"] == mw.type_description_hash(t)  # = the publisher's (rclpy endpoint info)
        assert ch.metadata["offered_qos_profiles"] == mw.serialize_qos_profiles(expected_qos[topic])
        offered = yaml.safe_load(ch.metadata["offered_qos_profiles"])
        assert offered[0]["reliability"] == "reliable" and offered[0]["durability"] == "volatile"
        assert [m.sequence for m, _ in got] == list(range(1, len(got) + 1))  # publication sequence numbers
        assert all(m.publish_time <= m.log_time for m, _ in got)  # source stamp, then receive time
    man = r.manifest()
    assert man is not None
    assert man["scenario"] == "sirene_linear_const" and man["vessel"]["name"].lower() == "sirene"
    assert man["W"] == 0.2 and man["dt"] == 0.03 and man["coupling"] == "sampled"
    assert man["controller"]["gains"]["k_x"] == 20.0 and man["disturbance"]["type"] == "constant"
    assert "iqv_metrics" in man["software"] or "git" in man["software"]
    scenario_yaml = r.scenario_yaml()
    assert scenario_yaml is not None and "trajectory" in yaml.safe_load(scenario_yaml)
    bag_metadata = r.bag_metadata()
    assert bag_metadata is not None
    bag = yaml.safe_load(bag_metadata)
    assert bag["message_count"] == 5 * len(topics)


def test_sigterm_finishes_cleanly_and_late_join_gets_latched_history(ros_node, tmp_path: Path) -> None:
    out = tmp_path / "term.mcap"
    latched = QoSProfile(
        depth=50,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
        history=HistoryPolicy.KEEP_LAST,
    )
    from rosgraph_msgs.msg import Clock

    pub = ros_node.create_publisher(Clock, "/term/c", latched)
    for k in range(20):  # published before the recorder exists
        m = Clock()
        m.clock.sec = k
        pub.publish(m)
    rec = NodeProcess(RECORDER, {"output": str(out), "topics": ["/term/c"]})
    try:
        rec.wait_for("subscribed to /term/c")
        assert "transient_local" in rec.output
        time.sleep(0.5)
        assert rec.stop(signal.SIGTERM) == 0, rec.output
    finally:
        rec.kill()
    assert "finished" in rec.output and "SIGTERM" in rec.output
    r = read_recording(out)
    assert r.has_summary and not r.truncated
    assert [deserialize_message(m.data, Clock).clock.sec for m in r.messages] == list(range(20))


def test_stop_signals_after_the_first_leave_the_exit_clean(tmp_path: Path) -> None:
    """Ctrl-C in a terminal under ros2 launch: one SIGINT from the terminal, more from ros2 launch.

    A SIGINT every millisecond from the first until the process is gone: before, one arriving while
    the interpreter finalised (its Python handler reset to the default) killed the recorder after it
    had closed its file (exit -2)."""
    out = tmp_path / "twice.mcap"
    rec = NodeProcess(RECORDER, {"output": str(out), "topics": ["/twice/c"]})
    try:
        rec.wait_for("waiting for publishers on: /twice/c")
        deadline = time.monotonic() + 15.0
        while rec.proc.poll() is None and time.monotonic() < deadline:
            rec.proc.send_signal(signal.SIGINT)
            time.sleep(0.001)
        assert rec.wait(5.0) == 0, rec.output
    finally:
        rec.kill()
    assert "finished" in rec.output and "SIGINT" in rec.output
    assert read_recording(out).has_summary


def test_sigkill_leaves_a_readable_file_up_to_the_last_chunk(ros_node, tmp_path: Path) -> None:
    out = tmp_path / "killed.mcap"
    from rosgraph_msgs.msg import Clock

    rec = NodeProcess(RECORDER, {"output": str(out), "topics": ["/kill/c"], "flush_interval": 0.2})
    try:
        pub = ros_node.create_publisher(Clock, "/kill/c", QOS)
        _wait_matched(ros_node, [pub])
        m = Clock()
        published = 0
        start = time.monotonic()
        while time.monotonic() - start < 1.5:
            m.clock.sec = published
            pub.publish(m)
            published += 1
            _spin(ros_node, 0.002)
        sent_before_kill = published
        os.killpg(rec.proc.pid, signal.SIGKILL)
        rec.proc.wait(timeout=5.0)
    finally:
        rec.kill()
    assert rec.proc.returncode == -signal.SIGKILL
    r = read_recording(out)
    assert r.truncated and not r.has_summary and r.reader == "tolerant"
    seqs = [m.sequence for m in r.messages]
    assert seqs == list(range(1, len(seqs) + 1))  # complete chunks only, nothing lost inside them
    # all but the last flush interval's worth (0.2 s at ~500 msgs/s, plus delivery) made it to disk
    assert len(seqs) >= sent_before_kill - 300 and len(seqs) > 0, (len(seqs), sent_before_kill)


def test_refuses_to_overwrite(tmp_path: Path) -> None:
    out = tmp_path / "exists.mcap"
    out.write_bytes(b"keep me")
    rec = NodeProcess(RECORDER, {"output": str(out)})
    assert rec.wait() == 1
    assert "already exists; refusing to overwrite" in rec.output
    assert out.read_bytes() == b"keep me"


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full")
def test_disk_full_is_reported_and_exits_nonzero(tmp_path: Path) -> None:
    scenario = ROOT / "config" / "scenarios" / "sirene_linear_const.yaml"
    rec = NodeProcess(RECORDER, {"output": "/dev/full", "overwrite": True, "scenario_file": str(scenario)})
    assert rec.wait() == 1
    assert "cannot write recording /dev/full" in rec.output and "disk is full" in rec.output


def test_missing_directory_is_reported(tmp_path: Path) -> None:
    rec = NodeProcess(RECORDER, {"output": str(tmp_path / "no" / "dir" / "x.mcap")})
    assert rec.wait() == 1
    assert "directory does not exist" in rec.output


def test_bad_parameter_is_reported(tmp_path: Path) -> None:
    rec = NodeProcess(RECORDER, {"output": str(tmp_path / "x.mcap"), "qos_reliability": "sometimes"})
    assert rec.wait() == 1
    assert "qos_reliability" in rec.output
    assert not (tmp_path / "x.mcap").exists()


def test_node_set_topics_subscribed_at_start_and_qos_fallback(ros_node, tmp_path: Path) -> None:
    """Node-set topics are subscribed before their publishers exist: the per-step streams volatile (their
    samples from the match on; a transient-local offer matches too), the reference transient-local (a
    latched description); a publisher offering something incompatible (a volatile reference) makes the
    recorder re-subscribe."""
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import MultiDOFJointTrajectory

    out = tmp_path / "ns.mcap"
    rec = NodeProcess(RECORDER, {"output": str(out)}, args=["--ros-args", "-r", "__ns:=/ns1"])
    try:
        rec.wait_for("topics subscribed")
        assert "subscribed to /ns1/controller/internals [sensor_msgs/msg/JointState] (reliable, volatile" in rec.output
        assert "subscribed to /ns1/odom [nav_msgs/msg/Odometry] (reliable, volatile" in rec.output
        assert (
            "subscribed to /ns1/reference [trajectory_msgs/msg/MultiDOFJointTrajectory] (reliable, transient_local"
            in rec.output
        )
        latched = QoSProfile(
            depth=100,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
            history=HistoryPolicy.KEEP_LAST,
        )
        pub_int = ros_node.create_publisher(JointState, "/ns1/controller/internals", latched)  # an older offer
        pub_ref = ros_node.create_publisher(MultiDOFJointTrajectory, "/ns1/reference", QOS)  # volatile: incompatible
        wait_until(lambda: pub_int.get_subscription_count() > 0, 10.0, lambda: _spin(ros_node), "internals match")
        for k in range(5):
            m = JointState()
            m.header.stamp.sec = k
            pub_int.publish(m)
        rec.wait_for("re-subscribing reliable/volatile")
        wait_until(lambda: pub_ref.get_subscription_count() > 0, 10.0, lambda: _spin(ros_node), "reference match")
        for k in range(5):
            r = MultiDOFJointTrajectory()
            r.header.stamp.sec = k
            pub_ref.publish(r)
        time.sleep(0.5)
        assert rec.stop(signal.SIGINT) == 0, rec.output
    finally:
        rec.kill()
    r = read_recording(out)
    counts = r.message_counts()
    assert counts["/ns1/controller/internals"] == 5 and counts["/ns1/reference"] == 5, (counts, rec.output)


def test_second_command_publisher_is_reported_and_best_effort_odom_recorded(ros_node, tmp_path: Path) -> None:
    """Two publishers on wrench_cmd: an error in the log and an ERROR status on /diagnostics naming both,
    cleared when one is gone. With odom_reliability best_effort, a best-effort odometry publisher
    (an INS driver's offer) is recorded from its first message, with no QoS fallback."""
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry
    from rclpy.node import Node

    from iqv_vessel_sim.ros.conversions import decode_diagnostics

    out = tmp_path / "two.mcap"
    rec = NodeProcess(
        RECORDER, {"output": str(out), "odom_reliability": "best_effort"}, args=["--ros-args", "-r", "__ns:=/cmd2"]
    )
    statuses: list[dict[str, str]] = []
    ros_node.create_subscription(
        DiagnosticArray,
        "/diagnostics",
        lambda m: statuses.extend(v for k, v in decode_diagnostics(m).items() if k.endswith("/cmd2/recorder")),
        QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE),
    )
    intruder = Node("intruder", namespace="/cmd2", context=ros_node.context)
    try:
        rec.wait_for("topics subscribed")
        assert "subscribed to /cmd2/odom [nav_msgs/msg/Odometry] (best_effort, volatile" in rec.output
        ins = QoSProfile(
            depth=10,
            reliability=ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.VOLATILE,
            history=HistoryPolicy.KEEP_LAST,
        )
        pub_odom = ros_node.create_publisher(Odometry, "/cmd2/odom", ins)
        pub_cmd = ros_node.create_publisher(WrenchStamped, "/cmd2/wrench_cmd", QOS)
        _wait_matched(ros_node, [pub_odom, pub_cmd])
        # Our writer has matched the recorder's reader; the reader may not have matched our writer yet
        # and then drops best-effort samples: probe (stamps from PROBE on) until the recorder counts one.
        probe = [PROBE]

        def send_probe() -> None:
            m = Odometry()
            m.header.stamp.sec = probe[0]
            probe[0] += 1
            pub_odom.publish(m)
            _spin(ros_node, 0.25)

        wait_until(
            lambda: any(int(s.get("/cmd2/odom.received", "0")) >= 1 for s in statuses),
            15.0,
            send_probe,
            "the recorder to receive a best-effort odom",
        )
        for k in range(5):
            m = Odometry()
            m.header.stamp.sec = k
            pub_odom.publish(m)
            _spin(ros_node, 0.05)
        second = intruder.create_publisher(WrenchStamped, "/cmd2/wrench_cmd", QOS)
        rec.wait_for("has 2 publishers")
        line = next(ln for ln in rec.output.splitlines() if "has 2 publishers" in ln)
        assert "/cmd2/intruder" in line and "only one commander" in line
        wait_until(
            lambda: any(s["level"] == "2" and "2 publishers" in s["message"] for s in statuses),
            10.0,
            lambda: _spin(ros_node),
            "an ERROR status from the recorder",
        )
        intruder.destroy_publisher(second)
        rec.wait_for("has one commander again")
        wait_until(
            lambda: bool(statuses) and statuses[-1]["level"] == "0",
            10.0,
            lambda: _spin(ros_node),
            "the status back to OK",
        )
        assert "re-subscribing" not in rec.output
    finally:
        intruder.destroy_node()
        assert rec.stop() == 0
    r = read_recording(out)
    odom = [deserialize_message(m.data, Odometry) for m in r.messages if m.topic == "/cmd2/odom"]
    stamps = [m.header.stamp.sec for m in odom if m.header.stamp.sec < PROBE]
    assert any(m.header.stamp.sec >= PROBE for m in odom)
    # best effort once both sides have matched: in order, none twice; one may still be lost
    assert stamps == sorted(set(stamps)) and set(stamps) <= set(range(5)) and len(stamps) >= 3, stamps
