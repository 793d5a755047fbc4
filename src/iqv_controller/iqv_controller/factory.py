"""Build a controller from its configuration block (scenario file or node parameters).

controller:
  type: iqv                 # the paper's controller (default)
  W: 0.2                    # nominal model = (1 - W) x the vessel file
  gains: {k_x: 25, k_psi: 1.2, ...}
  anti_windup: false        # the controller knows the vessel's thrust limits
  saturation: box           # or envelope: the thrusters' achievable (tau_u, tau_r) set
  sampled_order: update_then_act
  integral_init: zero_surface
  error_rotation: heading   # (17)-(18) by psi; heading_degrees: by psi pi/180 (paper-compatibility)

controller:
  type: cl                  # the comparison controller (docs/cl_controller.md)
  W: 0.2
  gains: {k_vx: 20, k_vy: 20, k_px: 2.5, k_py: 2.5, k_Ix: 0.1, k_Iy: 0.1, hand_offset: 1.2}
  anti_windup: false
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from iqv_controller.cl import CL_GAINS, ClController, ClGains, cl_gains_from_config
from iqv_controller.errors import ERROR_ROTATIONS
from iqv_controller.iqv import INTEGRAL_INITS, IQV_GAINS, SAMPLED_ORDERS, IqvController, IqvGains, gains_from_config
from iqv_vessel_sim.config_paths import resolve_config_file
from iqv_vessel_sim.current import OceanCurrent, water_relative_velocity
from iqv_vessel_sim.envelope import thrust_envelope
from iqv_vessel_sim.model import Thruster, VesselParams
from iqv_vessel_sim.scalar import scalar
from iqv_vessel_sim.schema import Block, Field
from iqv_vessel_sim.validation import check_keys, load_yaml_mapping

CONTROLLER_TYPES = ("iqv", "cl")
#: The set the controller saturates onto with anti-windup (docs/controller.md, "Saturation").
SATURATION_SETS = ("box", "envelope")
#: Which velocity the controller is given: over ground (odometry) or through the
#: water (a DVL water track; the CL design of ref. [42] assumes this).
MEASURED_VELOCITIES = ("ground", "water")

#: The ``controller`` block's own keys (its ``gains`` are IQV_GAINS or CL_GAINS), for the scenario
#: files, the controller node's parameters and the docs tables.
CONTROLLER_OPTIONS = Block(
    "controller",
    (
        Field(
            "type",
            "iqv",
            "",
            "The control law: iqv (the paper's, Section 4) or cl (the comparison controller, docs/cl_controller.md).",
            kind="choice",
            choices=CONTROLLER_TYPES,
        ),
        Field(
            "W",
            0.2,
            "1",
            "Model uncertainty: the controller's nominal model is (1 - W) x every inertia and "
            "damping parameter of the vessel file.",
            minimum=0.0,
            maximum=0.95,
        ),
        Field(
            "anti_windup",
            False,
            "",
            "Controller-side saturation at the vessel's thrust limits with anti-windup "
            "(conditional integration; also frozen while wrench_applied shows the last command was not achieved). "
            "Off in the paper.",
            kind="bool",
        ),
        Field(
            "saturation",
            "box",
            "",
            "With anti_windup, the set the command is saturated onto: box (the vessel file's tau_u_max, "
            "tau_r_max) or envelope (what the vessel file's thrusters can give, an asymmetric polygon "
            "coupling surge and yaw; yaw first, then surge; a vessel without thrusters keeps the box).",
            kind="choice",
            choices=SATURATION_SETS,
        ),
        Field(
            "measured_velocity",
            "ground",
            "",
            "Velocity the law uses: ground (the odometry's, over ground) or "
            "water (through the water, nu - R^T V with the assumed current, as a DVL tracking the water would "
            "measure).",
            kind="choice",
            choices=MEASURED_VELOCITIES,
        ),
        Field(
            "sampled_order",
            "update_then_act",
            "",
            "IQV: order of the digital controller's state update (docs/interpretation.md).",
            kind="choice",
            choices=SAMPLED_ORDERS,
        ),
        Field(
            "integral_init",
            "zero_surface",
            "",
            "IQV: initial integral states, zero_surface (S(0) = 0) or zero.",
            kind="choice",
            choices=INTEGRAL_INITS,
        ),
        Field(
            "error_rotation",
            "heading",
            "",
            "IQV: rotation of the errors (17)-(18): heading (the body frame) or "
            "heading_degrees (psi pi/180, the paper-compatibility reading; only while psi stays small).",
            kind="choice",
            choices=ERROR_ROTATIONS,
        ),
    ),
)
#: Keys of CONTROLLER_OPTIONS that only the IQV law has.
IQV_ONLY_OPTIONS = ("sampled_order", "integral_init", "error_rotation")
#: W, the model uncertainty (dimensionless): its default and range, from CONTROLLER_OPTIONS.
W_DEFAULT = CONTROLLER_OPTIONS["W"].default
W_RANGE = (CONTROLLER_OPTIONS["W"].minimum, CONTROLLER_OPTIONS["W"].maximum)


def gains_block(controller_type: str) -> Block:
    """The ``controller.gains`` block of a controller type."""
    return CL_GAINS if controller_type == "cl" else IQV_GAINS


Controller = IqvController | ClController


def sensed_velocity(
    measured_velocity: str, current: OceanCurrent, psi: float, u: float, v: float
) -> tuple[float, float]:
    """(u, v) as the controller's sensor gives them: over ground, or through the water (nu - R^T V)."""
    return sensed_velocity_values(measured_velocity == "water", current.V_x, current.V_y, psi, u, v)


