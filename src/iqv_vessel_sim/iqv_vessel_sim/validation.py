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
from yaml.composer import Composer, ComposerError
from yaml.constructor import ConstructorError, SafeConstructor
from yaml.events import AliasEvent, MappingStartEvent, SequenceStartEvent
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode
from yaml.resolver import Resolver

#: Largest configuration file read (bytes); the committed files are at most a few kB.
MAX_CONFIG_BYTES = 256 * 1024
#: Deepest nesting of lists and mappings accepted in a configuration file, aliases expanded.
MAX_YAML_DEPTH = 32
#: Most YAML nodes (scalars, lists, mappings) in one document, counting every use of an alias.
MAX_YAML_NODES = 10_000
#: Longest number accepted, in characters (a float has 17 significant digits).
MAX_NUMBER_CHARS = 1000
#: Most characters of scalar text in one document, counting every use of an alias.
MAX_YAML_CHARS = 1024 * 1024

# YAML 1.1 (PyYAML) resolves an exponent only after a dot and with a sign ("1.0e-5",
# "1.0e+6"): "1e-5" and "1.0e6" would be strings. YAML 1.2's core schema reads them
# as numbers, which is what a user means.
_FLOAT_EXPONENT = re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$")

try:  # libyaml scans and parses in C: a 256 kB file in ms instead of ~0.3 s
    from yaml._yaml import CParser as _Parser

    class _SafeBase(Composer, _Parser, SafeConstructor, Resolver):
        """CSafeLoader with the composer in Python (ConfigLoader's checks are made while composing)."""

        def __init__(self, stream: str) -> None:
            _Parser.__init__(self, stream)
            Composer.__init__(self)
            SafeConstructor.__init__(self)
            Resolver.__init__(self)

except ImportError:  # PyYAML built without libyaml
    _SafeBase = yaml.SafeLoader  # type: ignore[misc,assignment]


