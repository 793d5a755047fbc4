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

import array
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from iqv_vessel_sim.validation import _short, check_keys, require_choice, require_number

#: number, integer, choice, bool, string: one value; vector: a list of ``length`` numbers (or a word among
#: ``choices``); strings: a list of strings (a string-array node parameter); block: a nested mapping
#: (``block``); list: a list of ``block`` entries; custom: checked by ``check`` (a rule no kind expresses,
#: e.g. strictly increasing waypoint times), described by ``allowed``.
KINDS = ("number", "integer", "choice", "bool", "string", "vector", "strings", "block", "list", "custom")
#: The largest controller gain any block accepts: beyond it a value is a typo, not a tuning.
GAIN_MAX = 1e9
_SEQUENCES = (list, tuple, array.array)  # array.array: what rclpy gives for a double-array parameter


@dataclass(frozen=True)
class Field:
    """One key of a block; ``kind`` is one of KINDS.

    ``required``: the key must be given (``default`` is then only what a node parameter of the same name
    starts with). ``minimum``/``maximum`` bound a number, an integer or each element of a vector.
    ``runtime``: as a node parameter, settable while the node runs (every other one is read-only).
    """

    name: str
    default: Any
    unit: str
    description: str
    kind: str = "number"
    minimum: float | None = None
    maximum: float | None = None
    exclusive_minimum: bool = False
    choices: tuple[str, ...] = ()
    required: bool = False
    length: int = 0  # vector: number of elements
    block: Block | None = None  # block: the nested block; list: the block of each entry
    min_items: int = 0  # list: fewest entries
    switch: bool = False  # block: also true (the block's defaults), false or null (off)
    check: Callable[[Any, str], Any] | None = None  # custom: value, where -> checked value (ValueError)
    allowed: str = ""  # custom: the allowed values in words, for the docs
    runtime: bool = False  # node parameter: settable at run time (else read-only)

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"field {self.name}: kind must be one of {', '.join(KINDS)}, got {self.kind!r}")
        if self.kind == "choice" and self.default is not None and self.default not in self.choices:
            raise ValueError(f"field {self.name}: default {self.default!r} is not among its choices")
        if self.kind == "vector" and self.length < 1:
            raise ValueError(f"field {self.name}: a vector needs a length >= 1")
        if self.kind in ("block", "list") and self.block is None:
            raise ValueError(f"field {self.name}: a {self.kind} field needs its block")
        if self.kind == "custom" and (self.check is None or not self.allowed):
            raise ValueError(f"field {self.name}: a custom field needs check and allowed")
        if isinstance(self.default, (list, dict, set)):
            raise ValueError(f"field {self.name}: a default must be immutable (a tuple, not a list)")
        if self.default is not None:
            self.validate(self.default, self.name)  # a default outside its own range is a programming error

    def validate(self, value: Any, where: str) -> Any:
        """The value checked (a number made a float, a vector a tuple), or a ValueError naming ``where``."""
        kind = self.kind
        if kind == "number":
            return require_number(value, where, self.minimum, self.maximum, self.exclusive_minimum)
        if kind == "integer":
            if isinstance(value, bool) or not isinstance(value, int):
                raise ValueError(f"{where}: expected an integer, got {value!r}")
            try:
                require_number(value, where, self.minimum, self.maximum, self.exclusive_minimum)
            except ValueError as exc:
                raise ValueError(str(exc).replace(": expected a number", ": expected an integer", 1)) from None
            return int(value)
        if kind == "choice":
            return require_choice(value, where, self.choices)
        if kind == "bool":
            if not isinstance(value, bool):
                raise ValueError(f"{where}: expected true or false, got {value!r}")
            return value
        if kind == "vector":
            return self._vector(value, where)
        if kind == "strings":
            if not isinstance(value, _SEQUENCES) or not all(isinstance(v, str) for v in value):
                raise ValueError(f"{where}: expected a list of strings, got {_short(value)}")
            return tuple(value)
        if kind == "block":
            assert self.block is not None
            if self.switch and (value is None or isinstance(value, bool)):
                return value
            if self.switch and not isinstance(value, Mapping):
                raise ValueError(
                    f"{where}: expected true, false or a mapping with {', '.join(self.block.names)}, got {value!r}"
                )
            return self.block.validate(value, where)
        if kind == "list":
            assert self.block is not None
            if not isinstance(value, (list, tuple)) or len(value) < self.min_items:
                size = f"at least {self.min_items} entries" if self.min_items > 1 else "entries"
                what = "a non-empty list" if self.min_items == 1 else "a list"
                raise ValueError(f"{where}: expected {what} of {size} with {', '.join(self.block.names)}")
            block = self.block
            return [block.validate(item, f"{where}[{i}]") for i, item in enumerate(value)]
        if kind == "custom":
            assert self.check is not None
            return self.check(value, where)
        if not isinstance(value, str):
            raise ValueError(f"{where}: expected a string, got {value!r}")
        return value

    def _vector(self, value: Any, where: str) -> Any:
        if isinstance(value, str) and value in self.choices:
            return value
        if not isinstance(value, _SEQUENCES) or len(value) != self.length:
            words = f" or one of {', '.join(self.choices)}" if self.choices else ""
            raise ValueError(f"{where}: expected a list of {self.length} numbers{words}, got {_short(value)}")
        lo, hi, excl = self.minimum, self.maximum, self.exclusive_minimum
        return tuple(require_number(v, f"{where}[{i}]", lo, hi, excl) for i, v in enumerate(value))

    @property
    def range_text(self) -> str:
        """The allowed values in words, as the docs tables show them."""
        if self.kind == "choice":
            return " \\| ".join(f"`{c}`" for c in self.choices)
        if self.kind == "bool":
            return "`true` \\| `false`"
        if self.kind == "string":
            return "text"
        if self.kind == "strings":
            return "list of text"
        if self.kind == "custom":
            return self.allowed
        if self.kind == "block":
            assert self.block is not None
            text = f"mapping (`{self.block.name}`)"
            return f"`true` \\| `false` \\| {text}" if self.switch else text
        if self.kind == "list":
            assert self.block is not None
            return f"{'non-empty ' if self.min_items else ''}list of `{self.block.name}`"
        lo = "" if self.minimum is None else f"{'>' if self.exclusive_minimum else '>='} {self.minimum:g}"
        hi = "" if self.maximum is None else f"<= {self.maximum:g}"
        bounds = ", ".join(p for p in (lo, hi) if p)
        if self.kind == "vector":
            text = f"{self.length} numbers" + (f", each {bounds}" if bounds else "")
            return text + "".join(f" \\| `{c}`" for c in self.choices)
        return bounds or "any"

    @property
    def default_text(self) -> str:
        """The default as the docs tables show it."""
        if self.required:
            return "required"
        d = self.default
        if d is None:
            return "-"
        if isinstance(d, bool):
            return "`true`" if d else "`false`"
        if isinstance(d, tuple):
            return "`[" + ", ".join(v if isinstance(v, str) else f"{v:g}" for v in d) + "]`"
        return f"`{d}`"


