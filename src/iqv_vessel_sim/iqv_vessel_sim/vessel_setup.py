"""The one way from a vessel configuration to the vessel: ``vessel_setup``.

A scenario's ``vessel`` block (``vessel: NAME`` or ``{file, overrides, damping_model, plant_scale}``,
the fields of ``model.VESSEL``), the nodes' vessel_file / vessel_overrides / damping_model /
plant_scale.* parameters and the command-line tools' ``--vessel`` all come here: the block is
validated once, the file resolved (``config_paths.resolve_config_file``) and read
(``model.load_vessel``), and

    design = file with overrides, then the damping model (linear: quadratic and cross terms zeroed)
    plant  = design with each plant_scale factor applied: P_k = f_k * design_k (limits kept)

``design`` is what a controller models (its nominal model is (1 - W) design); ``plant`` is what is
simulated. Errors are ValueErrors naming the field (``where.file``, ``where.plant_scale.m11``) or
the file.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from iqv_vessel_sim.config_paths import resolve_config_file
from iqv_vessel_sim.model import VESSEL, VesselParams, load_vessel


@dataclass(frozen=True)
class VesselSetup:
    """A vessel configuration resolved: the file's path, the design vessel and the simulated plant."""

    path: Path
    design: VesselParams  # the file, its overrides and damping model
    plant: VesselParams  # the design with plant_scale's factors (the design itself without any)


def vessel_setup(
    cfg: Mapping[str, Any] | str,
    base_dir: Path | None = None,
    where: str = "vessel",
    overrides_where: str | None = None,
) -> VesselSetup:
    """The vessel of a ``vessel`` block (or a bare file name), validated once.

    ``base_dir``: where a relative file name is looked up first (a scenario's folder; None: the working
    directory, then the installed config/vessels). ``overrides_where``: how an override's error names it
    (default: ``<file> overrides``).
    """
    v = VESSEL.validate({"file": cfg} if isinstance(cfg, str) else cfg, where)
    path = resolve_config_file(v["file"], "vessels", base_dir)
    design = load_vessel(path)
    if v["overrides"]:
        design = design.with_overrides(v["overrides"], where=overrides_where or f"{path} overrides")
    if v["damping_model"] == "linear":
        design = design.without_nonlinear_damping()
    return VesselSetup(path, design, plant_scaled(design, v["plant_scale"], f"{where}.plant_scale"))


def plant_scaled(vessel: VesselParams, factors: Mapping[str, float], where: str) -> VesselParams:
    """The plant with some inertia/damping parameters multiplied by factors (VESSEL's plant_scale; limits kept)."""
    if not factors:
        return vessel
    return vessel.with_overrides({k: getattr(vessel, k) * f for k, f in factors.items()}, where=where)
