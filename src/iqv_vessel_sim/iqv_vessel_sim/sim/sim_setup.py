"""vessel_sim_node's parameters resolved into what it runs: the plant, the step, the schedule, the sensors.

``sim_setup`` takes the values of ``SIM_NODE`` (each already checked by its field) and the vessel,
and applies the rules between parameters with the pure loaders the scenario uses (disturbance,
current, sensors, control period). Pure: no rclpy; errors are ValueErrors naming the parameter
(``name: what``, or ``parameter 'name': what`` where the rule is the node's own).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from iqv_vessel_sim.current import current_from_config
from iqv_vessel_sim.model import VesselParams
from iqv_vessel_sim.sim.disturbances import disturbance_from_config
from iqv_vessel_sim.sim.integrators import get_integrator
from iqv_vessel_sim.sim.plant import Plant, ThrusterPlant
from iqv_vessel_sim.sim.sensors import SensorSpec, control_steps, sensor_spec
from iqv_vessel_sim.thrusters import AllocatorWeights
from iqv_vessel_sim.validation import parse_yaml


@dataclass(frozen=True)
class SimSetup:
    """What the simulator node integrates and how often it samples (SI units, ns stamps)."""

    plant: Plant
    thrusters: ThrusterPlant | None  # plant_thrusters: the allocation and each thruster's lag
    step_fn: Callable[..., Any]  # the fixed-step integrator
    dt: float  # s
    dt_ns: int  # round(dt * 1e9): t_k is stamped k dt_ns
    n_steps: int | None  # round(duration / dt); None: no end
    m: int  # a command every m steps (control_period = m dt), held in between
    sensors: SensorSpec | None  # odom the measurement (None: the true state)
    saturation: bool  # plant_saturation: the thrust box before integrating
    deadband: tuple[float, float]  # N, N m: |tau_u|, |tau_r| below give nothing
    state0: tuple[float, ...]  # [x, y, psi, u, v, r] (+ each thruster's force)


def _yaml(name: str, text: str) -> Any:
    """A YAML-string parameter ('' is None), read by the configuration files' loader."""
    return parse_yaml(text, f"parameter '{name}'") if text.strip() else None


def sim_setup(p: Mapping[str, Any], vessel: VesselParams, vessel_path: str) -> SimSetup:
    """The run of the parameter values ``p`` (SIM_NODE's names) on ``vessel`` (read from ``vessel_path``)."""
    disturbance = disturbance_from_config(_yaml("disturbance", p["disturbance"]), "disturbance")
    vx, vy = p["current"]
    plant = Plant(vessel, disturbance, current_from_config({"V_x": vx, "V_y": vy}, "current"))
    thrusters: ThrusterPlant | None = None
    if p["plant_thrusters"]:
        if not vessel.thrusters:
            raise ValueError(
                f"parameter 'plant_thrusters': {vessel_path} has no 'thrusters' layout "
                "(docs/real-vessel.md, Thruster layout)"
            )
        weights = AllocatorWeights(p["thruster_yaw_weight"], p["thruster_sway_weight"])
        try:
            thrusters = ThrusterPlant(plant, weights, p["thruster_deadband"])
        except ValueError as exc:
            raise ValueError(f"parameter 'plant_thrusters': {exc}") from None
    dt = float(p["dt"])
    dt_ns = int(round(dt * 1e9))
    if dt_ns <= 0:
        raise ValueError("parameter 'dt': below 1 ns")
    duration = p["duration"]
    n_steps = int(round(duration / dt)) if duration > 0.0 else None
    m = control_steps(p["control_period"], dt)
    sensors = sensor_spec(_yaml("sensors", p["sensors"]), dt)
    if n_steps is not None and n_steps % m:
        raise ValueError(f"parameter 'duration': expected a whole number of control periods, got {duration:g} s")
    forces = thrusters.initial_forces() if thrusters is not None else []
    return SimSetup(
        plant=plant,
        thrusters=thrusters,
        step_fn=get_integrator(p["integrator"]),
        dt=dt,
        dt_ns=dt_ns,
        n_steps=n_steps,
        m=m,
        sensors=sensors,
        saturation=bool(p["plant_saturation"]),
        deadband=(p["deadband_tau_u"], p["deadband_tau_r"]),
        state0=(*p["start_pose"], *p["start_velocity"], *forces),
    )
