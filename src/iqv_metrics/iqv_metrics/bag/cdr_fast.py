"""Fast CDR decoding of the node set's per-sample message types (pure Python, struct-based).

The evaluator decodes every odometry, wrench and internals message of a run;
mcap-ros2-support's generic decoder spends ~80 us per Odometry. These
decoders read the fixed layouts of nav_msgs/msg/Odometry,
geometry_msgs/msg/WrenchStamped and sensor_msgs/msg/JointState directly
(XCDR1, either byte order, alignment relative to the payload after the 4-byte
encapsulation header) into plain attribute objects with the same field names.

They are used only when the recording's schema has exactly the field layout
they were written for (the schema text with comments and blank lines removed
hashes to a known value), and a message whose length does not come out
exactly falls back to the generic decoder: a wrong fast path can only cost
speed, never values. tests/recording/test_cdr_fast.py checks them against
mcap-ros2-support on random messages.
"""

from __future__ import annotations

import hashlib
import struct
from collections.abc import Callable
from types import SimpleNamespace
from typing import Any

__all__ = ["fast_decoder", "schema_signature", "LayoutError"]


class LayoutError(ValueError):
    """The message bytes do not have the expected layout."""


def schema_signature(schema_text: str | bytes) -> str:
    """sha256 of the definition without comments, blank lines and repeated whitespace."""
    if isinstance(schema_text, bytes):
        schema_text = schema_text.decode("utf-8", "replace")
    lines = []
    for line in schema_text.splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            lines.append(" ".join(line.split()))
    return hashlib.sha256("\n".join(lines).encode()).hexdigest()


def _align(o: int, n: int) -> int:
    return (o + n - 1) & ~(n - 1)


def _string(b: bytes, o: int, e: str) -> tuple[str, int]:
    o = _align(o, 4)
    (n,) = struct.unpack_from(e + "I", b, 4 + o)
    start = 4 + o + 4
    if n == 0 or start + n > len(b):
        raise LayoutError("string")
    return b[start : start + n - 1].decode("utf-8"), o + 4 + n


def _header(b: bytes, e: str) -> tuple[SimpleNamespace, int]:
    sec, nsec = struct.unpack_from(e + "iI", b, 4)
    frame_id, o = _string(b, 8, e)
    return SimpleNamespace(stamp=SimpleNamespace(sec=sec, nanosec=nsec), frame_id=frame_id), o


def _endian(b: bytes) -> str:
    if len(b) < 12 or b[0] != 0:
        raise LayoutError("encapsulation")
    if b[1] == 1:
        return "<"
    if b[1] == 0:
        return ">"
    raise LayoutError("encapsulation")


def _end(b: bytes, o: int) -> None:
    # Never past the end. Fewer bytes used than sent is normal: the serializer's buffer
    # size is an upper bound (alignment it reserved for empty sequences), readers ignore the tail.
    if o > len(b) - 4 or len(b) - 4 - o >= 64:
        raise LayoutError("length")


def _vec3(v: tuple[float, ...]) -> SimpleNamespace:
    return SimpleNamespace(x=v[0], y=v[1], z=v[2])


def decode_odometry(b: bytes) -> SimpleNamespace:
    e = _endian(b)
    header, o = _header(b, e)
    child, o = _string(b, o, e)
    o = _align(o, 8)
    p = struct.unpack_from(e + "43d", b, 4 + o)
    o += 43 * 8
    t = struct.unpack_from(e + "42d", b, 4 + o)
    o += 42 * 8
    _end(b, o)
    pose = SimpleNamespace(
        pose=SimpleNamespace(position=_vec3(p[0:3]), orientation=SimpleNamespace(x=p[3], y=p[4], z=p[5], w=p[6])),
        covariance=list(p[7:43]),
    )
    twist = SimpleNamespace(
        twist=SimpleNamespace(linear=_vec3(t[0:3]), angular=_vec3(t[3:6])),
        covariance=list(t[6:42]),
    )
    return SimpleNamespace(header=header, child_frame_id=child, pose=pose, twist=twist)


def decode_wrench_stamped(b: bytes) -> SimpleNamespace:
    e = _endian(b)
    header, o = _header(b, e)
    o = _align(o, 8)
    w = struct.unpack_from(e + "6d", b, 4 + o)
    _end(b, o + 48)
    return SimpleNamespace(header=header, wrench=SimpleNamespace(force=_vec3(w[0:3]), torque=_vec3(w[3:6])))


#: the last name sequence seen: (payload offset, [(offset, bytes of length + text)], end offset, names)
_names_cache: list[Any] = [-1, [], 0, []]


def decode_joint_state(b: bytes) -> SimpleNamespace:
    e = _endian(b)
    header, o = _header(b, e)
    o = _align(o, 4)
    # controller/internals repeats the same names in every message: reuse them when every
    # count/length/text agrees (the padding between strings is not compared: it is arbitrary)
    start, checks, end, cached_names = _names_cache
    if start == o and checks and all(b[4 + off : 4 + off + len(x)] == x for off, x in checks):
        names = list(cached_names)
        o = end
    else:
        checks = [(o, b[4 + o : 4 + o + 4])]
        (count,) = struct.unpack_from(e + "I", b, 4 + o)
        o += 4
        if count > len(b):
            raise LayoutError("name count")
        names = []
        for _ in range(count):
            at = _align(o, 4)
            s, o = _string(b, o, e)
            checks.append((at, b[4 + at : 4 + o]))
            names.append(s)
        _names_cache[:] = [checks[0][0], checks, o, list(names)]
    arrays = []
    for _ in range(3):
        o = _align(o, 4)
        (n,) = struct.unpack_from(e + "I", b, 4 + o)
        o += 4
        if n:
            o = _align(o, 8)
            if 4 + o + 8 * n > len(b):
                raise LayoutError("array")
            arrays.append(list(struct.unpack_from(e + f"{n}d", b, 4 + o)))
            o += 8 * n
        else:
            arrays.append([])
    _end(b, o)
    return SimpleNamespace(header=header, name=names, position=arrays[0], velocity=arrays[1], effort=arrays[2])


#: type -> (schema_signature() of the definition rosbag2 writes for the type in Jazzy, decoder).
#: The tests recompute the signatures from the installed .msg files.
_DECODERS: dict[str, tuple[str, Callable[[bytes], SimpleNamespace]]] = {
    "nav_msgs/msg/Odometry": ("87d13e2fd4999f394ef31e9dc73d67b53157deb95022e0f1dfee21f79df9007a", decode_odometry),
    "geometry_msgs/msg/WrenchStamped": (
        "57d15307b10e6a015e2df86b5c87161a89a32c66ef0f5461c4641f66c034f567",
        decode_wrench_stamped,
    ),
    "sensor_msgs/msg/JointState": (
        "636b8235447e0327db3ceb8565ed0f3a6fbb24930a378d100473dce7a8f24144",
        decode_joint_state,
    ),
}


def fast_decoder(
    schema_name: str, schema_data: bytes | str
) -> Callable[[Callable[[bytes], Any]], Callable[[bytes], Any]] | None:
    """For a known type with the known layout: a wrapper(generic) -> decode function; else None."""
    entry = _DECODERS.get(schema_name)
    if entry is None or schema_signature(schema_data) != entry[0]:
        return None
    fast = entry[1]

    def wrap(generic: Callable[[bytes], Any]) -> Callable[[bytes], Any]:
        def decode(data: bytes) -> Any:
            try:
                return fast(data)
            except (LayoutError, struct.error, UnicodeDecodeError):
                return generic(data)

        return decode

    return wrap
