"""Each node's parameters for a scenario, and the ros__parameters files they are written to."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from iqv_metrics.scenario import Scenario
from iqv_vessel_sim.config_paths import resolve_config_file
from iqv_vessel_sim.sim.sim_parameters import PLANT_SCALE_PREFIX
from iqv_vessel_sim.thrusters import AllocatorWeights

if TYPE_CHECKING:  # rclpy is imported where the nodes start (open), not with the module
    pass


def records_applied(scenario: Scenario, pacing: str) -> bool:
    """Whether the in-process recorder subscribes wrench_applied: it differs from the command under
    saturation, through the thrusters, and in real time wherever a late command made the simulator
    hold the previous one (otherwise it is the command, which the internals carry)."""
    return (
        scenario.plant_saturation
        or pacing == "realtime"
        or scenario.plant_thrusters is not None
        or scenario.deadband != (0.0, 0.0)
    )


# ---------------------------------------------------------------------------
# Parameters of each node for a scenario
# ---------------------------------------------------------------------------
def _flow(block: Any) -> str:
    """A YAML block as a one-line YAML string parameter ('' for none)."""
    if block is None:
        return ""
    return yaml.safe_dump(block, default_flow_style=True, sort_keys=False).strip()


def _floats(values: Sequence[Any]) -> list[float]:
    return [float(v) for v in values]


def node_parameters(
    scenario: Scenario,
    base_dir: Path | None = None,
    pacing: str = "lockstep",
    real_time_factor: float = 1.0,
    convention: str = "enu",
    command_timeout: float = 1.0,
    qos_depth: int = 1000,
    clock_every: int = 1,
) -> dict[str, dict[str, Any]]:
    """{node key: ros__parameters} for the scenario (every accepted scenario key honoured)."""
    raw = scenario.raw
    vcfg = raw["vessel"] if isinstance(raw["vessel"], dict) else {"file": raw["vessel"]}
    vessel_file = str(resolve_config_file(vcfg["file"], "vessels", base_dir))
    vessel = {
        "vessel_file": vessel_file,
        "vessel_overrides": _flow(vcfg.get("overrides")) if vcfg.get("overrides") else "",
        "damping_model": str(vcfg.get("damping_model", "full")),
    }
    frames = {"frame_convention": convention}
    current = raw.get("current") or {}
    sim = {
        **vessel,
        # vessel.plant_scale changes the simulated plant only: the simulator takes the factors
        **{f"{PLANT_SCALE_PREFIX}{k}": float(f) for k, f in (vcfg.get("plant_scale") or {}).items()},
        "dt": float(scenario.dt),
        "duration": float(scenario.duration),
        "start_pose": _floats(scenario.start_pose),
        "start_velocity": _floats(scenario.start_velocity),
        "disturbance": _flow(raw.get("disturbance")),
        "current": [float(current.get("V_x", 0.0)), float(current.get("V_y", 0.0))],
        "integrator": scenario.integrator,
        "plant_saturation": bool(scenario.plant_saturation),
        # the loop's imperfections: odom the measurement (odom_true the state), a command every m steps
        "control_period": float(scenario.control_period),
        "sensors": _flow(scenario.sensors.to_dict()) if scenario.sensors is not None else "",
        "deadband_tau_u": float(scenario.deadband[0]),
        "deadband_tau_r": float(scenario.deadband[1]),
        "thruster_deadband": float(scenario.thruster_deadband),
        "plant_thrusters": scenario.plant_thrusters is not None,
        "thruster_yaw_weight": float((scenario.plant_thrusters or AllocatorWeights()).yaw_weight),
        "thruster_sway_weight": float((scenario.plant_thrusters or AllocatorWeights()).sway_weight),
        "pacing": pacing,
        "real_time_factor": float(real_time_factor),
        "command_timeout": float(command_timeout),
        "qos_depth": int(qos_depth),
        "wait_for_subscribers": 2,  # odom: the controller and the experiment's recorder
        "clock_every": int(clock_every),
        **frames,
    }
    trajectory = {
        "use_sim_time": True,
        "trajectory": _flow(raw["trajectory"]),
        "sample_period": float(scenario.dt),
        "initial_heading": float(scenario.start_pose[2]),
        "publish_path": False,
        **frames,
    }
    spec = scenario.controller  # validated once, when the scenario was loaded
    controller: dict[str, Any] = {
        "use_sim_time": True,
        **vessel,
        "controller_type": spec.type,
        "W": float(spec.W),
        "anti_windup": bool(spec.anti_windup),
        "saturation": spec.saturation,
        "sample_period": float(scenario.control_period),
        "qos_depth": int(qos_depth),
        "wait_for_subscribers": 1,  # the experiment's recorder
        **frames,
    }
    if spec.measured_velocity != "ground":
        controller["measured_velocity"] = spec.measured_velocity
        controller["current"] = [float(current.get("V_x", 0.0)), float(current.get("V_y", 0.0))]
    for k, v in dataclasses.asdict(spec.gains).items():
        controller[f"gains.{k}"] = v if isinstance(v, str) else float(v)
    if spec.type == "iqv":
        controller["sampled_order"] = spec.sampled_order
        controller["integral_init"] = spec.integral_init
        controller["error_rotation"] = spec.error_rotation
    return {"sim": sim, "trajectory": trajectory, "controller": controller}


def _nest(flat: Mapping[str, Any]) -> dict[str, Any]:
    """{'gains.k_x': 1} -> {'gains': {'k_x': 1}} (the params-file layout of dotted names)."""
    out: dict[str, Any] = {}
    for key, value in flat.items():
        node = out
        parts = key.split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = value
    return out


def write_params_file(path: Path, node_name: str, params: Mapping[str, Any]) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    doc = {node_name: {"ros__parameters": _nest(params)}}
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


# ---------------------------------------------------------------------------
# Driver mode (--no-sim): the node set without the simulator, on the wall clock
# ---------------------------------------------------------------------------
def driver_node_parameters(params: Mapping[str, Mapping[str, Any]], scenario: Scenario) -> dict[str, dict[str, Any]]:
    """The sim-mode parameters turned into driver mode: no simulator, wall clock, the allocator if any."""
    out = {k: dict(v) for k, v in params.items() if k != "sim"}
    sim = params["sim"]
    out["trajectory"].update(use_sim_time=False, start_time=0.0)  # t = 0 when trajectory_node starts
    out["controller"].update(use_sim_time=False, wait_for_subscribers=0)
    if scenario.vessel.thrusters:
        weights = scenario.plant_thrusters or AllocatorWeights()  # the scenario's allocation priorities
        out["allocator"] = {
            "use_sim_time": False,
            "vessel_file": sim["vessel_file"],
            "vessel_overrides": sim["vessel_overrides"],
            "frame_convention": sim["frame_convention"],
            "yaw_weight": float(weights.yaw_weight),
            "sway_weight": float(weights.sway_weight),
        }
    if "recorder" in out:
        out["recorder"]["all_topics"] = True  # the driver's topics too (thruster commands, its own odometry)
    return out