class ConfigLoader(_SafeBase):
    """PyYAML's safe loader, stricter: duplicate keys are errors, an alias inside the list or
    mapping it names (``a: &a [*a]``, ``a: &a {<<: *a}``) is refused, and the document's size is
    bounded *as it is composed*, aliases and merge keys counted at their expanded size
    (``MAX_YAML_DEPTH``, ``MAX_YAML_NODES``, ``MAX_YAML_CHARS``), so nothing is expanded beyond
    the limits; ``1e-5`` is a number."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0  # lists and mappings open around the node being composed
        self._open: set[str] = set()  # anchors of the lists and mappings being composed
        self._measure: dict[int, tuple[int, int, int]] = {}  # id(node) -> (nodes, chars, height), expanded
        self._nodes = 0  # running totals of the document, expanded
        self._chars = 0

    def _refuse(self, problem: str, mark: Any) -> None:
        raise ComposerError(None, None, problem, mark)

    def _add(self, nodes: int, chars: int, mark: Any) -> None:
        self._nodes += nodes
        self._chars += chars
        if self._nodes > MAX_YAML_NODES:
            self._refuse(f"more than {MAX_YAML_NODES} values once aliases are expanded", mark)
        if self._chars > MAX_YAML_CHARS:
            self._refuse(f"more than {MAX_YAML_CHARS} characters of values once aliases are expanded", mark)

    def compose_node(self, parent: Node | None, index: Any) -> Node | None:
        event: Any = self.peek_event()  # an Event with .anchor and .start_mark
        if isinstance(event, AliasEvent):
            if event.anchor in self._open:
                self._refuse(
                    f"alias *{event.anchor} inside the list or mapping &{event.anchor} it names (a recursive alias)",
                    event.start_mark,
                )
            target: Any = super().compose_node(parent, index)  # an undefined alias is refused here
            nodes, chars, height = self._measure[id(target)]
            if self._depth + height > MAX_YAML_DEPTH:
                self._refuse(
                    f"lists and mappings nested deeper than {MAX_YAML_DEPTH} levels once alias "
                    f"*{event.anchor} is expanded",
                    event.start_mark,
                )
            self._add(nodes, chars, event.start_mark)
            return target
        nested = isinstance(event, (SequenceStartEvent, MappingStartEvent))
        if nested:
            self._depth += 1
            if self._depth > MAX_YAML_DEPTH:
                self._refuse(f"lists and mappings nested deeper than {MAX_YAML_DEPTH} levels", event.start_mark)
            if event.anchor is not None:
                self._open.add(event.anchor)
        try:
            node: Any = super().compose_node(parent, index)
        finally:
            if nested:
                self._depth -= 1
                self._open.discard(event.anchor)
        if isinstance(node, ScalarNode):
            self._measure[id(node)] = (1, len(node.value), 0)
            self._add(1, len(node.value), event.start_mark)
        else:
            children = node.value if isinstance(node, SequenceNode) else [n for pair in node.value for n in pair]
            parts = [self._measure[id(c)] for c in children]
            self._measure[id(node)] = (
                1 + sum(p[0] for p in parts),
                sum(p[1] for p in parts),
                1 + max((p[2] for p in parts), default=0),
            )
            self._add(1, 0, event.start_mark)  # its children were counted as they were composed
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


def _bounded_number(construct: Any) -> Any:
    """A number constructor that refuses numbers written with more than MAX_NUMBER_CHARS characters
    (YAML 1.1's base-60 ``1:2:3:...`` costs quadratic time in its length)."""

    def construct_number(loader: ConfigLoader, node: ScalarNode) -> Any:
        if len(node.value) > MAX_NUMBER_CHARS:
            raise ConstructorError(
                None, None, f"a number of {len(node.value)} characters (at most {MAX_NUMBER_CHARS})", node.start_mark
            )
        return construct(loader, node)

    return construct_number


for _tag in ("tag:yaml.org,2002:int", "tag:yaml.org,2002:float"):
    ConfigLoader.add_constructor(_tag, _bounded_number(ConfigLoader.yaml_constructors[_tag]))


def parse_yaml(text: str, where: str) -> Any:
    """YAML text -> Python data with :class:`ConfigLoader`; ValueError naming ``where``."""
    if len(text) > MAX_CONFIG_BYTES:
        raise ValueError(f"{where}: {len(text)} characters, more than the {MAX_CONFIG_BYTES} accepted as YAML")
    try:
        loader = ConfigLoader(text)  # SafeConstructor: plain data only
        try:
            return loader.get_single_data()
        finally:
            loader.dispose()
    except yaml.MarkedYAMLError as exc:  # one line: the problem, where it is and in what
        mark = exc.problem_mark or exc.context_mark
        at = f" (line {mark.line + 1}, column {mark.column + 1})" if mark is not None else ""
        context = f"{exc.context}: " if exc.context and exc.problem else ""
        problem = exc.problem or exc.context
        if "maximum nesting depth" in str(problem):  # libyaml's own limit (1000), met while it looks ahead
            context, problem = "", f"lists and mappings nested deeper than {MAX_YAML_DEPTH} levels"
        raise ValueError(f"{where}: not valid YAML: {context}{problem}{at}") from None
    except yaml.YAMLError as exc:  # e.g. a control character (the reader's error)
        raise ValueError(f"{where}: not valid YAML: {' '.join(str(exc).split())}") from None
    except RecursionError:
        raise ValueError(f"{where}: not valid YAML: nested too deeply") from None
    except (ValueError, OverflowError) as exc:  # e.g. 4300 digits (int() refuses them), 60**500 as a float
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
        with p.open("rb") as f:  # no more than the limit, should the file grow after stat()
            raw = f.read(MAX_CONFIG_BYTES + 1)
        if len(raw) > MAX_CONFIG_BYTES:
            raise ValueError(f"{p}: more than the {MAX_CONFIG_BYTES}-byte limit for a {what}")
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


def require_name(value: Any, name: str) -> str:
    """A name that can be a directory and a study name: non-empty text without spaces or slashes."""
    if not isinstance(value, str) or not value or any(c in value for c in "/\\ "):
        raise ValueError(f"{name}: expected a non-empty name without spaces or slashes, got {_short(value)}")
    return value