@scalar
def sensed_velocity_values(water: bool, V_x: float, V_y: float, psi: float, u: float, v: float) -> tuple[float, float]:
    """(u, v) over ground, or through the water (nu - R^T V) when ``water`` and there is a current (m/s)."""
    if water and not (V_x == 0.0 and V_y == 0.0):
        return water_relative_velocity(math.cos(psi), math.sin(psi), u, v, V_x, V_y)
    return u, v


@dataclass(frozen=True)
class ControllerSpec:
    """A ``controller`` block validated once: the law, W, its gains and its options (typed).

    Built by ``controller_spec`` from a YAML mapping or node parameters; every consumer (the
    engine, the batch kernel's packing, the node parameters, the controller node) builds from
    it without validating again. ``to_config`` gives the block back as a mapping.
    """

    type: str
    W: float
    gains: IqvGains | ClGains
    anti_windup: bool = CONTROLLER_OPTIONS["anti_windup"].default
    saturation: str = CONTROLLER_OPTIONS["saturation"].default
    measured_velocity: str = CONTROLLER_OPTIONS["measured_velocity"].default
    sampled_order: str = CONTROLLER_OPTIONS["sampled_order"].default
    integral_init: str = CONTROLLER_OPTIONS["integral_init"].default
    error_rotation: str = CONTROLLER_OPTIONS["error_rotation"].default

    def to_config(self) -> dict[str, Any]:
        """The block as a mapping (gains as a mapping), as a scenario file or the node parameters hold it."""
        out: dict[str, Any] = {"type": self.type, "W": self.W, "gains": dataclasses.asdict(self.gains)}
        for key in CONTROLLER_OPTIONS.names:
            if key not in ("type", "W") and (self.type == "iqv" or key not in IQV_ONLY_OPTIONS):
                out[key] = getattr(self, key)
        return out

    def with_gains(self, gains: Mapping[str, Any], where: str = "controller.gains") -> ControllerSpec:
        """This spec with some gains changed (the changed set validated, as at run time)."""
        merged = {**dataclasses.asdict(self.gains), **gains}
        return dataclasses.replace(self, gains=_gains_of(self.type, merged, where))


def _gains_of(kind: str, cfg: Any, where: str) -> IqvGains | ClGains:
    return cl_gains_from_config(cfg, where) if kind == "cl" else gains_from_config(cfg, where)


