"""The node-set description that iqv-experiment and the launch files share (iqv_metrics.nodeset.description,
iqv_metrics.nodeset.launching): which nodes, in which order, with which parameters; bad launch arguments
refused by name. Pure: no DDS (the launch files themselves run in tests/nodes/test_launch_tools.py)."""

from __future__ import annotations

from pathlib import Path

import pytest

from iqv_metrics.nodeset import description
from iqv_metrics.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]


def test_start_order_of_each_mode_leaves_out_nodes_without_parameters() -> None:
    full: dict[str, dict[str, object]] = dict.fromkeys(
        ("recorder", "sim", "trajectory", "controller", "allocator", "replay"), {}
    )
    assert description.start_order("sim", full) == ("recorder", "sim", "trajectory", "controller")
    assert description.start_order("driver", full) == ("recorder", "allocator", "controller", "trajectory")
    assert description.start_order("replay", full) == ("replay",)
    assert description.start_order("sim", {"sim": {}, "trajectory": {}, "controller": {}}) == (
        "sim",
        "trajectory",
        "controller",
    )
    with pytest.raises(ValueError, match="node set mode: expected one of sim, driver, replay, got 'nosim'"):
        description.start_order("nosim", full)


def test_subscriber_counts_follow_the_observers_and_the_recorder() -> None:
    sc = load_scenario("kambara_cycloid_var.yaml")
    counts = {}
    for observers in (0, 1):
        for record in (False, True):
            p = description.nodeset_parameters(sc, observers=observers, record=record)
            counts[observers, record] = (p["sim"]["wait_for_subscribers"], p["controller"]["wait_for_subscribers"])
    # odom: the controller + the observers + recorder_node; internals: the observers + recorder_node
    assert counts == {(0, False): (1, 0), (0, True): (2, 1), (1, False): (2, 1), (1, True): (3, 2)}


def test_driver_mode_has_no_simulator_and_the_wall_clock() -> None:
    sc = load_scenario("catamaran_circle.yaml")
    p = description.nodeset_parameters(sc, mode="driver", observers=0, record=False)
    assert set(p) == {"trajectory", "controller", "allocator"}  # the catamaran has thrusters
    assert not p["controller"]["use_sim_time"] and not p["trajectory"]["use_sim_time"]
    assert p["allocator"]["vessel_file"].endswith("catamaran_usv.yaml")
    with pytest.raises(ValueError, match="expected sim or driver for a scenario, got 'replay'"):
        description.nodeset_parameters(sc, mode="replay")


def test_replay_needs_a_recording() -> None:
    assert description.replay_parameters("run.mcap", 2)["rate"] == 2.0
    with pytest.raises(ValueError, match="recording: expected the path of an MCAP recording"):
        description.replay_parameters("")


@pytest.fixture
def launching():
    return pytest.importorskip("iqv_metrics.nodeset.launching", reason="launch is not installed (see docs/launch.md)")


def _defaults(launching, mode: str, **values: str) -> dict[str, str]:
    out = {name: default for name, default, _ in launching._arguments(mode)}
    out.update(values)
    return out


def test_launch_node_set_is_the_experiments_with_no_observer(launching, tmp_path: Path) -> None:
    from iqv_metrics.nodeset.experiment import Experiment

    sc = load_scenario("kambara_cycloid_var.yaml")
    exp = Experiment(sc, None, tmp_path, record=True)
    recording = tmp_path / "run.mcap"
    values = _defaults(launching, "sim", record="true", recording=str(recording))
    launched = {k: p for k, p, _ in launching.node_set("sim", values)}
    assert list(launched) == ["recorder", "sim", "trajectory", "controller"]
    assert {k: v for k, v in launched["recorder"].items() if k != "manifest_file"} == {
        k: v for k, v in exp.params["recorder"].items() if k != "manifest_file"
    }  # no use_sim_time or other setting of the launch's own
    assert Path(launched["recorder"]["manifest_file"]) == tmp_path / "run.manifest.json"
    assert (tmp_path / "run.manifest.json").is_file()
    for key in ("sim", "trajectory", "controller"):
        differ = {
            n for n in exp.params[key].keys() | launched[key].keys() if exp.params[key].get(n) != launched[key].get(n)
        }
        # a recorded experiment reads its series from recorder_node's file: the launch's node set but the
        # viewers' reference path
        assert differ <= {"publish_path"}, (key, differ)
    # without recorder_node the experiment's process is one more subscriber of odom and the internals
    bare = Experiment(sc, None, tmp_path, record=False)
    unrecorded = {k: p for k, p, _ in launching.node_set("sim", _defaults(launching, "sim", record="false"))}
    for key in ("sim", "controller"):
        assert bare.params[key]["wait_for_subscribers"] == unrecorded[key]["wait_for_subscribers"] + 1, key