def positive_gain(name: str, default: float, unit: str, text: str) -> Field:
    """A controller gain in (0, GAIN_MAX] (the controllers' ``controller.gains`` blocks)."""
    return Field(name, default, unit, text, minimum=0.0, exclusive_minimum=True, maximum=GAIN_MAX)


def nonnegative_gain(name: str, default: float, unit: str, text: str) -> Field:
    """A controller gain in [0, GAIN_MAX] (a robust gain or a margin that may be off)."""
    return Field(name, default, unit, text, minimum=0.0, maximum=GAIN_MAX)


@dataclass(frozen=True)
class Block:
    """A named group of fields (a YAML mapping such as ``controller.gains``)."""

    name: str
    fields: tuple[Field, ...]
    description: str = ""
    _index: dict[str, Field] = field(default_factory=dict, init=False, repr=False, compare=False)
    _required: tuple[str, ...] = field(default=(), init=False, repr=False, compare=False)
    _names: tuple[str, ...] = field(default=(), init=False, repr=False, compare=False)
    _defaults: dict[str, Any] = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        names = [f.name for f in self.fields]
        if len(set(names)) != len(names):
            raise ValueError(f"block {self.name}: a field is declared twice")
        self._index.update((f.name, f) for f in self.fields)
        object.__setattr__(self, "_names", tuple(names))
        object.__setattr__(self, "_required", tuple(f.name for f in self.fields if f.required))
        # defaults are immutable (numbers, strings, tuples, None): a shallow copy per validation is enough
        self._defaults.update((f.name, f.default) for f in self.fields if not f.required)

    def __getitem__(self, name: str) -> Field:
        return self._index[name]

    def __contains__(self, name: object) -> bool:
        return name in self._index

    @property
    def names(self) -> tuple[str, ...]:
        return self._names

    @property
    def required(self) -> tuple[str, ...]:
        return self._required

    def defaults(self) -> dict[str, Any]:
        """The optional fields' defaults (a required field has none in a file)."""
        return dict(self._defaults)

    def validate(
        self, cfg: Mapping[str, Any] | None, where: str | None = None, partial: bool = False
    ) -> dict[str, Any]:
        """Every field of ``cfg`` checked, the defaults filled in (unless ``partial``)."""
        where = where or self.name
        if cfg is None:
            cfg = {}
        if not isinstance(cfg, Mapping):
            raise ValueError(f"{where}: expected a mapping with keys among {', '.join(self.names)}, got {cfg!r}")
        required = () if partial else self._required
        if not (cfg.keys() <= self._index.keys() and all(k in cfg for k in required)):
            check_keys(cfg, required=required, optional=self.names, where=where)  # raises, naming the key
        out = {} if partial else self.defaults()
        for key, value in cfg.items():
            out[key] = self._index[key].validate(value, f"{where}.{key}")
        return out

    def markdown_table(self, prefix: str = "") -> str:
        """| key | unit | default | allowed | meaning | rows, one per field."""
        rows = ["| key | unit | default | allowed | meaning |", "|---|---|---|---|---|"]

        def cell(text: str) -> str:
            return text.replace("|", "\\|")  # a table cell

        for f in self.fields:
            text = f.description + (" Settable at run time." if f.runtime else "")
            rows.append(f"| `{prefix}{f.name}` | {f.unit or '-'} | {f.default_text} | {f.range_text} | {cell(text)} |")
        return "\n".join(rows)
