"""A YAML emitter with yaml-cpp's block layout: what ``YAML::Dump`` prints (pure).

rosbag2 writes its bag metadata and the channels' ``offered_qos_profiles`` with
yaml-cpp; :func:`yaml_cpp_dump` reproduces that text byte for byte for the
values those hold (mappings, sequences, strings, numbers, booleans, null).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

__all__ = ["yaml_cpp_dump"]

_PLAIN_FORBIDDEN_START = frozenset(",[]{}#&*!|>'\"%@`")
_NULL_WORDS = frozenset({"~", "null", "Null", "NULL"})


def _yaml_scalar(value: Any) -> str:
    """A scalar as yaml-cpp's emitter writes it: plain when IsValidPlainScalar, else double-quoted."""
    if value is None:
        return "~"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    s = str(value)
    if _is_valid_plain_scalar(s):
        return s
    escaped = s.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n").replace("\t", "\\t")
    return f'"{escaped}"'


def _is_valid_plain_scalar(s: str) -> bool:
    # yaml-cpp emitterutils.cpp IsValidPlainScalar (block context).
    if s == "" or s in _NULL_WORDS:
        return False
    if s[0] in " \t\r\n" or s[0] in _PLAIN_FORBIDDEN_START:
        return False
    if s[0] in "-?:" and (len(s) == 1 or s[1] in " \t\r\n"):
        return False
    if s.endswith(" ") or s.endswith(":"):
        return False
    if ": " in s or " #" in s or "\t" in s or "\n" in s or "\r" in s:
        return False
    return all(0x20 <= ord(c) != 0x7F for c in s)


def _emit(value: Any, indent: int, lines: list[str], prefix: str) -> None:
    """Append the block form of ``value`` whose first line starts with ``prefix``."""
    pad = " " * indent
    if isinstance(value, Mapping):
        if not value:
            lines.append(prefix + "{}")
            return
        first = True
        for k, v in value.items():
            lead = prefix if first else pad
            first = False
            key = _yaml_scalar(k)
            if isinstance(v, Mapping) and v:
                lines.append(f"{lead}{key}:")
                _emit(v, indent + 2, lines, " " * (indent + 2))
            elif isinstance(v, (list, tuple)) and v:
                lines.append(f"{lead}{key}:")
                _emit(v, indent + 2, lines, " " * (indent + 2))
            else:
                lines.append(f"{lead}{key}: {_inline(v)}")
        return
    if isinstance(value, (list, tuple)):
        if not value:
            lines.append(prefix + "[]")
            return
        first = True
        for item in value:
            lead = prefix if first else pad
            first = False
            if isinstance(item, (Mapping, list, tuple)) and item:
                _emit(item, indent + 2, lines, lead + "- ")
            else:
                lines.append(f"{lead}- {_inline(item)}")
        return
    lines.append(prefix + _yaml_scalar(value))


def _inline(v: Any) -> str:
    if isinstance(v, Mapping):
        return "{}"
    if isinstance(v, (list, tuple)):
        return "[]"
    return _yaml_scalar(v)


def yaml_cpp_dump(value: Any) -> str:
    """YAML text in yaml-cpp's ``YAML::Dump`` block style (2-space indent,
    sequences indented under their key, no trailing newline, ``~`` for null)."""
    lines: list[str] = []
    _emit(value, 0, lines, "")
    return "\n".join(lines)