def test_launch_arguments_reach_every_node(launching) -> None:
    values = _defaults(
        launching,
        "sim",
        vessel="sirene.yaml",
        frames="ned",
        world_frame="map_ned",
        use_sim_time="false",
        duration="0",
        set="controller.W=0.1",
        controller_params_file="sirene_controller.yaml",
    )
    nodes = {k: (p, files) for k, p, files in launching.node_set("sim", values)}
    for key in ("sim", "controller"):
        assert nodes[key][0]["vessel_file"].endswith("sirene.yaml")
    for key in ("sim", "trajectory", "controller"):
        assert nodes[key][0]["frame_convention"] == "ned"
        assert nodes[key][0]["world_frame_id"] == "map_ned"
    assert nodes["sim"][0]["duration"] == 0.0  # until stopped
    assert not nodes["controller"][0]["use_sim_time"] and not nodes["trajectory"][0]["use_sim_time"]
    assert "use_sim_time" not in nodes["sim"][0]  # the clock itself
    assert nodes["controller"][0]["W"] == 0.1
    assert nodes["controller"][1] == [str(ROOT / "config" / "nodes" / "sirene_controller.yaml")]
    assert nodes["trajectory"][1] == []


@pytest.mark.parametrize(
    ("argument", "value", "message"),
    [
        ("record", "maybe", "launch argument record: expected true or false, got 'maybe'"),
        ("duration", "-1", "launch argument duration: expected seconds >= 0"),
        ("real_time_factor", "fast", "launch argument real_time_factor: expected a number, got 'fast'"),
        ("scenario", "no_such.yaml", "no_such.yaml: scenarios file not found"),
        ("controller_params_file", "nope.yaml", "nope.yaml: nodes file not found"),
    ],
)
def test_bad_launch_arguments_are_refused_by_name(launching, argument: str, value: str, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        launching.node_set("sim", _defaults(launching, "sim", **{argument: value}))


def test_every_launch_file_names_its_mode() -> None:
    launch_dir = ROOT / "src" / "iqv_metrics" / "launch"
    modes = {p.name: p.read_text() for p in launch_dir.glob("*.launch.py")}
    assert set(modes) == {"sim.launch.py", "real_vessel.launch.py", "replay.launch.py"}
    assert 'generate_nodeset_launch_description("sim")' in modes["sim.launch.py"]
    assert 'generate_nodeset_launch_description("driver")' in modes["real_vessel.launch.py"]
    assert 'generate_nodeset_launch_description("replay")' in modes["replay.launch.py"]


def test_node_parameters_are_checked_against_the_nodes_blocks() -> None:
    """What the node set writes is what the nodes declare: every scenario's parameter names are its node's
    block's, and a name no node declares is an error naming it, before any process starts (the node
    would exit with code 1 later)."""
    for path in sorted((ROOT / "config" / "scenarios").glob("*.yaml")):
        sc = load_scenario(path)
        for mode in ("sim", "driver"):
            description.nodeset_parameters(sc, mode=mode, recorder={"output": "x.mcap"})
    sc = load_scenario("kambara_cycloid_var.yaml", ["vessel.plant_scale={m11: 1.2}"])
    assert description.nodeset_parameters(sc)["sim"]["plant_scale.m11"] == 1.2
    with pytest.raises(ValueError, match=r"^sim parameters\.comand_timeout: not a parameter of vessel_sim_node"):
        description.nodeset_parameters(sc, overrides={"sim": {"comand_timeout": 2.0}})
    with pytest.raises(ValueError, match=r"^controller parameters\.gains\.k_vx: not a parameter of controller_node"):
        description.nodeset_parameters(sc, overrides={"controller": {"gains.k_vx": 1.0}})  # a CL gain on IQV
    with pytest.raises(ValueError, match=r"^recorder parameters\.outptu: not a parameter of recorder_node"):
        description.nodeset_parameters(sc, recorder={"outptu": "x.mcap"})


def _flat(params: dict, prefix: str = "") -> dict:
    """A ros__parameters mapping with nested namespaces as dotted names (gains: {k_x: 1} -> gains.k_x)."""
    out = {}
    for key, value in params.items():
        if isinstance(value, dict):
            out.update(_flat(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def test_the_shipped_parameter_files_are_the_nodes_parameters() -> None:
    """config/nodes and config/real_vessel: every file's parameters are its node's block's fields with
    values the fields accept (a renamed or retyped parameter would make the example file fail)."""
    import yaml

    from iqv_controller.factory import gains_block

    owners = {
        "vessel_sim": "sim",
        "trajectory": "trajectory",
        "iqv_controller": "controller",
        "thrust_allocator": "allocator",
    }
    files = sorted((ROOT / "config" / "nodes").glob("*.yaml")) + sorted(
        (ROOT / "config" / "real_vessel").glob("*.yaml")
    )
    assert len(files) >= 8
    for path in files:
        ((node, doc),) = yaml.safe_load(path.read_text(encoding="utf-8")).items()
        params = _flat(doc["ros__parameters"])
        description.check_node_parameters({owners[node]: params})  # the names
        block = description.NODE_BLOCKS[owners[node]]
        for name, value in params.items():  # and the values, as the node's fields check them
            if name.startswith("gains."):
                gains_block(params.get("controller_type", "iqv"))[name[len("gains.") :]].validate(value, name)
            elif name != "use_sim_time":
                block[name].validate(value, name)
