"""Configuration blocks declared once: each field's default, unit, range and description.

A ``Block`` is the one home of a configuration block's rules. The same
declaration serves

- the YAML loaders (``Block.validate``: unknown keys, types, ranges, defaults filled),
- the node parameter declarations (``iqv_vessel_sim.ros.node_support.declare_block``
  turns every field into a ROS parameter with a ``ParameterDescriptor``), and
- the documentation tables (``Block.markdown_table``; a test keeps docs/ in sync).

Errors are ``ValueError`` naming the dotted field and what was expected, like
every other loader (``iqv_vessel_sim.validation``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from iqv_vessel_sim.validation import check_keys, require_choice, require_number

KINDS = ("number", "integer", "choice", "bool", "string")
#: The largest controller gain any block accepts: beyond it a value is a typo, not a tuning.
GAIN_MAX = 1e9


@dataclass(frozen=True)
class Field:
    """One key of a block. ``kind`` is number, integer, choice, bool or string."""

    name: str
    default: Any
    unit: str
    description: str
    kind: str = "number"
    minimum: float | None = None
    maximum: float | None = None
    exclusive_minimum: bool = False
    choices: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"field {self.name}: kind must be one of {', '.join(KINDS)}, got {self.kind!r}")
        if self.kind == "choice" and self.default not in self.choices:
            raise ValueError(f"field {self.name}: default {self.default!r} is not among its choices")
        if self.default is not None:
            self.validate(self.default, self.name)  # a default outside its own range is a programming error

    def validate(self, value: Any, where: str) -> Any:
        """The value checked (and a number made a float), or a ValueError naming ``where``."""
        if self.kind == "number":
            return require_number(value, where, self.minimum, self.maximum, self.exclusive_minimum)
        if self.kind == "integer":
            if isinstance(value, bool) or not isinstance(value, int):
                raise ValueError(f"{where}: expected an integer, got {value!r}")
            require_number(value, where, self.minimum, self.maximum, self.exclusive_minimum)
            return int(value)
        if self.kind == "choice":
            return require_choice(value, where, self.choices)
        if self.kind == "bool":
            if not isinstance(value, bool):
                raise ValueError(f"{where}: expected true or false, got {value!r}")
            return value
        if not isinstance(value, str):
            raise ValueError(f"{where}: expected a string, got {value!r}")
        return value

    @property
    def range_text(self) -> str:
        """The allowed values in words, as the docs tables show them."""
        if self.kind == "choice":
            return " \\| ".join(f"`{c}`" for c in self.choices)
        if self.kind == "bool":
            return "`true` \\| `false`"
        if self.kind == "string":
            return "text"
        lo = "" if self.minimum is None else f"{'>' if self.exclusive_minimum else '>='} {self.minimum:g}"
        hi = "" if self.maximum is None else f"<= {self.maximum:g}"
        return ", ".join(p for p in (lo, hi) if p) or "any"


@dataclass(frozen=True)
class Block:
    """A named group of fields (a YAML mapping such as ``controller.gains``)."""

    name: str
    fields: tuple[Field, ...]
    description: str = ""
    _index: dict[str, Field] = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        names = [f.name for f in self.fields]
        if len(set(names)) != len(names):
            raise ValueError(f"block {self.name}: a field is declared twice")
        self._index.update((f.name, f) for f in self.fields)

    def __getitem__(self, name: str) -> Field:
        return self._index[name]

    def __contains__(self, name: object) -> bool:
        return name in self._index

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self._index)

    def defaults(self) -> dict[str, Any]:
        return {f.name: f.default for f in self.fields}

    def validate(
        self, cfg: Mapping[str, Any] | None, where: str | None = None, partial: bool = False
    ) -> dict[str, Any]:
        """Every field of ``cfg`` checked, the defaults filled in (unless ``partial``)."""
        where = where or self.name
        if cfg is None:
            cfg = {}
        if not isinstance(cfg, Mapping):
            raise ValueError(f"{where}: expected a mapping with keys among {', '.join(self.names)}, got {cfg!r}")
        check_keys(cfg, optional=self.names, where=where)
        out = {} if partial else self.defaults()
        for key, value in cfg.items():
            out[key] = self._index[key].validate(value, f"{where}.{key}")
        return out

    def markdown_table(self, prefix: str = "") -> str:
        """| key | unit | default | allowed | meaning | rows, one per field."""
        rows = ["| key | unit | default | allowed | meaning |", "|---|---|---|---|---|"]
        for f in self.fields:
            default = "`true`" if f.default is True else "`false`" if f.default is False else f"`{f.default}`"
            rows.append(f"| `{prefix}{f.name}` | {f.unit or '-'} | {default} | {f.range_text} | {f.description} |")
        return "\n".join(rows)
