"""Build a controller from its configuration block (scenario file or node parameters).

    controller:
      type: iqv                 # the paper's controller (default)
      W: 0.2                    # nominal model = (1 - W) x the vessel file
      gains: {k_x: 25, k_psi: 1.2, ...}
      anti_windup: false        # the controller knows the vessel's thrust limits
      sampled_order: update_then_act
      integral_init: zero_surface
"""
from __future__ import annotations

from typing import Any, Mapping

from iqv_vessel_sim.model import VesselParams
from iqv_vessel_sim.validation import check_keys, require_choice, require_number

from .iqv import INTEGRAL_INITS, SAMPLED_ORDERS, IqvController, gains_from_config

CONTROLLER_TYPES = ("iqv",)
IQV_KEYS = ("type", "W", "gains", "anti_windup", "sampled_order", "integral_init")


def controller_from_config(vessel: VesselParams, cfg: Mapping[str, Any], where: str = "controller") -> IqvController:
    """The controller for a vessel file's parameters and a configuration block."""
    if not isinstance(cfg, Mapping):
        raise ValueError(f"{where}: expected a mapping with type, W and gains")
    kind = require_choice(cfg.get("type", "iqv"), f"{where}.type", CONTROLLER_TYPES)
    if kind == "iqv":
        check_keys(cfg, optional=IQV_KEYS, where=where)
        W = require_number(cfg.get("W", 0.2), f"{where}.W", minimum=0.0, maximum=0.95)
        gains = gains_from_config(cfg.get("gains", {}), f"{where}.gains")
        anti_windup = cfg.get("anti_windup", False)
        if not isinstance(anti_windup, bool):
            raise ValueError(f"{where}.anti_windup: expected true or false, got {anti_windup!r}")
        limits = (vessel.limits.tau_u_max, vessel.limits.tau_r_max) if anti_windup else None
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
        )
        return ctrl
    raise ValueError(f"{where}.type: unsupported controller {kind!r}")  # pragma: no cover
