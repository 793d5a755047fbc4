"""The identified vessel as a vessel file (config/vessels layout) that the project's loader reads.

Limits and thrusters come from the prior vessel file when one is given; without one the
limits are what the recordings show: the largest |tau_u|, |tau_r| applied and the largest
|u|, |v| measured (a boat that was never driven at full thrust gets a box no larger than
what it was seen to do). Each parameter's line carries its 95 % interval or why it was kept.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from iqv_metrics.identification.data import Record
from iqv_metrics.identification.fit import FitResult
from iqv_vessel_sim.model import LIMIT_KEYS, PACKED_KEYS, PARAMETER_UNITS, VesselParams, vessel_from_dict


def limits_from_records(records: Sequence[Record]) -> dict[str, float]:
    tau = np.vstack([r.tau for r in records])
    nu = np.vstack([r.nu for r in records])
    out = {
        "tau_u_max": float(np.max(np.abs(tau[:, 0]))),
        "tau_r_max": float(np.max(np.abs(tau[:, 1]))),
        "u_max": float(np.max(np.abs(nu[:, 0]))),
        "v_max": float(np.max(np.abs(nu[:, 1]))),
    }
    for key, value in out.items():
        if not value > 0.0:
            raise ValueError(f"records: {key} is 0 in every recording; give --prior VESSEL for the limits")
    return out


def identified_vessel(
    result: FitResult, name: str, records: Sequence[Record], prior: VesselParams | None = None
) -> VesselParams:
    """VesselParams of the fit (validated as a vessel file is)."""
    data: dict[str, object] = {"name": name, **result.theta}
    if prior is not None:
        data["limits"] = {k: getattr(prior.limits, k) for k in LIMIT_KEYS}
        if prior.thrusters:
            data["thrusters"] = [t.to_dict() for t in prior.thrusters]
    else:
        data["limits"] = limits_from_records(records)
    return vessel_from_dict(data, where=f"identified vessel {name}")


def _number(x: float) -> str:
    return repr(float(x)) if math.isfinite(x) else ".nan"


def vessel_yaml(vessel: VesselParams, result: FitResult, sources: Sequence[str], prior_name: str | None) -> str:
    """The vessel file's text, one commented line per parameter."""
    lines = [
        f"# {vessel.name}: 3-DOF model identified by iqv-identify from {', '.join(sources)}",
        f"# (simulation-error fit over {result.windows} windows of {result.horizon:g} s; docs/identification.md).",
        "# Damping coefficients are non-negative and multiply absolute velocities.",
        f"name: {vessel.name}",
    ]
    for key in PACKED_KEYS:
        value = getattr(vessel, key)
        unit = PARAMETER_UNITS[key]
        if result.identifiable[key]:
            note = f"{unit}, 95 % CI +-{result.ci95[key]:.3g}"
        else:
            note = f"{unit}, not identifiable from the recordings: the {result.fixed_from[key]}'s value"
        lines.append(f"{key}: {_number(value)}  # {note}")
    source = f"from {prior_name}" if prior_name else "the largest seen in the recordings"
    lines.append(f"limits:  # {source}")
    for key in LIMIT_KEYS:
        lines.append(f"  {key}: {_number(getattr(vessel.limits, key))}")
    if vessel.thrusters:
        lines.append(f"thrusters:  # from {prior_name}")
        for t in vessel.thrusters:
            d = t.to_dict()
            lines.append("  - {" + ", ".join(f"{k}: {v}" for k, v in d.items()) + "}")
    return "\n".join(lines) + "\n"
