"""Node parameters that are a configuration field take that field's description, range and check."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
import rclpy
from rclpy.parameter import Parameter

from iqv_controller.controller_node import ControllerNode
from iqv_controller.manoeuvre_node import ManoeuvreNode
from iqv_controller.thrust_allocator_node import ThrustAllocatorNode
from iqv_metrics.bag.recorder_node import RecorderNode
from iqv_metrics.bag.replay_node import ReplayNode
from iqv_trajectory.trajectory_node import TrajectoryNode
from iqv_vessel_sim.model import VESSEL
from iqv_vessel_sim.sim.settings import SIMULATION
from iqv_vessel_sim.sim.sim_node import VesselSimNode
from iqv_vessel_sim.thrusters import ALLOCATOR_WEIGHTS

from node_harness import fresh_domain


def _build(cls, overrides: dict):
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=fresh_domain())
    try:
        params = [Parameter(k, value=v) for k, v in overrides.items()]
        node = cls(context=context, parameter_overrides=params)
        descriptors = {n: node.describe_parameters([n])[0] for n in node._parameters}
        values = {n: p.value for n, p in node._parameters.items()}
        if hasattr(node, "writer"):  # recorder_node: close its file
            node.finish("test")
        node.destroy_node()
        return descriptors, values
    finally:
        context.try_shutdown()


def test_the_simulator_declares_its_config_fields_from_the_blocks():
    desc, values = _build(VesselSimNode, {"start_pose": [1.0, 2.0, 0.5], "thruster_yaw_weight": 3.0})
    assert list(values["start_pose"]) == [1.0, 2.0, 0.5]
    assert list(values["start_velocity"]) == list(SIMULATION["start_velocity"].default)
    assert desc["start_pose"].description.startswith(SIMULATION["start_pose"].description)
    assert "[m, m, rad]" in desc["start_pose"].description
    yaw = desc["thruster_yaw_weight"]
    assert yaw.description.startswith(ALLOCATOR_WEIGHTS["yaw_weight"].description)
    assert yaw.floating_point_range[0].from_value == ALLOCATOR_WEIGHTS["yaw_weight"].minimum
    assert yaw.floating_point_range[0].to_value == ALLOCATOR_WEIGHTS["yaw_weight"].maximum
    assert values["thruster_yaw_weight"] == 3.0
    assert desc["vessel_file"].description.startswith(VESSEL["file"].description)
    assert "One of: full, linear." in desc["damping_model"].description


@pytest.mark.parametrize(
    "cls, overrides, message",
    [
        (VesselSimNode, {"start_pose": [1.0, 2.0]}, "parameter 'start_pose': expected a list of 3 numbers"),
        (VesselSimNode, {"damping_model": "cubic"}, "parameter 'damping_model': expected one of full, linear"),
        (VesselSimNode, {"vessel_file": " "}, "parameter 'vessel_file': expected a vessel file name"),
        (VesselSimNode, {"plant_scale.m11": 0.0}, "parameter 'plant_scale.m11': expected a number > 0"),
        (VesselSimNode, {"plant_scale.m23": 1e6}, "parameter 'plant_scale.m23': M must be positive definite"),
        (VesselSimNode, {"vessel_overrides": "{m11: -5.0}"}, "parameter 'vessel_overrides': vessel_overrides.m11"),
        (
            ThrustAllocatorNode,
            {"vessel_file": "catamaran_usv.yaml", "yaw_weight": 0.0},
            "parameter 'yaw_weight': ",
        ),
    ],
)
def test_a_bad_field_parameter_is_refused_naming_it(cls, overrides, message):
    with pytest.raises(ValueError) as info:
        _build(cls, overrides)
    assert str(info.value).startswith(message), str(info.value)


@pytest.mark.parametrize(
    "cls, node_name, overrides, field",
    [
        (VesselSimNode, "vessel_sim", {"damping_model": "cubic"}, "damping_model"),
        (
            ThrustAllocatorNode,
            "thrust_allocator",
            {"vessel_file": "catamaran_usv.yaml", "yaw_weight": 0.0},
            "yaw_weight",
        ),
        (TrajectoryNode, "trajectory", {"publish_every": 1000}, "publish_every"),
        (ControllerNode, "iqv_controller", {"controller_type": "pid"}, "controller_type"),
        (ManoeuvreNode, "manoeuvre", {"plan": "[1, 2"}, "plan"),
        (RecorderNode, "recorder", {"compression": "zip"}, "compression"),
        (ReplayNode, "replay", {}, "recording"),
    ],
)
def test_a_node_that_refuses_its_parameters_leaves_nothing_on_the_domain(cls, node_name, overrides, field):
    """Its parameter services are up before the refusal. Left there (the half-built node lives on in the
    refusal's traceback, here pytest's), a node that no executor spins takes the set_parameters requests
    meant for the node of its name started next on the domain, and never answers them."""
    from node_harness import Probe, wait_for

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=fresh_domain())
    probe = None
    # A name of its own: another test's node of the class's name, still on this run's domain, is not this one.
    node_name = f"refused_{node_name}_{os.getpid()}"
    try:
        with pytest.raises(ValueError) as info:
            cls(
                context=context,
                cli_args=["--ros-args", "-r", f"__node:={node_name}"],
                parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()],
            )
        # A node of the same participant, made after the refusal: the graph news that brings it to the
        # probe lists every node of the participant, the refused one too if it is still there.
        control = rclpy.create_node("schema_control", context=context)
        probe = Probe(fresh_domain())
        names = probe.node.get_node_names
        wait_for(lambda: "schema_control" in names(), 30.0, "the control")
        assert node_name not in names(), names()
        assert probe.node.count_services(f"/{node_name}/set_parameters") == 0
        control.destroy_node()
    finally:
        if probe is not None:
            probe.close()
        context.try_shutdown()
    assert field in str(info.value), str(info.value)


# ---------------------------------------------------------------------------
# Every declared parameter has one home: its node's block, and a row in docs/configuration.md
# ---------------------------------------------------------------------------
#: rclpy's own parameters (every node has them)
RCLPY_PARAMETERS = {"use_sim_time", "start_type_description_service"}
DOC = Path(__file__).resolve().parents[2] / "docs" / "configuration.md"


def _node_cases():
    from iqv_controller.controller_node import ControllerNode
    from iqv_controller.manoeuvre_node import ManoeuvreNode
    from iqv_controller.node_parameters import ALLOCATOR_NODE, CONTROLLER_NODE, MANOEUVRE_NODE
    from iqv_metrics.bag.node_parameters import RECORDER_NODE
    from iqv_metrics.bag.recorder_node import RecorderNode
    from iqv_trajectory.node_parameters import TRAJECTORY_NODE
    from iqv_trajectory.trajectory_node import TrajectoryNode
    from iqv_vessel_sim.sim.sim_parameters import SIM_NODE

    return [
        (VesselSimNode, {}, SIM_NODE),
        (TrajectoryNode, {}, TRAJECTORY_NODE),
        (ControllerNode, {"autostart": False}, CONTROLLER_NODE),
        (ControllerNode, {"autostart": False, "controller_type": "cl"}, CONTROLLER_NODE),
        (ThrustAllocatorNode, {"vessel_file": "catamaran_usv.yaml"}, ALLOCATOR_NODE),
        (ManoeuvreNode, {}, MANOEUVRE_NODE),
        (RecorderNode, {"output": "OUT"}, RECORDER_NODE),
    ]


@pytest.mark.parametrize("case", range(7))
def test_every_declared_parameter_is_a_field_of_its_node_block_and_documented(case, tmp_path):
    """The parameters a node really declares (rclpy's list, descriptors as ros2 param describe shows them)
    are exactly its block's fields (gains.*: the controller type's gains block), each with the field's
    read-only flag and description, and each has a row in docs/configuration.md."""
    from iqv_controller.factory import gains_block
    from iqv_controller.node_parameters import GAINS_PREFIX

    cls, overrides, block = _node_cases()[case]
    overrides = {k: str(tmp_path / "run.mcap") if v == "OUT" else v for k, v in overrides.items()}
    desc, values = _build(cls, overrides)
    declared = set(desc) - RCLPY_PARAMETERS
    docs = DOC.read_text(encoding="utf-8")
    gains = {n for n in declared if n.startswith(GAINS_PREFIX)}
    if gains:
        gblock = gains_block(values["controller_type"])
        assert gains == {GAINS_PREFIX + n for n in gblock.names}
        for name in gains:
            assert f"| `controller.gains.{name[len(GAINS_PREFIX) :]}` |" in docs, name
    assert declared - gains == set(block.names), (sorted(declared - gains - set(block.names)), block.name)
    for name in declared - gains:
        field = block[name]
        assert desc[name].read_only == (not field.runtime), name
        assert desc[name].description.startswith(field.description), name
        assert f"| `{name}` | {field.unit or '-'} | {field.default_text} |" in docs, (block.name, name)


def test_the_simulator_scales_its_plant_by_the_plant_scale_factors():
    """plant_scale.<key> multiplies the plant's parameter after the overrides (the vessel file by hand)."""
    from iqv_vessel_sim.config_paths import config_dir
    from iqv_vessel_sim.model import load_vessel

    file = load_vessel(config_dir() / "vessels" / "kambara.yaml")
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=fresh_domain())
    try:
        overrides = {"vessel_overrides": "{m11: 200.0}", "plant_scale.m11": 1.5, "plant_scale.N_r": 0.8}
        node = VesselSimNode(context=context, parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])
        try:
            assert node.vessel.m11 == 200.0 * 1.5 and node.vessel.N_r == file.N_r * 0.8
            assert node.vessel.m22 == file.m22 and node.plant.params == node.vessel
        finally:
            node.destroy_node()
    finally:
        context.try_shutdown()
