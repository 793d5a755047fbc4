"""The cheap CDR decoders (iqv_vessel_sim.ros.cdr) against rclpy's own serialisation."""

from __future__ import annotations

import math
import random
import struct

import pytest

serialization = pytest.importorskip("rclpy.serialization")

from geometry_msgs.msg import WrenchStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402

from iqv_vessel_sim.ros import conversions as conv  # noqa: E402
from iqv_vessel_sim.ros.cdr import odometry_fields_from_cdr, stamp_ns_from_cdr, wrench_from_cdr  # noqa: E402

FRAMES = ["", "b", "base_link", "base_link_frd", "x" * 7, "x" * 8, "é"]


@pytest.mark.parametrize("frame", FRAMES)
def test_decoder_equals_rclpy(frame):
    msg = WrenchStamped()
    msg.header.frame_id = frame
    msg.header.stamp.sec, msg.header.stamp.nanosec = 12, 345_678_901
    msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z = 1.5, -2.25, 3.0
    msg.wrench.torque.x, msg.wrench.torque.y, msg.wrench.torque.z = -4.0, 5.5, -6.125
    raw = wrench_from_cdr(serialization.serialize_message(msg))
    ref = serialization.deserialize_message(serialization.serialize_message(msg), WrenchStamped)
    assert raw.header.frame_id == ref.header.frame_id
    assert (raw.header.stamp.sec, raw.header.stamp.nanosec) == (ref.header.stamp.sec, ref.header.stamp.nanosec)
    for part in ("force", "torque"):
        for axis in "xyz":
            assert getattr(getattr(raw.wrench, part), axis) == getattr(getattr(ref.wrench, part), axis)


def test_decoded_command_and_nan():
    msg = conv.fill_wrench(conv.new_wrench("base_link"), 30_000_000, "enu", 50.0, 2.0)
    w = conv.decode_wrench(wrench_from_cdr(serialization.serialize_message(msg)))
    assert (w.stamp_ns, w.tau_u, w.tau_r) == (30_000_000, 50.0, 2.0)  # FLU torque.z = -tau_r FRD
    msg.wrench.force.x = math.nan
    with pytest.raises(ValueError, match="non-finite"):
        conv.decode_wrench(wrench_from_cdr(serialization.serialize_message(msg)))


@pytest.mark.parametrize("cut", [0, 3, 15, 20, 40, -1])
def test_truncated_messages_are_an_error(cut):
    data = serialization.serialize_message(conv.fill_wrench(conv.new_wrench("base_link"), 0, "enu", 1.0, 1.0))
    with pytest.raises(ValueError):
        wrench_from_cdr(data[:cut])


def random_odometry(rng: random.Random, world: str, body: str) -> Odometry:
    msg = Odometry()
    msg.header.frame_id, msg.child_frame_id = world, body
    msg.header.stamp.sec, msg.header.stamp.nanosec = rng.randint(-5, 2**31 - 1), rng.randint(0, 999_999_999)
    p, tw = msg.pose, msg.twist
    p.pose.position.x, p.pose.position.y, p.pose.position.z = (rng.uniform(-1e4, 1e4) for _ in range(3))
    q = [rng.uniform(-1.0, 1.0) for _ in range(4)]
    n = math.sqrt(sum(v * v for v in q))
    p.pose.orientation.x, p.pose.orientation.y, p.pose.orientation.z, p.pose.orientation.w = (v / n for v in q)
    tw.twist.linear.x, tw.twist.linear.y, tw.twist.linear.z = (rng.uniform(-5, 5) for _ in range(3))
    tw.twist.angular.x, tw.twist.angular.y, tw.twist.angular.z = (rng.uniform(-1, 1) for _ in range(3))
    p.covariance = [rng.uniform(-1, 1) for _ in range(36)]
    tw.covariance = [rng.uniform(-1, 1) for _ in range(36)]
    return msg


