"""Test helpers: random rclpy messages of any type, and a field-by-field comparison.

The filler walks the type's rosidl SLOT_TYPES, so every field of every nested
type gets a value (random floats including extreme magnitudes, random
strings, sequences of random length), and ``assert_same`` compares an rclpy
message with any object that has the same attributes (an mcap-ros2-support
decoded message, another rclpy message) bit for bit.
"""

from __future__ import annotations

import array
import importlib
import math
import random
import struct
from typing import Any

import numpy as np
from rosidl_parser.definition import (
    AbstractNestedType,
    AbstractString,
    Array,
    BasicType,
    BoundedSequence,
    BoundedString,
    NamespacedType,
)

#: The message types of the node set (docs/interfaces.md) plus /diagnostics.
NODE_SET_TYPES = (
    "nav_msgs/msg/Odometry",
    "geometry_msgs/msg/WrenchStamped",
    "trajectory_msgs/msg/MultiDOFJointTrajectory",
    "nav_msgs/msg/Path",
    "sensor_msgs/msg/JointState",
    "rosgraph_msgs/msg/Clock",
    "diagnostic_msgs/msg/DiagnosticArray",
)

_INT_RANGES = {
    "int8": (-(2**7), 2**7 - 1),
    "uint8": (0, 2**8 - 1),
    "int16": (-(2**15), 2**15 - 1),
    "uint16": (0, 2**16 - 1),
    "int32": (-(2**31), 2**31 - 1),
    "uint32": (0, 2**32 - 1),
    "int64": (-(2**63), 2**63 - 1),
    "uint64": (0, 2**64 - 1),
}


def message_class(type_name: str) -> Any:
    pkg, ns, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{ns}"), name)


def _random_float(rng: random.Random, single: bool) -> float:
    kind = rng.random()
    if kind < 0.1:
        return 0.0
    if kind < 0.2:
        v = rng.choice([1e-300, -1e-300, 1e300, -1e300, 5e-324]) if not single else rng.choice([1e-30, -1e30])
    else:
        v = rng.uniform(-1e3, 1e3)
    if single:
        v = struct.unpack("<f", struct.pack("<f", v))[0]
    return v


def _random_string(rng: random.Random, max_len: int | None = None) -> str:
    n = rng.randint(0, 12 if max_len is None else max_len)
    alphabet = "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_/ -.:"
    return "".join(rng.choice(alphabet) for _ in range(n))


def _random_value(t: Any, rng: random.Random, depth: int) -> Any:
    if isinstance(t, BasicType):
        name = t.typename
        if name in ("double", "long double"):
            return _random_float(rng, False)
        if name == "float":
            return _random_float(rng, True)
        if name == "boolean":
            return rng.random() < 0.5
        if name in ("octet", "byte"):
            return bytes([rng.randint(0, 255)])
        if name == "char":
            return chr(rng.randint(32, 126))
        lo, hi = _INT_RANGES[name]
        return rng.randint(lo, hi)
    if isinstance(t, AbstractString):
        return _random_string(rng, t.maximum_size if isinstance(t, BoundedString) else None)
    if isinstance(t, NamespacedType):
        return random_message("/".join(t.namespaced_name()), rng, depth + 1)
    if isinstance(t, AbstractNestedType):
        if isinstance(t, Array):
            n = t.size
        elif isinstance(t, BoundedSequence):
            n = rng.randint(0, t.maximum_size)
        else:
            n = rng.randint(0, 4 if depth > 1 else 6)
        return [_random_value(t.value_type, rng, depth) for _ in range(n)]
    raise TypeError(f"unhandled slot type {t!r}")


def random_message(type_name: str, rng: random.Random, depth: int = 0) -> Any:
    cls = message_class(type_name)
    msg = cls()
    for field_name, slot in zip(msg.get_fields_and_field_types(), cls.SLOT_TYPES, strict=True):
        value = _random_value(slot, rng, depth)
        if isinstance(slot, AbstractNestedType) and isinstance(slot.value_type, BasicType):
            tn = slot.value_type.typename
            if tn in ("octet", "byte"):
                value = [bytes(v) for v in value]
        setattr(msg, field_name, value)
    return msg


def _same_float(a: float, b: float) -> bool:
    if math.isnan(a) and math.isnan(b):
        return True
    return struct.pack("<d", float(a)) == struct.pack("<d", float(b))


def assert_same(expected: Any, actual: Any, path: str = "msg") -> None:
    """Every field of the rclpy message ``expected`` equals ``actual``'s attribute of the same name."""
    if hasattr(expected, "get_fields_and_field_types"):
        for name in expected.get_fields_and_field_types():
            assert hasattr(actual, name), f"{path}.{name} missing in the decoded message"
            assert_same(getattr(expected, name), getattr(actual, name), f"{path}.{name}")
        return
    if isinstance(expected, (list, tuple, array.array, np.ndarray)):
        exp = list(expected)
        act = list(actual) if not isinstance(actual, (bytes, bytearray)) else list(actual)
        assert len(exp) == len(act), f"{path}: length {len(act)} != {len(exp)}"
        for i, (e, a) in enumerate(zip(exp, act, strict=True)):
            assert_same(e, a, f"{path}[{i}]")
        return
    if isinstance(expected, float) or isinstance(expected, np.floating):
        assert isinstance(actual, (float, int, np.floating)), f"{path}: {actual!r} is not a number"
        assert _same_float(float(expected), float(actual)), f"{path}: {actual!r} != {expected!r}"
        return
    if isinstance(expected, bytes):
        a = actual if isinstance(actual, (bytes, bytearray)) else bytes([int(actual)])
        assert bytes(a) == expected, f"{path}: {actual!r} != {expected!r}"
        return
    if isinstance(expected, (bool, np.bool_)):
        assert bool(actual) == bool(expected), f"{path}: {actual!r} != {expected!r}"
        return
    if isinstance(expected, (int, np.integer)):
        a = actual[0] if isinstance(actual, (bytes, bytearray)) and len(actual) == 1 else actual
        assert int(a) == int(expected), f"{path}: {actual!r} != {expected!r}"
        return
    assert actual == expected, f"{path}: {actual!r} != {expected!r}"
