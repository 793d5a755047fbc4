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

Each vessel file is looked up, read and validated once per process (a campaign builds thousands of
scenarios on one file): the lookup of a name (from a folder, in a working directory and
``$IQV_CONFIG_DIR``) is kept with the file's stat (device, inode, size, mtime, ctime), and a later call
only stats the file again; a file whose stat changed is looked up and read again. A file modified less
than ``SETTLE_SECONDS`` before it was read could be modified again within the file system's clock tick
with the same stat, so it is read on every call until it is older than that (``model.load_vessel``
parses a text it has seen once). A file of the same name placed ahead of the one found in the lookup's
order (next to the scenario, in the working directory) later in the process is not seen. The block
itself (overrides, damping model, factors) is the caller's and validated on every call; the factors
scale the validated design without validating the file's fields again (``VesselParams.with_factors``).
"""

from __future__ import annotations

import os
import time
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
    path, design = vessel_file(v["file"], base_dir)
    if v["overrides"]:
        design = design.with_overrides(v["overrides"], where=overrides_where or f"{path} overrides")
    if v["damping_model"] == "linear":
        design = design.without_nonlinear_damping()
    return VesselSetup(path, design, plant_scaled(design, v["plant_scale"], f"{where}.plant_scale"))


def plant_scaled(vessel: VesselParams, factors: Mapping[str, float], where: str) -> VesselParams:
    """The plant with some inertia/damping parameters multiplied by factors (VESSEL's plant_scale, validated;
    limits kept): the products checked, not the whole vessel again (``VesselParams.with_factors``)."""
    if not factors:
        return vessel
    return vessel.with_factors(factors, where)


#: A file modified this recently (s) before it was read is read again on every call (module doc).
SETTLE_SECONDS = 2.0
_FILES_MAX = 64


@dataclass(frozen=True)
class _File:
    path: Path
    stat: tuple[int, ...]  # device, inode, size, mtime (ns), ctime (ns), taken before the read
    settled: bool  # modified more than SETTLE_SECONDS before the read: a change shows in the stat
    vessel: VesselParams


#: Vessel files read, by (name, folder, working directory, $IQV_CONFIG_DIR).
_FILES: dict[tuple[str, str | None, str, str | None], _File] = {}


def _stat(path: Path) -> tuple[int, ...] | None:
    try:
        st = os.stat(path)
    except OSError:  # gone: the lookup says what happened
        return None
    return (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns)


def vessel_file(name: str, base_dir: Path | None = None) -> tuple[Path, VesselParams]:
    """The path and the validated vessel of a vessel file name (looked up as ``resolve_config_file``
    does, from ``base_dir``), kept while the file's stat stands (module doc)."""
    try:
        key = (name, None if base_dir is None else str(base_dir), os.getcwd(), os.environ.get("IQV_CONFIG_DIR"))
    except OSError:  # the working directory is gone: no key, the lookup as it comes
        path = resolve_config_file(name, "vessels", base_dir)
        return path, load_vessel(path)
    known = _FILES.get(key)
    if known is not None and known.settled and _stat(known.path) == known.stat:
        return known.path, known.vessel
    path = resolve_config_file(name, "vessels", base_dir)
    read_at = time.time_ns()
    stat = _stat(path)  # before the read: an edit during it changes the stat the next call compares
    vessel = load_vessel(path)
    if stat is not None:
        settled = max(stat[3], stat[4]) < read_at - int(SETTLE_SECONDS * 1e9)
        if len(_FILES) >= _FILES_MAX and key not in _FILES:
            _FILES.pop(next(iter(_FILES)))  # the oldest entry
        _FILES[key] = _File(path, stat, settled, vessel)
    return path, vessel
