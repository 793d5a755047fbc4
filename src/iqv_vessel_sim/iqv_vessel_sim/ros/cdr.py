"""Cheap reads of the node set's input messages straight from their serialised (CDR) bytes.

A node that subscribes with ``raw=True`` gets the message as bytes and can
run its cheap checks (a valid stamp, finite values) before paying for
rclpy's ``deserialize_message`` (~40 us for a nav_msgs/Odometry with its two
36-element covariances, ~1 us here for the stamp and ~4 us for the fields).
Only the fields the 3-DOF numerics use are read; conversions turns them into
the NED/FRD samples with the same rules as for a deserialised message.

Layout (plain CDR, XCDR1, as rmw_fastrtps writes): a 4-byte encapsulation
header (byte 1: 1 little-endian, 0 big-endian), then the fields, each
aligned to its size counted from the end of that header; a string is a
uint32 length including the terminating NUL, then the bytes. A truncated or
malformed message raises ``ValueError``.
"""

from __future__ import annotations

import struct
from types import SimpleNamespace

NS_PER_S = 1_000_000_000

_LE_STAMP = struct.Struct("<iI")
_BE_STAMP = struct.Struct(">iI")


def _endian(data: bytes, what: str) -> str:
    if len(data) < 12 or data[0] != 0 or data[1] > 1:
        raise ValueError(f"{what}: truncated message or unknown encapsulation")
    return "<" if data[1] == 1 else ">"


def stamp_ns_from_cdr(data: bytes) -> int:
    """header.stamp (the first field of every stamped message) in ns; negative for sec < 0.

    ValueError on a message too short for a header or nanosec >= 1e9.
    """
    if len(data) < 12:
        raise ValueError("stamp: truncated message")
    sec, nanosec = (_LE_STAMP if data[1] & 1 else _BE_STAMP).unpack_from(data, 4)
    if nanosec >= NS_PER_S:
        raise ValueError(f"stamp: nanosec {nanosec} >= 1e9")
    return sec * NS_PER_S + nanosec


def _string(data: bytes, o: int, e: str, what: str) -> tuple[str, int]:
    """The string at payload offset ``o`` (aligned to 4 here) and the offset after it."""
    o = (o + 3) & ~3
    if 4 + o + 4 > len(data):
        raise ValueError(f"{what}: truncated message")
    (n,) = struct.unpack_from(e + "I", data, 4 + o)
    start = 4 + o + 4
    if n == 0 or start + n > len(data):
        raise ValueError(f"{what}: malformed string")
    try:
        return data[start : start + n - 1].decode("utf-8"), o + 4 + n
    except UnicodeDecodeError:
        raise ValueError(f"{what}: a frame id is not UTF-8") from None


def odometry_fields_from_cdr(data: bytes) -> tuple[int, str, str, tuple[float, ...]]:
    """(stamp ns, header.frame_id, child_frame_id, values) of a serialised nav_msgs/Odometry.

    values = (position.x, position.y, orientation.x, .y, .z, .w, linear.x, linear.y, angular.z):
    what conversions.odometry_from_fields needs. Odometry is Header, string child_frame_id,
    PoseWithCovariance {Point, Quaternion, float64[36]}, TwistWithCovariance {Vector3 linear,
    Vector3 angular, float64[36]}.
    """
    e = _endian(data, "odometry")
    stamp = stamp_ns_from_cdr(data)
    frame_id, o = _string(data, 8, e, "odometry")
    child, o = _string(data, o, e, "odometry")
    o = (o + 7) & ~7
    if 4 + o + 85 * 8 > len(data):  # pose 7 + 36, twist 6 + 36 float64
        raise ValueError("odometry: truncated message")
    px, py, _pz, qx, qy, qz, qw = struct.unpack_from(e + "7d", data, 4 + o)
    ux, uy, _uz, _wx, _wy, wz = struct.unpack_from(e + "6d", data, 4 + o + 43 * 8)
    return stamp, frame_id, child, (px, py, qx, qy, qz, qw, ux, uy, wz)


def wrench_from_cdr(data: bytes) -> SimpleNamespace:
    """The fields of a serialised geometry_msgs/WrenchStamped that the 3-DOF model uses, as attributes
    (header.stamp.sec/nanosec, header.frame_id, wrench.force.x, wrench.torque.z) for conv.decode_wrench.

    WrenchStamped is Header {Time {int32 sec, uint32 nanosec}, string frame_id}, then Wrench
    {force, torque: 3 float64 each}. ~50x cheaper than rclpy's deserialize_message.
    """
    if len(data) < 16:
        raise ValueError("wrench: truncated message")
    e = "<" if data[1] & 1 else ">"
    sec, nanosec, n = struct.unpack_from(e + "iII", data, 4)
    end = 16 + n
    if n == 0 or end > len(data):
        raise ValueError("wrench: malformed frame_id")
    frame_id = data[16 : end - 1].decode("utf-8")
    o = 4 + ((end - 4 + 7) & ~7)
    if o + 48 > len(data):
        raise ValueError("wrench: truncated message")
    fx, fy, fz, tx, ty, tz = struct.unpack_from(e + "6d", data, o)
    return SimpleNamespace(
        header=SimpleNamespace(stamp=SimpleNamespace(sec=sec, nanosec=nanosec), frame_id=frame_id),
        wrench=SimpleNamespace(force=SimpleNamespace(x=fx, y=fy, z=fz), torque=SimpleNamespace(x=tx, y=ty, z=tz)),
    )