def gains_from_file(name: str, controller_type: str, base_dir: Path | None, where: str) -> dict[str, Any]:
    """The gains mapping of a file: a plain mapping of gains, or a controller node parameter file
    (``<node>: {ros__parameters: {controller_type: ..., gains: {...}}}``, what iqv-tune writes)."""
    try:
        data = load_yaml_mapping(resolve_config_file(name, "gains", base_dir))
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None
    if len(data) == 1:
        (node,) = data
        params = data[node].get("ros__parameters") if isinstance(data[node], dict) else None
        if isinstance(params, dict):
            file_type = params.get("controller_type", "iqv")
            if file_type != controller_type:
                raise ValueError(
                    f"{where}: {name} holds gains of controller_type {file_type!r}, "
                    f"the scenario's controller is {controller_type!r}"
                )
            gains = params.get("gains")
            if not isinstance(gains, dict):
                raise ValueError(f"{where}: {name} has no gains mapping under {node}.ros__parameters")
            return dict(gains)
    other = "cl" if controller_type == "iqv" else "iqv"
    if data and set(data) <= set(gains_block(other).names) and not set(data) <= set(gains_block(controller_type).names):
        raise ValueError(
            f"{where}: {name} holds gains of controller_type {other!r}, the controller is {controller_type!r}"
        )
    return data


def controller_spec(cfg: Mapping[str, Any], where: str = "controller") -> ControllerSpec:
    """The typed spec of a ``controller`` block: the one validation of its type, W, options and gains.

    Raises ValueError naming the field and what was expected."""
    if not isinstance(cfg, Mapping):
        raise ValueError(f"{where}: expected a mapping with type, W and gains")
    kind = CONTROLLER_OPTIONS["type"].validate(cfg.get("type", "iqv"), f"{where}.type")
    for key in IQV_ONLY_OPTIONS:
        if kind == "cl" and key in cfg:
            # e.g. the CL law (71)-(77) does not use (17)-(18): error_rotation would only relabel its x_e, y_e
            raise ValueError(f"{where}.{key}: applies to the IQV controller only (type: iqv), not to cl")
    check_keys(cfg, optional=CONTROLLER_OPTIONS.names + ("gains",), where=where)
    opts = CONTROLLER_OPTIONS.validate({k: v for k, v in cfg.items() if k != "gains"}, where)
    opts.pop("type")
    gains = _gains_of(kind, cfg.get("gains", {}), f"{where}.gains")
    if kind == "cl":
        for key in IQV_ONLY_OPTIONS:
            opts.pop(key, None)
    return ControllerSpec(type=kind, gains=gains, **opts)


def controller_class(kind: str) -> type[IqvController] | type[ClController]:
    """The controller class of a controller type (its ``internal_names`` name the published internals)."""
    return ClController if kind == "cl" else IqvController


@functools.lru_cache(maxsize=64)
def packed_envelope(thrusters: tuple[Thruster, ...]) -> tuple[float, ...]:
    """The thrusters' achievable (tau_u, tau_r) polygon, packed (``iqv_vessel_sim.envelope``; kept per layout)."""
    return thrust_envelope(thrusters).packed


def build_controller(vessel: VesselParams, spec: ControllerSpec) -> Controller:
    """A fresh controller for a design vessel (the file's parameters) from a validated spec."""
    limits = (vessel.limits.tau_u_max, vessel.limits.tau_r_max) if spec.anti_windup else None
    envelope = None
    if spec.anti_windup and spec.saturation == "envelope" and vessel.thrusters:
        envelope = packed_envelope(vessel.thrusters)
    nominal = vessel.scaled(1.0 - spec.W)  # the controller's model, (1 - W) x the design vessel
    ctrl: Controller
    if isinstance(spec.gains, ClGains):
        ctrl = ClController(nominal, spec.gains, limits, envelope)
    else:
        ctrl = IqvController(
            nominal,
            spec.gains,
            limits=limits,
            sampled_order=spec.sampled_order,
            integral_init=spec.integral_init,
            uncertainty=spec.W,
            error_rotation=spec.error_rotation,
            envelope=envelope,
        )
    ctrl.measured_velocity = spec.measured_velocity
    return ctrl


def controller_from_config(vessel: VesselParams, cfg: Mapping[str, Any], where: str = "controller") -> Controller:
    """The controller for a vessel file's parameters and a configuration block (validated here)."""
    return build_controller(vessel, controller_spec(cfg, where))
