"""The scenario's controller, built by the controller package's factory."""
from __future__ import annotations

from typing import TYPE_CHECKING

from iqv_controller.factory import controller_from_config

if TYPE_CHECKING:
    from .scenario import Scenario


def make_controller(scenario: "Scenario"):
    return controller_from_config(scenario.vessel, scenario.controller_cfg, "controller")
