"""The node sets, described once: which nodes each mode starts, in which order, with which parameters.

``iqv-experiment`` (nodeset/experiment.py, nodeset/driver.py) and the launch
files (``src/iqv_metrics/launch/*.launch.py``) both start what this module
returns, so a node, an order or a default lives in one place:

    mode     nodes (start order)                        clock
    sim      recorder?, sim, trajectory, controller     /clock of the simulator (lockstep or real time)
    driver   recorder?, allocator?, controller, trajectory   the wall clock; a real vessel's driver publishes odom
    replay   replay (recorder_node's recording back onto the topics)

``observers`` counts the subscribers that are not nodes of the set: the
in-process recorder of ``iqv-experiment`` without recorder_node (1) subscribes
odom, controller/internals and, where it differs from the command,
wrench_applied; a recorded run reads its series from recorder_node's file and a
launch file has none (0). The simulator and the controller hold their start
until every subscriber that will listen has matched (``wait_for_subscribers``),
so the counts must be right or the run never starts.

Pure: no rclpy, so a launch file imports it before any node exists.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from iqv_controller.node_parameters import ALLOCATOR_NODE, CONTROLLER_NODE, GAINS_PREFIX
from iqv_metrics.bag.node_parameters import RECORDER_NODE, REPLAY_NODE
from iqv_metrics.nodeset.parameters import driver_node_parameters, node_parameters, records_applied
from iqv_metrics.nodeset.processes import NODES
from iqv_metrics.scenario import Scenario
from iqv_trajectory.node_parameters import TRAJECTORY_NODE
from iqv_vessel_sim.schema import Block
from iqv_vessel_sim.sim.sim_parameters import SIM_NODE

MODES = ("sim", "driver", "replay")
#: node key -> the block of the node's parameters (what the node declares)
NODE_BLOCKS: dict[str, Block] = {
    "sim": SIM_NODE,
    "trajectory": TRAJECTORY_NODE,
    "controller": CONTROLLER_NODE,
    "allocator": ALLOCATOR_NODE,
    "recorder": RECORDER_NODE,
    "replay": REPLAY_NODE,
}
#: rclpy's own parameters, which every node has
RCLPY_PARAMETERS = ("use_sim_time",)


def check_node_parameters(params: Mapping[str, Mapping[str, Any]]) -> None:
    """Each node's parameter names checked against its block, so that a name the node does not declare is
    refused here, naming it, before any process starts (the values are the nodes' own to check:
    ``Experiment.validate`` builds each node on its parameter file). The controller's gains.* are the
    fields of its gains block."""
    from iqv_controller.factory import gains_block

    for key, values in params.items():
        block = NODE_BLOCKS.get(key)
        if block is None:
            continue
        gains = gains_block(str(values.get("controller_type", "iqv"))) if key == "controller" else None
        for name in values:
            if name in block or name in RCLPY_PARAMETERS:
                continue
            if gains is not None and name.startswith(GAINS_PREFIX) and name[len(GAINS_PREFIX) :] in gains:
                continue
            raise ValueError(
                f"{key} parameters.{name}: not a parameter of {block.name} (its parameters: docs/configuration.md, "
                "Node parameters)"
            )


def start_order(mode: str, params: Mapping[str, Any]) -> tuple[str, ...]:
    """Node keys in start order for ``mode``; nodes without parameters (recorder off, no allocator) left out."""
    order = {
        "sim": ("recorder", "sim", "trajectory", "controller"),
        "driver": ("recorder", "allocator", "controller", "trajectory"),
        "replay": ("replay",),
    }
    if mode not in order:
        raise ValueError(f"node set mode: expected one of {', '.join(MODES)}, got {mode!r}")
    return tuple(k for k in order[mode] if k in params)


def nodeset_parameters(
    scenario: Scenario,
    base_dir: Path | None = None,
    *,
    mode: str = "sim",
    pacing: str = "lockstep",
    real_time_factor: float = 1.0,
    convention: str = "enu",
    command_timeout: float = 1.0,
    record: bool = True,
    recorder: Mapping[str, Any] | None = None,
    observers: int = 1,
    overrides: Mapping[str, Mapping[str, Any]] | None = None,
) -> dict[str, dict[str, Any]]:
    """{node key: ros__parameters} of the node set for a scenario.

    ``recorder``: recorder_node's parameters (output, overwrite, manifest_file); the
    key ``recorder`` is present whenever they are given, and recorder_node is
    counted among the subscribers only when ``record``. ``overrides`` update single
    nodes' parameters last (a KeyError for a node the mode does not have).
    """
    if mode not in ("sim", "driver"):
        raise ValueError(f"node set mode: expected sim or driver for a scenario, got {mode!r}")
    params = node_parameters(scenario, base_dir, pacing, real_time_factor, convention, command_timeout)
    if recorder is not None:
        params["recorder"] = dict(recorder)
    # odom: the controller, the observers and recorder_node (which with a sensor model subscribes odom_true
    # too: the simulator counts both topics); the internals: the observers and recorder_node
    recorder_odom = 1 + int(bool(params["sim"].get("sensors")))
    params["sim"]["wait_for_subscribers"] = 1 + observers + int(record) * recorder_odom
    params["controller"]["wait_for_subscribers"] = observers + int(record)
    # wrench_applied: an observer that records it, recorder_node, and the controller when it uses the
    # applied wrench (anti_windup)
    params["sim"]["wait_for_applied_subscribers"] = (
        observers * int(records_applied(scenario, pacing))
        + int(record)
        + int(bool(params["controller"].get("anti_windup", False)))
    )
    if mode == "driver":
        params = driver_node_parameters(params, scenario)
    for key, extra in (overrides or {}).items():
        params[key].update(extra)
    check_node_parameters(params)
    return params


def replay_parameters(recording: str, rate: float = 1.0, loop: bool = False, clock: str = "auto") -> dict[str, Any]:
    """replay_node's parameters: a recording back onto its topics (``clock: auto`` republishes /clock)."""
    if not recording:
        raise ValueError("recording: expected the path of an MCAP recording (recorder_node's run.mcap)")
    params = {"recording": str(recording), "rate": float(rate), "loop": bool(loop), "clock": clock}
    check_node_parameters({"replay": params})
    return params


def node_identity(key: str) -> tuple[str, str, str]:
    """(package, executable, node name) of a node key (ValueError naming the known keys)."""
    try:
        return NODES[key]
    except KeyError:
        raise ValueError(f"node: expected one of {', '.join(NODES)}, got {key!r}") from None
