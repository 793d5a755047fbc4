"""Build a controller from its configuration block (scenario file or node parameters).

    controller:
      type: iqv                 # the paper's controller (default)
      W: 0.2                    # nominal model = (1 - W) x the vessel file
      gains: {k_x: 25, k_psi: 1.2, ...}
      anti_windup: false        # the controller knows the vessel's thrust limits
      sampled_order: update_then_act
      integral_init: zero_surface
      error_rotation: heading   # (17)-(18) by psi; heading_degrees: by psi pi/180 (paper-compatibility)

    controller:
      type: cl                  # the comparison controller (spec/cl_controller.md)
      W: 0.2
      gains: {k_vx: 20, k_vy: 20, k_px: 2.5, k_py: 2.5, k_Ix: 0.1, k_Iy: 0.1, hand_offset: 1.2}
      anti_windup: false
"""
from __future__ import annotations

from typing import Any, Mapping

from iqv_vessel_sim.current import OceanCurrent
from iqv_vessel_sim.model import VesselParams
from iqv_vessel_sim.validation import check_keys, require_choice, require_number

from iqv_controller.cl import ClController, cl_gains_from_config
from iqv_controller.errors import ERROR_ROTATIONS
from iqv_controller.iqv import INTEGRAL_INITS, SAMPLED_ORDERS, IqvController, gains_from_config

CONTROLLER_TYPES = ("iqv", "cl")
#: W, the model uncertainty: the nominal model is (1 - W) x the vessel file (dimensionless).
W_DEFAULT = 0.2
W_RANGE = (0.0, 0.95)
IQV_KEYS = (
    "type", "W", "gains", "anti_windup", "sampled_order", "integral_init", "measured_velocity", "error_rotation",
)
CL_KEYS = ("type", "W", "gains", "anti_windup", "measured_velocity")
#: Which velocity the controller is given: over ground (odometry) or through the
#: water (a DVL water track; the CL design of ref. [42] assumes this).
MEASURED_VELOCITIES = ("ground", "water")

Controller = IqvController | ClController


def sensed_velocity(
    measured_velocity: str, current: OceanCurrent, psi: float, u: float, v: float
) -> tuple[float, float]:
    """(u, v) as the controller's sensor gives them: over ground, or through the water (nu - R^T V)."""
    if measured_velocity == "water" and not current.is_zero:
        vc_u, vc_v = current.in_body(psi)
        return u - vc_u, v - vc_v
    return u, v


def controller_from_config(vessel: VesselParams, cfg: Mapping[str, Any], where: str = "controller") -> Controller:
    """The controller for a vessel file's parameters and a configuration block."""
    if not isinstance(cfg, Mapping):
        raise ValueError(f"{where}: expected a mapping with type, W and gains")
    kind = require_choice(cfg.get("type", "iqv"), f"{where}.type", CONTROLLER_TYPES)
    if kind == "cl" and "error_rotation" in cfg:
        # The CL law (71)-(77) does not use (17)-(18): the option would only relabel its x_e, y_e.
        raise ValueError(f"{where}.error_rotation: applies to the IQV controller only (type: iqv), not to cl")
    check_keys(cfg, optional=IQV_KEYS if kind == "iqv" else CL_KEYS, where=where)
    W = require_number(cfg.get("W", W_DEFAULT), f"{where}.W", minimum=W_RANGE[0], maximum=W_RANGE[1])
    anti_windup = cfg.get("anti_windup", False)
    if not isinstance(anti_windup, bool):
        raise ValueError(f"{where}.anti_windup: expected true or false, got {anti_windup!r}")
    limits = (vessel.limits.tau_u_max, vessel.limits.tau_r_max) if anti_windup else None
    measured = require_choice(cfg.get("measured_velocity", "ground"), f"{where}.measured_velocity", MEASURED_VELOCITIES)
    ctrl: Controller
    if kind == "cl":
        ctrl = ClController(vessel.scaled(1.0 - W), cl_gains_from_config(cfg.get("gains", {}), f"{where}.gains"), limits)
        ctrl.measured_velocity = measured
        return ctrl
    if kind == "iqv":
        gains = gains_from_config(cfg.get("gains", {}), f"{where}.gains")
        ctrl = IqvController(
            vessel.scaled(1.0 - W),
            gains,
            limits=limits,
            sampled_order=require_choice(
                cfg.get("sampled_order", "update_then_act"), f"{where}.sampled_order", SAMPLED_ORDERS
            ),
            integral_init=require_choice(
                cfg.get("integral_init", "zero_surface"), f"{where}.integral_init", INTEGRAL_INITS
            ),
            uncertainty=W,
            error_rotation=require_choice(
                cfg.get("error_rotation", "heading"), f"{where}.error_rotation", ERROR_ROTATIONS
            ),
        )
        ctrl.measured_velocity = measured
        return ctrl
    raise ValueError(f"{where}.type: unsupported controller {kind!r}")  # pragma: no cover
