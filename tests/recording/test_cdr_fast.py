"""The fast decoders give exactly what mcap-ros2-support's generic decoder gives."""

from __future__ import annotations

import random

import pytest

pytest.importorskip("rclpy")

from mcap_ros2._dynamic import generate_dynamic
from rclpy.serialization import serialize_message

from iqv_metrics.bag import cdr_fast
from iqv_metrics.bag.writer import message_definition

from msgutil import assert_same, random_message

TYPES = tuple(cdr_fast._DECODERS)


@pytest.mark.parametrize("type_name", TYPES)
def test_signature_of_the_installed_definition(type_name: str) -> None:
    text = message_definition(type_name)[1]
    assert cdr_fast.schema_signature(text) == cdr_fast._DECODERS[type_name][0]
    assert cdr_fast.fast_decoder(type_name, text) is not None
    assert cdr_fast.fast_decoder(type_name, text + "\nfloat64 extra_field\n") is None  # another layout
    assert cdr_fast.fast_decoder("std_msgs/msg/String", "string data\n") is None


@pytest.mark.parametrize("type_name", TYPES)
def test_fast_equals_generic_on_random_messages(type_name: str) -> None:
    text = message_definition(type_name)[1]
    generic = generate_dynamic(type_name, text)[type_name]
    fast = cdr_fast._DECODERS[type_name][1]
    rng = random.Random(2024)
    for _ in range(300):
        msg = random_message(type_name, rng)
        data = bytes(serialize_message(msg))
        got = fast(data)  # strict: raises on any layout mismatch
        assert_same(msg, got, type_name)
        assert_same(msg, generic(data), type_name)


def test_big_endian_and_corrupt_input() -> None:
    # a big-endian WrenchStamped written by hand: stamp (1, 2), frame "b", force/torque 1..6
    import struct

    body = (
        struct.pack(">iI", 1, 2) + struct.pack(">I", 2) + b"b\x00" + b"\x00\x00" + struct.pack(">6d", 1, 2, 3, 4, 5, 6)
    )
    data = b"\x00\x00\x00\x00" + body
    m = cdr_fast.decode_wrench_stamped(data)
    assert (m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id) == (1, 2, "b")
    assert (m.wrench.force.x, m.wrench.torque.z) == (1.0, 6.0)
    with pytest.raises(cdr_fast.LayoutError):
        cdr_fast.decode_wrench_stamped(data + bytes(64))  # far longer than the layout
    wrench = "geometry_msgs/msg/WrenchStamped"
    wrap = cdr_fast.fast_decoder(wrench, message_definition(wrench)[1])
    assert wrap is not None
    assert wrap(lambda d: "generic")(data[:20]) == "generic"  # truncated: falls back


def test_joint_state_name_cache_never_returns_stale_names() -> None:
    from sensor_msgs.msg import JointState

    def msg(names, values):
        m = JointState()
        m.name = names
        m.position = values
        return bytes(serialize_message(m))

    a = cdr_fast.decode_joint_state(msg(["x_E", "y_E", "tau_u"], [1.0, 2.0, 3.0]))
    b = cdr_fast.decode_joint_state(msg(["x_E", "y_E", "tau_u"], [4.0, 5.0, 6.0]))  # from the cache
    c = cdr_fast.decode_joint_state(msg(["x_E", "y_F", "tau_u"], [7.0, 8.0, 9.0]))  # same lengths, one letter
    d = cdr_fast.decode_joint_state(msg(["x_E", "y_E"], [1.0, 2.0]))  # fewer names
    assert a.name == b.name == ["x_E", "y_E", "tau_u"] and b.position == [4.0, 5.0, 6.0]
    assert c.name == ["x_E", "y_F", "tau_u"] and c.position == [7.0, 8.0, 9.0]
    assert d.name == ["x_E", "y_E"] and d.position == [1.0, 2.0]
    b.name.append("mutated")  # callers get their own list
    assert cdr_fast.decode_joint_state(msg(["x_E", "y_E"], [0.0, 0.0])).name == ["x_E", "y_E"]
