"""Input validation helpers shared by every configuration loader.

Every error is a ``ValueError`` whose message starts with the dotted name of
the offending field and says what was expected.
"""

from __future__ import annotations

import copy
import math
import re
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import yaml
from yaml.composer import ComposerError
from yaml.constructor import ConstructorError
from yaml.events import MappingStartEvent, SequenceStartEvent
from yaml.nodes import MappingNode, Node, SequenceNode

#: Largest configuration file read (bytes); vessel and scenario files are a few kB.
MAX_CONFIG_BYTES = 1024 * 1024
#: Deepest nesting of lists and mappings accepted in a configuration file.
MAX_YAML_DEPTH = 32
#: Most YAML nodes (scalars, lists, mappings) in one document, counting every use of an alias.
MAX_YAML_NODES = 100_000

# YAML 1.1 (PyYAML) resolves an exponent only after a dot and with a sign ("1.0e-5",
# "1.0e+6"): "1e-5" and "1.0e6" would be strings. YAML 1.2's core schema reads them
# as numbers, which is what a user means.
_FLOAT_EXPONENT = re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$")


class ConfigLoader(yaml.SafeLoader):
    """PyYAML's SafeLoader, stricter: duplicate keys are errors, nesting and size are
    bounded (``MAX_YAML_DEPTH``, ``MAX_YAML_NODES``), and ``1e-5`` is a number."""

    _depth = 0

    def compose_node(self, parent: Node | None, index: Any) -> Node | None:
        nested = isinstance(self.peek_event(), (SequenceStartEvent, MappingStartEvent))
        self._depth += nested
        try:
            if self._depth > MAX_YAML_DEPTH:
                raise ComposerError(
                    None,
                    None,
                    f"lists and mappings nested deeper than {MAX_YAML_DEPTH} levels",
                    self.peek_event().start_mark,
                )
            return super().compose_node(parent, index)
        finally:
            self._depth -= nested

    def get_single_node(self) -> Node | None:
        node = super().get_single_node()
        if node is not None:
            _check_expanded_size(node)
        return node

    def construct_mapping(self, node: MappingNode, deep: bool = False) -> dict[Any, Any]:
        if isinstance(node, MappingNode):
            seen: dict[Any, int] = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    first = seen.get(key)
                except TypeError:  # unhashable key: SafeConstructor reports it
                    continue
                if first is not None:
                    raise ConstructorError(
                        "while constructing a mapping",
                        node.start_mark,
                        f"duplicate key {key!r} (first given on line {first})",
                        key_node.start_mark,
                    )
                seen[key] = key_node.start_mark.line + 1
        return super().construct_mapping(node, deep=deep)


ConfigLoader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT_EXPONENT, list("-+.0123456789"))


def _check_expanded_size(root: Node) -> None:
    """Refuse documents whose aliases expand to more than MAX_YAML_NODES nodes (a "billion laughs")."""
    sizes: dict[int, int] = {}
    stack: list[tuple[Node, bool]] = [(root, False)]
    while stack:
        node, children_done = stack.pop()
        if id(node) in sizes:
            continue
        if isinstance(node, SequenceNode):
            children = list(node.value)
        elif isinstance(node, MappingNode):
            children = [n for pair in node.value for n in pair]
        else:
            sizes[id(node)] = 1
            continue
        if children_done:
            total = 1 + sum(sizes[id(c)] for c in children)
            if total > MAX_YAML_NODES:
                raise ComposerError(
                    None,
                    None,
                    f"more than {MAX_YAML_NODES} values once aliases are expanded",
                    node.start_mark,
                )
            sizes[id(node)] = total
        else:
            stack.append((node, True))
            stack.extend((c, False) for c in children if id(c) not in sizes)


def parse_yaml(text: str, where: str) -> Any:
    """YAML text -> Python data with :class:`ConfigLoader`; ValueError naming ``where``."""
    try:
        return yaml.load(text, Loader=ConfigLoader)  # ConfigLoader is a SafeLoader
    except yaml.YAMLError as exc:
        raise ValueError(f"{where}: not valid YAML: {exc}") from None
    except RecursionError:
        raise ValueError(f"{where}: not valid YAML: nested too deeply") from None
    except ValueError as exc:  # e.g. an integer of more than 4300 digits (int() refuses it)
        raise ValueError(f"{where}: not a usable YAML value: {exc}") from None


