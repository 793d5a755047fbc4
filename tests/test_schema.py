"""Configuration blocks: validation, defaults, error messages and the docs table."""

from __future__ import annotations

import math

import pytest

from iqv_vessel_sim.schema import Block, Field

BLOCK = Block(
    "demo",
    (
        Field("k", 2.0, "1/s", "a positive gain", minimum=0.0, exclusive_minimum=True),
        Field("W", 0.2, "", "model error", minimum=0.0, maximum=0.95),
        Field("n", 3, "", "a count", kind="integer", minimum=1),
        Field("mode", "a", "", "a mode", kind="choice", choices=("a", "b")),
        Field("on", False, "", "a switch", kind="bool"),
    ),
)


def test_defaults_filled_and_values_checked():
    assert BLOCK.validate({"k": 5}) == {"k": 5.0, "W": 0.2, "n": 3, "mode": "a", "on": False}
    assert isinstance(BLOCK.validate({"k": 5})["k"], float)
    assert BLOCK.validate(None) == BLOCK.defaults()
    assert BLOCK.validate({"mode": "b"}, partial=True) == {"mode": "b"}


@pytest.mark.parametrize(
    "cfg, message",
    [
        ({"k": 0}, "demo.k: expected a number > 0.0"),
        ({"k": "fast"}, "demo.k: expected a number"),
        ({"k": math.inf}, "demo.k: expected a finite number"),
        ({"W": 1.0}, "demo.W: expected a number <= 0.95"),
        ({"n": 2.5}, "demo.n: expected an integer"),
        ({"n": True}, "demo.n: expected an integer"),
        ({"mode": "c"}, "demo.mode: expected one of a, b"),
        ({"on": 1}, "demo.on: expected true or false"),
        ({"kk": 1}, "demo.kk: unknown key; expected one of"),
        ([1, 2], "demo: expected a mapping"),
    ],
)
def test_errors_name_the_field(cfg, message):
    with pytest.raises(ValueError) as info:
        BLOCK.validate(cfg)
    assert str(info.value).startswith(message)


def test_where_prefix_is_used():
    with pytest.raises(ValueError, match=r"^scenario\.controller\.gains\.k: "):
        BLOCK.validate({"k": -1}, "scenario.controller.gains")


def test_bad_declarations_are_refused():
    with pytest.raises(ValueError, match="default 'z' is not among its choices"):
        Field("m", "z", "", "", kind="choice", choices=("a",))
    with pytest.raises(ValueError, match="expected a number >= 1"):
        Field("n", 0, "", "", kind="integer", minimum=1)
    with pytest.raises(ValueError, match="declared twice"):
        Block("b", (Field("a", 1.0, "", ""), Field("a", 2.0, "", "")))


def test_markdown_table_has_one_row_per_field():
    table = BLOCK.markdown_table("controller.")
    lines = table.splitlines()
    assert len(lines) == 2 + len(BLOCK.fields)
    assert "| `controller.k` | 1/s | `2.0` | > 0 | a positive gain |" in lines
    assert "| `controller.W` | - | `0.2` | >= 0, <= 0.95 | model error |" in lines
    assert "| `controller.mode` | - | `a` | `a` \\| `b` | a mode |" in lines


def test_the_controller_blocks_are_what_the_loaders_and_docs_use():
    """The gains dataclasses take their defaults from the blocks, and docs/configuration.md is current."""
    import dataclasses
    import subprocess
    import sys
    from pathlib import Path

    from iqv_controller.cl import CL_GAINS, ClGains
    from iqv_controller.iqv import IQV_GAINS, IqvGains

    for block, cls in ((IQV_GAINS, IqvGains), (CL_GAINS, ClGains)):
        assert dataclasses.asdict(cls()) == block.defaults()
    root = Path(__file__).resolve().parents[1]
    out = subprocess.run(
        [sys.executable, str(root / "tools" / "config_tables.py"), "--check"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
