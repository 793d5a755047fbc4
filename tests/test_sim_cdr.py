"""The simulator's cheap wrench decoder against rclpy's own serialisation."""
from __future__ import annotations

import math

import pytest

serialization = pytest.importorskip("rclpy.serialization")

from geometry_msgs.msg import WrenchStamped  # noqa: E402

from iqv_vessel_sim.ros import conversions as conv  # noqa: E402
from iqv_vessel_sim.sim.sim_node import wrench_from_cdr  # noqa: E402


@pytest.mark.parametrize("frame", ["", "b", "base_link", "base_link_frd", "x" * 7, "x" * 8, "é"])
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