def read_text_file(path: str | Path, what: str = "file") -> str:
    """The UTF-8 text of a configuration file; ValueError naming the file and the problem."""
    p = Path(path)
    if p.is_dir():
        raise ValueError(f"{p}: is a directory, expected a YAML {what}")
    if not p.exists():
        raise ValueError(f"{p}: file not found")
    if not p.is_file():
        raise ValueError(f"{p}: not a regular file, expected a YAML {what}")
    try:
        size = p.stat().st_size
        if size > MAX_CONFIG_BYTES:
            raise ValueError(f"{p}: {size} bytes, larger than the {MAX_CONFIG_BYTES}-byte limit for a {what}")
        raw = p.read_bytes()
    except OSError as exc:
        raise ValueError(f"{p}: cannot read: {exc.strerror or exc}") from None
    nul = raw.find(b"\x00")
    if nul >= 0:
        raise ValueError(f"{p}: a binary file (NUL byte at offset {nul}), expected a YAML {what}")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(
            f"{p}: not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset {exc.start}); save the {what} as UTF-8"
        ) from None


_IMMUTABLE = (str, int, float, bool, type(None))


def copy_plain(data: Any) -> Any:
    """A deep copy of YAML-shaped data (mappings, lists, scalars), ~5x faster than copy.deepcopy on a
    scenario (which a campaign copies for every run); anything else goes through copy.deepcopy."""
    if isinstance(data, _IMMUTABLE):
        return data
    if isinstance(data, dict):
        return {k: copy_plain(v) for k, v in data.items()}
    if isinstance(data, list):
        return [copy_plain(v) for v in data]
    if isinstance(data, tuple):
        return tuple(copy_plain(v) for v in data)
    return copy.deepcopy(data)


def parse_yaml_mapping(text: str, where: str) -> dict[str, Any]:
    """YAML text whose top level is a mapping -> that mapping; ValueError naming ``where``."""
    data = parse_yaml(text, where)
    if not isinstance(data, dict):
        raise ValueError(f"{where}: expected a mapping at the top level, got {type(data).__name__}")
    return data


def load_yaml_mapping(path: str | Path) -> dict[str, Any]:
    """Read a YAML file whose top level is a mapping (limits: see MAX_CONFIG_BYTES, MAX_YAML_*)."""
    p = Path(path)
    return parse_yaml_mapping(read_text_file(p), str(p))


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
        raise ValueError(f"{where}.{unknown[0]}: unknown key; expected one of {', '.join(sorted(allowed))}")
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
        raise ValueError(f"{name}: expected a number, got {_short(value)}")
    try:
        x = float(value)
    except OverflowError:  # only an int can be too large for a float
        raise ValueError(
            f"{name}: expected a finite number, got an integer of {int(value).bit_length()} bits (beyond float range)"
        ) from None
    if not math.isfinite(x):
        raise ValueError(f"{name}: expected a finite number, got {_short(value)}")
    if minimum is not None:
        if exclusive and not x > minimum:
            raise ValueError(f"{name}: expected a number > {minimum}, got {_short(value)}")
        if not exclusive and not x >= minimum:
            raise ValueError(f"{name}: expected a number >= {minimum}, got {_short(value)}")
    if maximum is not None and not x <= maximum:
        raise ValueError(f"{name}: expected a number <= {maximum}, got {_short(value)}")
    return x


def _short(value: Any, limit: int = 80) -> str:
    """repr(value), cut to ``limit`` characters (safe for huge integers)."""
    if isinstance(value, int) and value.bit_length() > 256:
        return f"an integer of {value.bit_length()} bits"
    try:
        text = repr(value)
    except (ValueError, RecursionError):
        return f"a {type(value).__name__}"
    return text if len(text) <= limit else text[: limit - 5] + " ...)"


def require_choice(value: Any, name: str, choices: Iterable[str]) -> str:
    choices = tuple(choices)
    if value not in choices:
        raise ValueError(f"{name}: expected one of {', '.join(choices)}, got {_short(value)}")
    return str(value)


def require_vector(value: Any, name: str, length: int) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple)) or len(value) != length:
        raise ValueError(f"{name}: expected a list of {length} numbers, got {_short(value)}")
    return tuple(require_number(v, f"{name}[{i}]") for i, v in enumerate(value))
