"""Configuration blocks: validation, defaults, error messages and the docs table."""

from __future__ import annotations

import math
from pathlib import Path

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
    with pytest.raises(ValueError, match="expected an integer >= 1"):
        Field("n", 0, "", "", kind="integer", minimum=1)
    with pytest.raises(ValueError, match="declared twice"):
        Block("b", (Field("a", 1.0, "", ""), Field("a", 2.0, "", "")))
    with pytest.raises(ValueError, match="a default must be immutable"):  # validate shares the defaults
        Field("v", [1.0, 2.0], "m", "", kind="vector", length=2)


def test_validated_mappings_do_not_share_state():
    first = BLOCK.validate({"k": 5})
    first["W"] = 0.9
    assert BLOCK.validate({"k": 5})["W"] == 0.2 and BLOCK.defaults()["W"] == 0.2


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
    root = Path(__file__).resolve().parents[2]
    out = subprocess.run(
        [sys.executable, str(root / "tools" / "config_tables.py"), "--check"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr


# --- the kinds beyond one value: vector, block, list, custom; required keys ---

INNER = Block(
    "inner",
    (
        Field("a", None, "m", "a required length", minimum=0.0, required=True),
        Field("b", "x", "", "a mode", kind="choice", choices=("x", "y")),
    ),
)


def _even(value, where):
    if not isinstance(value, int) or value % 2:
        raise ValueError(f"{where}: expected an even integer, got {value!r}")
    return value


OUTER = Block(
    "outer",
    (
        Field("pose", (0.0, 0.0, 0.0), "m, m, rad", "a pose", kind="vector", length=3),
        Field("gap", (1.0, 1.0), "m", "positive pair", kind="vector", length=2, minimum=0.0, exclusive_minimum=True),
        Field("vel", (0.0, 0.0, 0.0), "m/s", "or at rest", kind="vector", length=3, choices=("water",)),
        Field("inner", None, "", "nested", kind="block", block=INNER),
        Field("weights", False, "", "on/off or tuned", kind="block", block=INNER, switch=True),
        Field("items", (), "", "entries", kind="list", block=INNER),
        Field("some", None, "", "at least one", kind="list", block=INNER, min_items=1),
        Field("n", 2, "", "even", kind="custom", check=_even, allowed="even integer"),
        Field("must", None, "s", "a required key", required=True),
    ),
)


def test_vectors_blocks_lists_and_custom_fields_are_checked():
    import array

    out = OUTER.validate(
        {
            "must": 1,
            "pose": [1, 2, 3],
            "vel": "water",
            "inner": {"a": 2},
            "weights": True,
            "items": [{"a": 1, "b": "y"}, {"a": 0}],
            "n": 4,
        }
    )
    assert out["pose"] == (1.0, 2.0, 3.0) and all(isinstance(v, float) for v in out["pose"])
    assert out["gap"] == (1.0, 1.0)  # the default
    assert out["vel"] == "water"
    assert out["inner"] == {"a": 2.0, "b": "x"}  # the nested block's defaults filled in
    assert out["weights"] is True
    assert out["items"] == [{"a": 1.0, "b": "y"}, {"a": 0.0, "b": "x"}]
    assert out["some"] is None and out["n"] == 4 and out["must"] == 1.0
    assert OUTER.validate({"must": 1, "weights": {"a": 3}})["weights"] == {"a": 3.0, "b": "x"}
    # rclpy gives a double-array parameter as array.array
    assert OUTER["pose"].validate(array.array("d", [1.0, 2.0, 3.0]), "pose") == (1.0, 2.0, 3.0)


@pytest.mark.parametrize(
    "cfg, message",
    [
        ({}, "outer.must: required key is missing"),
        ({"pose": [1, 2]}, "outer.pose: expected a list of 3 numbers, got [1, 2]"),
        ({"pose": "origin"}, "outer.pose: expected a list of 3 numbers, got 'origin'"),
        ({"pose": [1, "a", 3]}, "outer.pose[1]: expected a number"),
        ({"gap": [1.0, 0.0]}, "outer.gap[1]: expected a number > 0.0"),
        ({"vel": "air"}, "outer.vel: expected a list of 3 numbers or one of water, got 'air'"),
        ({"inner": {"b": "x"}}, "outer.inner.a: required key is missing"),
        ({"inner": {"a": -1}}, "outer.inner.a: expected a number >= 0.0"),
        ({"inner": {"a": 1, "c": 2}}, "outer.inner.c: unknown key; expected one of a, b"),
        ({"inner": 5}, "outer.inner: expected a mapping with keys among a, b"),
        ({"weights": "on"}, "outer.weights: expected true, false or a mapping with a, b, got 'on'"),
        ({"weights": {"a": "far"}}, "outer.weights.a: expected a number"),
        ({"items": {"a": 1}}, "outer.items: expected a list of entries with a, b"),
        ({"items": [{"a": 1}, {"a": 1, "b": "z"}]}, "outer.items[1].b: expected one of x, y"),
        ({"some": []}, "outer.some: expected a non-empty list"),
        ({"n": 3}, "outer.n: expected an even integer, got 3"),
    ],
)
def test_errors_of_the_structured_kinds_name_the_field(cfg, message):
    cfg = {"must": 1.0, **cfg} if "must" not in cfg and cfg else cfg
    with pytest.raises(ValueError) as info:
        OUTER.validate(cfg)
    assert str(info.value).startswith(message), str(info.value)


def test_required_fields_and_the_table_of_the_structured_kinds():
    assert OUTER.required == ("must",)
    assert "must" not in OUTER.defaults()
    assert OUTER.validate({"pose": [0, 0, 1]}, partial=True) == {"pose": (0.0, 0.0, 1.0)}  # partial: none required
    rows = OUTER.markdown_table("o.").splitlines()
    assert "| `o.must` | s | required | any | a required key |" in rows
    assert "| `o.pose` | m, m, rad | `[0, 0, 0]` | 3 numbers | a pose |" in rows
    assert "| `o.gap` | m | `[1, 1]` | 2 numbers, each > 0 | positive pair |" in rows
    assert "| `o.vel` | m/s | `[0, 0, 0]` | 3 numbers \\| `water` | or at rest |" in rows
    assert "| `o.inner` | - | - | mapping (`inner`) | nested |" in rows
    assert "| `o.weights` | - | `false` | `true` \\| `false` \\| mapping (`inner`) | on/off or tuned |" in rows
    assert "| `o.some` | - | - | non-empty list of `inner` | at least one |" in rows
    assert "| `o.n` | - | `2` | even integer | even |" in rows
    # a "|" in a description would end the table cell
    assert "X_\\|u\\|u" in Block("d", (Field("X", 0.0, "", "X_|u|u"),)).markdown_table()


def test_bad_declarations_of_the_structured_kinds_are_refused():
    with pytest.raises(ValueError, match="a vector needs a length"):
        Field("v", None, "", "", kind="vector")
    with pytest.raises(ValueError, match="a block field needs its block"):
        Field("b", None, "", "", kind="block")
    with pytest.raises(ValueError, match="a list field needs its block"):
        Field("l", None, "", "", kind="list")
    with pytest.raises(ValueError, match="a custom field needs check and allowed"):
        Field("c", None, "", "", kind="custom")
    with pytest.raises(ValueError, match=r"v\[0\]: expected a number >= 0"):
        Field("v", (-1.0,), "", "", kind="vector", length=1, minimum=0.0)


# --- the project's blocks: the loaders use them, the docs show every field ---


def _project_blocks():
    """Every Block of the project's modules (by identity) with where it is declared."""
    import importlib

    modules = (
        "iqv_controller.cl",
        "iqv_controller.factory",
        "iqv_controller.iqv",
        "iqv_controller.node_parameters",
        "iqv_metrics.bag.node_parameters",
        "iqv_metrics.scenario",
        "iqv_trajectory.node_parameters",
        "iqv_trajectory.trajectories",
        "iqv_trajectory.waypoints",
        "iqv_vessel_sim.current",
        "iqv_vessel_sim.model",
        "iqv_vessel_sim.sim.disturbances",
        "iqv_vessel_sim.sim.settings",
        "iqv_vessel_sim.sim.sim_parameters",
        "iqv_vessel_sim.thrusters",
    )
    # the parameters several nodes share are parts of each node's block (and table), not tables of their own
    shared = {id(v) for v in vars(importlib.import_module("iqv_vessel_sim.node_parameters")).values()}
    found = {}
    for name in modules:
        module = importlib.import_module(name)
        for attr, value in vars(module).items():
            if isinstance(value, Block) and id(value) not in shared:
                found[id(value)] = (f"{name}.{attr}", value)
    return found


def _config_tables():
    """tools/config_tables.py as a module (the docs generator)."""
    import importlib.util

    path = Path(__file__).resolve().parents[2] / "tools" / "config_tables.py"
    spec = importlib.util.spec_from_file_location("config_tables", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_block_of_the_project_has_a_table_with_every_field():
    config_tables = _config_tables()
    tabled = {id(block) for block, _ in config_tables.BLOCKS.values()}
    missing = [where for key, (where, _) in _project_blocks().items() if key not in tabled]
    assert not missing, f"blocks without a table in docs/configuration.md: {missing}"
    text = config_tables.DOC.read_text(encoding="utf-8")
    for block, prefix in config_tables.BLOCKS.values():
        for f in block.fields:
            assert f"| `{prefix}{f.name}` | {f.unit or '-'} | {f.default_text} |" in text, (block.name, f.name)


def test_the_docs_check_fails_on_a_stale_table(tmp_path, monkeypatch):
    config_tables = _config_tables()
    stale = config_tables.DOC.read_text(encoding="utf-8").replace("| `current.V_y` | m/s |", "| `current.V_y` | km/h |")
    doc = tmp_path / "configuration.md"
    doc.write_text(stale, encoding="utf-8")
    monkeypatch.setattr(config_tables, "DOC", doc)
    assert config_tables.main(["--check"]) == 1
    assert config_tables.main([]) == 0 and config_tables.main(["--check"]) == 0
    assert "| `current.V_y` | m/s |" in doc.read_text(encoding="utf-8")
    doc.write_text(stale.replace("<!-- block: current -->", "<!-- block: nothing -->"), encoding="utf-8")
    with pytest.raises(SystemExit, match="unknown block 'nothing'"):
        config_tables.main(["--check"])


def test_dataclass_defaults_are_the_blocks_defaults():
    import dataclasses

    from iqv_trajectory.trajectories import CIRCLE, CYCLOID, FIGURE_EIGHT, LINEAR, Circle, Cycloid, FigureEight, Linear
    from iqv_vessel_sim.thrusters import ALLOCATOR_WEIGHTS, AllocatorWeights

    for block, cls in ((LINEAR, Linear), (CYCLOID, Cycloid), (CIRCLE, Circle), (FIGURE_EIGHT, FigureEight)):
        defaults = block.defaults()
        defaults.pop("type", None)
        assert dataclasses.asdict(cls()) == defaults, block.name
    assert dataclasses.asdict(AllocatorWeights()) == ALLOCATOR_WEIGHTS.defaults()


def _scenario_with(edit):
    """kambara_cycloid_var with one edit (a function of the mapping) through the scenario loader."""
    import copy

    from iqv_metrics.scenario import load_scenario_dict, scenario_from_dict

    data, base = load_scenario_dict("kambara_cycloid_var.yaml")
    data = copy.deepcopy(data)
    edit(data)
    return scenario_from_dict(data, base, "scenario")


def _set(path, value):
    def edit(data):
        node = data
        *parents, last = path.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[last] = value

    return edit


@pytest.mark.parametrize(
    "path, value, message",
    [
        ("colour", "red", "scenario.colour: unknown key; expected one of"),
        ("duration", "long", "scenario.duration: expected a number, got 'long'"),
        ("duration", -1.0, "scenario.duration: expected a number > 0.0"),
        ("coupling", "loose", "scenario.coupling: expected one of sampled, continuous"),
        ("start_pose", [0.0, 1.0], "scenario.start_pose: expected a list of 3 numbers"),
        ("start_velocity", [0.0, "fast", 0.0], "scenario.start_velocity[1]: expected a number"),
        ("start_velocity", "air", "scenario.start_velocity: expected a list of 3 numbers or one of water"),
        ("plant_thrusters", "yes", "scenario.plant_thrusters: expected true, false or a mapping"),
        ("plant_thrusters", {"yaw_weight": 0.0}, "scenario.plant_thrusters.yaw_weight: expected a number >= 1e-06"),
        ("controller", None, "scenario.controller: expected a mapping with type, W and gains"),
        ("vessel", 3, "scenario.vessel: expected a mapping with file"),
        ("vessel.colour", 1, "scenario.vessel.colour: unknown key; expected one of damping_model, file"),
        ("vessel.damping_model", "none", "scenario.vessel.damping_model: expected one of full, linear"),
        ("vessel.overrides", [1], "scenario.vessel.overrides: expected a mapping of parameter: value"),
        ("vessel.plant_scale", {"m99": 1.0}, "scenario.vessel.plant_scale.m99: unknown vessel parameter"),
        ("trajectory.radius", -3.0, "scenario.trajectory.radius: expected a number >= 0.0"),
        ("trajectory.center", [0.0], "scenario.trajectory.center: expected a list of 2 numbers"),
        ("trajectory.phase", 0.0, "scenario.trajectory.phase: unknown key; expected one of center, omega"),
        ("disturbance.f_u.bias", "big", "scenario.disturbance.f_u.bias: expected a number"),
        ("disturbance.f_u.terms", {}, "scenario.disturbance.f_u.terms: expected a list"),
        ("disturbance.f_w", {}, "scenario.disturbance.f_w: unknown key; expected one of f_r, f_u, f_v, type"),
        ("disturbance.type", "gusts", "scenario.disturbance.type: expected one of none, constant, sinusoids"),
        ("current.V_x", "east", "scenario.current.V_x: expected a number"),
        ("current.V_z", 0.1, "scenario.current.V_z: unknown key; expected one of V_x, V_y"),
    ],
)
def test_scenario_blocks_name_the_field(path, value, message):
    with pytest.raises(ValueError) as info:
        _scenario_with(_set(path, value))
    assert str(info.value).startswith(message), str(info.value)


def test_sinusoid_terms_and_a_constant_disturbance_name_the_field():
    def bad_term(data):
        data["disturbance"]["f_r"]["terms"][1]["omega"] = -0.4

    with pytest.raises(ValueError, match=r"^scenario\.disturbance\.f_r\.terms\[1\]\.omega: expected a number >= 0"):
        _scenario_with(bad_term)

    def constant(data):
        data["disturbance"] = {"type": "constant", "f_u": 1.0, "f_v": {"bias": 1.0}}

    with pytest.raises(ValueError, match=r"^scenario\.disturbance\.f_v: expected a number"):
        _scenario_with(constant)

    def none_with_axes(data):
        data["disturbance"] = {"type": "none", "f_u": 1.0}

    with pytest.raises(ValueError, match=r"^scenario\.disturbance\.f_u: unknown key; expected one of type"):
        _scenario_with(none_with_axes)
    # an override is checked as the vessel file's field; the message names the file
    with pytest.raises(ValueError, match=r"/kambara\.yaml overrides\.m11: expected a number > 0\.0"):
        _scenario_with(_set("vessel.overrides", {"m11": -1.0}))


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda v: v.pop("m33"), r"\.m33: required key is missing"),
        (lambda v: v.update(m11="heavy"), r"\.m11: expected a number, got 'heavy'"),
        (lambda v: v.update(X_u=-1.0), r"\.X_u: expected a number >= 0.0"),
        (lambda v: v.update(draft=1.0), r"\.draft: unknown key; expected one of"),
        (lambda v: v["limits"].update(tau_u_max=0.0), r"\.limits\.tau_u_max: expected a number > 0.0"),
        (lambda v: v["limits"].pop("v_max"), r"\.limits\.v_max: required key is missing"),
        (lambda v: v.update(limits=[1, 2]), r"\.limits: expected a mapping"),
        (lambda v: v.update(name=""), r"\.name: expected a non-empty string"),
        (lambda v: v.update(thrusters=[]), r"\.thrusters: expected a non-empty list"),
        (
            lambda v: v.update(thrusters=[{"name": "a", "x": 0, "y": 1, "angle": 0}]),
            r"\.thrusters\[0\]\.max_forward: required key is missing",
        ),
        (
            lambda v: v.update(
                thrusters=[{"name": "a", "x": 0, "y": 1, "axis": "heave", "max_forward": 1, "max_reverse": 1}]
            ),
            r"\.thrusters\[0\]\.axis: expected one of surge, sway",
        ),
        (
            lambda v: v.update(
                thrusters=[{"name": "a", "x": 0, "y": 1, "angle": 9.0, "max_forward": 1, "max_reverse": 1}]
            ),
            r"\.thrusters\[0\]\.angle: expected a number <= 6.28",
        ),
        (
            lambda v: v.update(thrusters=[{"name": "a", "x": 0, "y": 1, "max_forward": 1, "max_reverse": 1}]),
            r"\.thrusters\[0\]\.angle: give exactly one of angle",
        ),
        (
            lambda v: v.update(
                thrusters=[{"name": "a b", "x": 0, "y": 1, "angle": 0, "max_forward": 1, "max_reverse": 1}]
            ),
            r"\.thrusters\[0\]\.name: expected a letter then letters",
        ),
    ],
)
def test_vessel_file_errors_name_the_field(edit, message):
    from iqv_vessel_sim.model import vessel_from_dict
    from iqv_vessel_sim.validation import load_yaml_mapping

    root = Path(__file__).resolve().parents[2]
    data = load_yaml_mapping(root / "config" / "vessels" / "kambara.yaml")
    edit(data)
    with pytest.raises(ValueError, match=r"^kambara" + message):
        vessel_from_dict(data, "kambara")


def test_trajectory_types_and_waypoints_name_the_field():
    from iqv_trajectory.trajectories import trajectory_from_config

    with pytest.raises(
        ValueError, match=r"^trajectory\.type: required key is missing|^trajectory\.type: expected one of"
    ):
        trajectory_from_config({"radius": 1.0})
    with pytest.raises(ValueError, match=r"^trajectory\.velocity\[0\]: expected a number"):
        trajectory_from_config({"type": "linear", "velocity": ["fast", 0.0]})
    with pytest.raises(ValueError, match=r"^trajectory\.amplitude_y: expected a number > 0.0"):
        trajectory_from_config({"type": "figure_eight", "amplitude_y": 0.0})
    with pytest.raises(ValueError, match=r"^trajectory\.points\[1\]: expected a list of 3 numbers"):
        trajectory_from_config({"type": "waypoints", "points": [[0, 0, 0], [1, 1]]})
    circle = trajectory_from_config({"type": "circle", "radius": 2, "center": [1, 2]})
    assert circle.center == (1.0, 2.0) and isinstance(circle.radius, float)
