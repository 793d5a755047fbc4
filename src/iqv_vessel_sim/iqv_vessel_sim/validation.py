"""Input validation helpers shared by every configuration loader.

Every error is a ``ValueError`` whose message starts with the dotted name of
the offending field and says what was expected.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Iterable, Mapping

import yaml


def load_yaml_mapping(path: str | Path) -> dict[str, Any]:
    """Read a YAML file whose top level is a mapping."""
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"{p}: file not found")
    try:
        data = yaml.safe_load(p.read_text())
    except yaml.YAMLError as exc:
        raise ValueError(f"{p}: not valid YAML: {exc}") from exc
    if not isinstance(data, dict):
        raise ValueError(f"{p}: expected a mapping at the top level, got {type(data).__name__}")
    return data


def check_keys(
    data: Mapping[str, Any],
    required: Iterable[str] = (),
    optional: Iterable[str] = (),
    where: str = "",
) -> None:
    """Reject unknown keys and report missing required ones."""
    required = tuple(required)
    allowed = set(required) | set(optional)
    unknown = sorted(str(k) for k in data if k not in allowed)
    if unknown:
        raise ValueError(
            f"{where}.{unknown[0]}: unknown key; expected one of {', '.join(sorted(allowed))}"
        )
    missing = [k for k in required if k not in data]
    if missing:
        raise ValueError(f"{where}.{missing[0]}: required key is missing")


def require_number(
    value: Any,
    name: str,
    minimum: float | None = None,
    maximum: float | None = None,
    exclusive: bool = False,
) -> float:
    """A finite real number within [minimum, maximum] (or open at minimum)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{name}: expected a number, got {value!r}")
    x = float(value)
    if not math.isfinite(x):
        raise ValueError(f"{name}: expected a finite number, got {value!r}")
    if minimum is not None:
        if exclusive and not x > minimum:
            raise ValueError(f"{name}: expected a number > {minimum}, got {value!r}")
        if not exclusive and not x >= minimum:
            raise ValueError(f"{name}: expected a number >= {minimum}, got {value!r}")
    if maximum is not None and not x <= maximum:
        raise ValueError(f"{name}: expected a number <= {maximum}, got {value!r}")
    return x


def require_choice(value: Any, name: str, choices: Iterable[str]) -> str:
    choices = tuple(choices)
    if value not in choices:
        raise ValueError(f"{name}: expected one of {', '.join(choices)}, got {value!r}")
    return str(value)


def require_vector(value: Any, name: str, length: int) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple)) or len(value) != length:
        raise ValueError(f"{name}: expected a list of {length} numbers, got {value!r}")
    return tuple(require_number(v, f"{name}[{i}]") for i, v in enumerate(value))