@pytest.mark.parametrize(
    "world, body",
    [
        ("odom", "base_link"),
        ("odom_ned", "base_link_frd"),
        ("map_ned", "x" * 8 + "_frd"),
        ("o", "base_link"),
        ("odom", "é"),
        ("odom_ned", "base_link"),
    ],
)
def test_odometry_from_bytes_equals_decoding_the_deserialised_message(world, body):
    rng = random.Random(7)
    for _ in range(50):
        msg = random_odometry(rng, world, body)
        data = serialization.serialize_message(msg)
        ref = serialization.deserialize_message(data, Odometry)
        assert stamp_ns_from_cdr(data) == conv.stamp_ns(ref.header.stamp)
        try:
            expected = conv.decode_odometry(ref)
        except ValueError as exc:  # frames that mix conventions: the same error from the bytes
            with pytest.raises(ValueError, match=str(exc)[:30]):
                conv.decode_odometry_cdr(data)
            continue
        assert conv.decode_odometry_cdr(data) == expected  # bit for bit


def test_odometry_from_bytes_rejects_nonfinite_and_malformed():
    msg = conv.fill_odometry(conv.new_odometry("odom", "base_link"), 10**9, "enu", 1.0, 2.0, 0.3, 0.5, 0.1, 0.02)
    msg.twist.twist.angular.z = math.inf
    with pytest.raises(ValueError, match="non-finite"):
        conv.decode_odometry_cdr(serialization.serialize_message(msg))
    msg.twist.twist.angular.z = 0.0
    msg.pose.covariance[0] = math.nan  # a field the numerics do not use
    data = serialization.serialize_message(msg)
    assert conv.decode_odometry_cdr(data).stamp_ns == 10**9
    for cut in (0, 11, 30, len(data) - 300, len(data) - 1):
        with pytest.raises(ValueError):
            odometry_fields_from_cdr(data[:cut])
    bad = bytearray(data)
    bad[4:12] = struct.pack("<iI", 1, 2_000_000_000)  # nanosec >= 1e9
    with pytest.raises(ValueError, match="nanosec"):
        stamp_ns_from_cdr(bytes(bad))
    huge = bytearray(data)
    huge[12:16] = struct.pack("<I", 10**6)  # frame_id length past the end
    with pytest.raises(ValueError, match="malformed"):
        odometry_fields_from_cdr(bytes(huge))


def test_big_endian_odometry():
    """A big-endian message written by hand: stamp (3, 4), frames odom/base_link, pose and twist."""

    def string(s: bytes, at: int) -> tuple[bytes, int]:
        pad = b"\x00" * (-at % 4)
        return pad + struct.pack(">I", len(s) + 1) + s + b"\x00", at + len(pad) + 4 + len(s) + 1

    body = struct.pack(">iI", 3, 4)
    part, at = string(b"odom", 8)
    body += part
    part, at = string(b"base_link", at)
    body += part
    body += b"\x00" * (-at % 8)
    body += struct.pack(">7d", 1.0, 2.0, 0.0, 0.0, 0.0, 0.0, 1.0) + struct.pack(">36d", *[0.0] * 36)
    body += struct.pack(">6d", 0.5, 0.25, 0.0, 0.0, 0.0, 0.125) + struct.pack(">36d", *[0.0] * 36)
    stamp, world, child, vals = odometry_fields_from_cdr(b"\x00\x00\x00\x00" + body)
    assert (stamp, world, child) == (3 * 10**9 + 4, "odom", "base_link")
    assert vals == (1.0, 2.0, 0.0, 0.0, 0.0, 1.0, 0.5, 0.25, 0.125)


# ---------------------------------------------------------------------------
# The encoders: publish(bytes) must carry what publish(msg) carries
# ---------------------------------------------------------------------------
def _random_text(rng: random.Random) -> str:
    return "".join(rng.choice("ab_/é") for _ in range(rng.randrange(0, 11)))


def _check_encoded(data: bytes, msg: object, msg_type: type) -> None:
    """Equal content (padding bytes are unspecified: rclpy leaves them uninitialised), little-endian CDR,
    and no longer than rclpy's serialisation (which may carry trailing padding)."""
    assert data[:4] == b"\x00\x01\x00\x00"
    assert serialization.deserialize_message(data, msg_type) == msg
    assert len(data) <= len(serialization.serialize_message(msg)) and len(data) % 4 == 0


