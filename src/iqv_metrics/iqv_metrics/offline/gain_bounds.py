"""The documented gain bounds (``iqv_controller.bounds``) of a scenario's controller, in its own loop."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from iqv_controller.bounds import gain_bound_warnings
from iqv_controller.factory import W_DEFAULT, controller_from_config
from iqv_metrics.scenario import Scenario


def scenario_bound_warnings(scenario: Scenario, controller: Mapping[str, Any] | None = None) -> list[str]:
    """The bounds the scenario's gains (or those of the ``controller`` block) break with its design vessel, its
    control period and its sensors' latency (none without a ``sensors`` block)."""
    cfg = scenario.controller_cfg if controller is None else controller
    ctrl = controller_from_config(scenario.design_vessel, cfg)  # every gain, defaults filled
    period = float(getattr(scenario, "control_period", scenario.dt))
    sensors = getattr(scenario, "sensors", None)
    latency = sensors.latency_steps * scenario.dt if sensors is not None else 0.0
    kind = str(cfg.get("type", "iqv"))
    W = float(cfg.get("W", W_DEFAULT))
    return gain_bound_warnings(scenario.design_vessel, kind, W, dataclasses.asdict(ctrl.gains), period, latency)
