"""Cheap reads of the node set's input messages straight from their serialised (CDR) bytes, and
cheap writes of its per-step output messages (the encoders at the end).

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

import array
import struct
import sys
from types import SimpleNamespace
from typing import Any

import numpy as np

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


# ---------------------------------------------------------------------------
# Writing: the node set's per-step messages as CDR bytes, for Publisher.publish(bytes)
# ---------------------------------------------------------------------------
# rclpy's publish(msg) converts the Python message to its C struct and serialises that:
# ~40 us for an Odometry (its two covariances) and ~25 us for the internals' JointState
# (20 names), on every step. The encoders below pack the same bytes from the message's
# fields in a few microseconds: the frame ids and names are packed once per value (cached),
# the numbers with one struct call per block. Little-endian CDR (XCDR1), as rmw_fastrtps
# writes on this machine; tests/unit/test_cdr_write.py checks them byte for byte against
# rclpy's serialize_message.
_ENCAP_LE = b"\x00\x01\x00\x00"
_STAMP_LE = struct.Struct("<iI")
_POSE_LE = struct.Struct("<7d")  # position (3), orientation (4)
_TWIST_LE = struct.Struct("<6d")  # linear (3), angular (3)
_UINT_LE = struct.Struct("<I")


def _cdr_string(text: str, offset: int) -> tuple[bytes, int]:
    """A string at payload ``offset``: padding to 4, uint32 length with the NUL, the bytes; the next offset."""
    data = text.encode("utf-8") + b"\0"
    pad = (-offset) & 3
    return b"\0" * pad + _UINT_LE.pack(len(data)) + data, offset + pad + 4 + len(data)


_FRAMES_CACHE: dict[tuple[str, ...], bytes] = {}


def _strings_then_align8(strings: tuple[str, ...]) -> bytes:
    """The strings after a header stamp (payload offset 8), then padding to 8 (the doubles that follow)."""
    packed = _FRAMES_CACHE.get(strings)
    if packed is None:
        parts, o = [], 8
        for text in strings:
            part, o = _cdr_string(text, o)
            parts.append(part)
        packed = b"".join(parts) + b"\0" * ((-o) & 7)
        if len(_FRAMES_CACHE) < 64:  # a node has a few frame ids; never grow without bound
            _FRAMES_CACHE[strings] = packed
    return packed


_LITTLE = sys.byteorder == "little"


def _doubles(values: Any, count: int) -> bytes:
    """A fixed float64[count] array (a numpy array in rclpy's messages) as little-endian bytes."""
    if _LITTLE and isinstance(values, np.ndarray) and values.dtype == np.float64 and values.shape == (count,):
        return values.tobytes()
    data = np.asarray(values, dtype="<f8")
    if data.shape != (count,):
        raise ValueError(f"expected {count} float64 values, got shape {data.shape}")
    return data.tobytes()


def odometry_to_cdr(msg: Any) -> bytes:
    """The CDR bytes of a nav_msgs/Odometry, equal to ``rclpy.serialization.serialize_message(msg)``."""
    st = msg.header.stamp
    pose, twist = msg.pose, msg.twist
    p, q = pose.pose.position, pose.pose.orientation
    lin, ang = twist.twist.linear, twist.twist.angular
    return b"".join(
        (
            _ENCAP_LE,
            _STAMP_LE.pack(st.sec, st.nanosec),
            _strings_then_align8((msg.header.frame_id, msg.child_frame_id)),
            _POSE_LE.pack(p.x, p.y, p.z, q.x, q.y, q.z, q.w),
            _doubles(pose.covariance, 36),
            _TWIST_LE.pack(lin.x, lin.y, lin.z, ang.x, ang.y, ang.z),
            _doubles(twist.covariance, 36),
        )
    )


def wrench_to_cdr(msg: Any) -> bytes:
    """The CDR bytes of a geometry_msgs/WrenchStamped, equal to ``serialize_message(msg)``."""
    st = msg.header.stamp
    f, t = msg.wrench.force, msg.wrench.torque
    return b"".join(
        (
            _ENCAP_LE,
            _STAMP_LE.pack(st.sec, st.nanosec),
            _strings_then_align8((msg.header.frame_id,)),
            _TWIST_LE.pack(f.x, f.y, f.z, t.x, t.y, t.z),
        )
    )


def clock_to_cdr(stamp_ns: int) -> bytes:
    """The CDR bytes of a rosgraph_msgs/Clock at ``stamp_ns`` (>= 0), equal to ``serialize_message``'s."""
    sec, nanosec = divmod(stamp_ns, NS_PER_S)
    return _ENCAP_LE + _STAMP_LE.pack(sec, nanosec)


_NAMES_CACHE: dict[tuple[str, tuple[str, ...]], tuple[bytes, int]] = {}


def _double_sequence(values: Any, offset: int) -> tuple[bytes, int]:
    """A float64 sequence at payload ``offset``: padding to 4, uint32 count, (padding to 8, values)."""
    if _LITTLE and isinstance(values, array.array) and values.typecode == "d":  # rclpy's float64[]
        data = values.tobytes()
    else:
        data = np.asarray(values, dtype="<f8").tobytes()
    pad = (-offset) & 3
    out = b"\0" * pad + _UINT_LE.pack(len(data) // 8)
    offset += pad + 4
    if data:  # an empty sequence has no element to align
        pad8 = (-offset) & 7
        out += b"\0" * pad8 + data
        offset += pad8 + len(data)
    return out, offset


def joint_state_to_cdr(msg: Any) -> bytes:
    """The CDR bytes of a sensor_msgs/JointState (the controller's internals: named scalars), equal to
    ``serialize_message(msg)``; the header's frame id and the names are packed once (cached)."""
    st = msg.header.stamp
    key = (msg.header.frame_id, tuple(msg.name))
    cached = _NAMES_CACHE.get(key)
    if cached is None:
        parts, o = [], 8
        part, o = _cdr_string(key[0], o)
        parts.append(part)
        pad = (-o) & 3
        parts.append(b"\0" * pad + _UINT_LE.pack(len(key[1])))
        o += pad + 4
        for name in key[1]:
            part, o = _cdr_string(name, o)
            parts.append(part)
        cached = (b"".join(parts), o)
        if len(_NAMES_CACHE) < 16:
            _NAMES_CACHE[key] = cached
    prefix, o = cached
    parts = [_ENCAP_LE, _STAMP_LE.pack(st.sec, st.nanosec), prefix]
    for values in (msg.position, msg.velocity, msg.effort):
        part, o = _double_sequence(values, o)
        parts.append(part)
    return b"".join(parts)
