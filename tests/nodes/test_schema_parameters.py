"""Node parameters that are a configuration field take that field's description, range and check."""

from __future__ import annotations

import pytest
import rclpy
from rclpy.parameter import Parameter

from iqv_controller.thrust_allocator_node import ThrustAllocatorNode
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
        values = {n: node.get_parameter(n).value for n in node._parameters}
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