def test_odometry_and_wrench_encoders_equal_rclpy_for_random_messages():
    from iqv_vessel_sim.ros.cdr import odometry_to_cdr, wrench_to_cdr

    rng = random.Random(7)
    for _ in range(200):
        odom = Odometry()
        odom.header.frame_id, odom.child_frame_id = _random_text(rng), _random_text(rng)
        odom.header.stamp.sec, odom.header.stamp.nanosec = rng.randrange(-(2**31), 2**31), rng.randrange(10**9)
        p, q = odom.pose.pose.position, odom.pose.pose.orientation
        p.x, p.y, p.z = (rng.uniform(-1e6, 1e6) for _ in range(3))
        q.x, q.y, q.z, q.w = (rng.uniform(-1, 1) for _ in range(4))
        t = odom.twist.twist
        t.linear.x, t.linear.y, t.linear.z = (rng.uniform(-9, 9) for _ in range(3))
        t.angular.x, t.angular.y, t.angular.z = (rng.uniform(-9, 9) for _ in range(3))
        odom.pose.covariance[rng.randrange(36)] = rng.random()
        odom.twist.covariance[rng.randrange(36)] = -rng.random()
        _check_encoded(odometry_to_cdr(odom), odom, Odometry)
        w = WrenchStamped()
        w.header.frame_id = _random_text(rng)
        w.header.stamp.sec, w.header.stamp.nanosec = rng.randrange(2**31), rng.randrange(10**9)
        f, tq = w.wrench.force, w.wrench.torque
        f.x, f.y, f.z, tq.x, tq.y, tq.z = (rng.uniform(-1e3, 1e3) for _ in range(6))
        _check_encoded(wrench_to_cdr(w), w, WrenchStamped)


def test_clock_encoder_equals_rclpy():
    from rosgraph_msgs.msg import Clock

    from iqv_vessel_sim.ros.cdr import clock_to_cdr

    rng = random.Random(11)
    for ns in [0, 1, 10**9 - 1, 10**9, 500 * 10**9 + 30_000_000, (2**31 - 1) * 10**9 + 999_999_999] + [
        rng.randrange(2**31 * 10**9) for _ in range(200)
    ]:
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(ns, 10**9)
        assert clock_to_cdr(ns) == serialization.serialize_message(msg)


def test_named_scalars_encoder_equals_rclpy_for_random_messages():
    from sensor_msgs.msg import JointState

    from iqv_vessel_sim.ros.cdr import joint_state_to_cdr

    rng = random.Random(11)
    for _ in range(200):
        msg = JointState()
        msg.header.frame_id = _random_text(rng)
        msg.header.stamp.sec, msg.header.stamp.nanosec = rng.randrange(2**31), rng.randrange(10**9)
        msg.name = [_random_text(rng) for _ in range(rng.randrange(0, 25))]
        msg.position = [rng.uniform(-1e9, 1e9) for _ in range(rng.randrange(0, 25))]
        msg.velocity = [rng.random() for _ in range(rng.randrange(0, 3))]
        msg.effort = [rng.random() for _ in range(rng.randrange(0, 3))]
        _check_encoded(joint_state_to_cdr(msg), msg, JointState)
    # the controller's internals as it publishes them: the names packed once, the values each time
    msg = conv.fill_named_scalars(conv.new_named_scalars(["x_E", "y_E", "tau_u"]), 90_000_000, [1.0, -2.0, 3.5])
    decoded = serialization.deserialize_message(joint_state_to_cdr(msg), JointState)
    assert conv.decode_named_scalars(decoded) == {"x_E": 1.0, "y_E": -2.0, "tau_u": 3.5}
    assert conv.stamp_ns(decoded.header.stamp) == 90_000_000


def test_encoded_odometry_reads_back_with_the_decoder():
    """The simulator's message, encoded, is what the controller's byte decoder reads (ENU and NED)."""
    from iqv_vessel_sim.ros.cdr import odometry_to_cdr

    for convention, world, body in (("enu", "odom", "base_link"), ("ned", "odom_ned", "base_link_frd")):
        msg = conv.fill_odometry(
            conv.new_odometry(world, body), 3_030_000_000, convention, 1.0, -2.0, 0.5, 1.2, 0.1, -0.3
        )
        sample = conv.decode_odometry_cdr(odometry_to_cdr(msg))
        assert sample == conv.decode_odometry(msg)


def test_encoders_refuse_a_covariance_of_the_wrong_size():
    from iqv_vessel_sim.ros.cdr import _doubles

    with pytest.raises(ValueError, match="36"):
        _doubles([0.0] * 35, 36)
