"""Kinetic energy along the inertial quasi-velocities (the IQV view, eqs. 4-9).

With zeta = Y^-1 nu = [u, v - Y23 r, r] and N = diag(N1, N2, N3),
KE = 1/2 nu^T M nu = 1/2 zeta^T N zeta: the energy splits into three
independent shares 1/2 N_i zeta_i^2 and the coupling share (KE minus their
sum) is zero (to rounding) when Y23 = -m23/m22 with the true M. That is the
decoupling the paper claims as IQV's advantage. For contrast the same energy
in the body velocities nu has a cross term m23 v r that does not vanish:
1/2 m11 u^2 + 1/2 m22 v^2 + 1/2 m33 r^2 + m23 v r.

All arrays are per sample; time means are trapezoids over the stamps, like K_m.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from iqv_metrics.evaluation.metrics import time_mean, water_relative
from iqv_vessel_sim.current import OceanCurrent
from iqv_vessel_sim.model import VesselParams, kinetic_energy
from iqv_vessel_sim.quasi_velocity import kinetic_energy_split, zeta_from_nu

FloatArray = NDArray[np.float64]

#: Components of the split, in display order: (key, label, unit).
ZETA_COMPONENTS = (
    ("E_zeta1", "1/2 N1 zeta1^2 (surge)", "J"),
    ("E_zeta2", "1/2 N2 zeta2^2 (sway quasi-velocity)", "J"),
    ("E_zeta3", "1/2 N3 zeta3^2 (yaw)", "J"),
    ("E_coupling_zeta", "coupling in zeta (KE - sum)", "J"),
)
NU_COMPONENTS = (
    ("E_u", "1/2 m11 u^2", "J"),
    ("E_v", "1/2 m22 v^2", "J"),
    ("E_r", "1/2 m33 r^2", "J"),
    ("E_coupling_nu", "m23 v r (coupling in nu)", "J"),
)


@dataclass(frozen=True)
class EnergySplit:
    t: FloatArray
    series: dict[str, FloatArray]  # KE and every component, per sample (J)
    means: dict[str, float]  # time means (J); "KE" equals the K_m metric
    shares: dict[str, float]  # mean / mean(KE)

    def as_dict(self) -> dict[str, dict[str, float]]:
        return {"mean_J": dict(self.means), "share_of_Km": dict(self.shares)}


def energy_split_series(vessel: VesselParams, u: FloatArray, v: FloatArray, r: FloatArray) -> dict[str, FloatArray]:
    """KE and its split along zeta and along nu, per sample (J), with the true parameters."""
    u, v, r = (np.asarray(a, dtype=float) for a in (u, v, r))
    # the formulas are annotated for floats and work elementwise on arrays
    e1, e2, e3, coupling = kinetic_energy_split(vessel, u, v, r)  # type: ignore[arg-type]
    ke = np.asarray(kinetic_energy(vessel, u, v, r), dtype=np.float64)
    z1, z2, z3 = zeta_from_nu(u, v, r, vessel.Y23)  # type: ignore[arg-type]
    return {
        "KE": ke,
        "zeta_1": np.asarray(z1, dtype=float),
        "zeta_2": np.asarray(z2, dtype=float),
        "zeta_3": np.asarray(z3, dtype=float),
        "E_zeta1": np.asarray(e1, dtype=float),
        "E_zeta2": np.asarray(e2, dtype=float),
        "E_zeta3": np.asarray(e3, dtype=float),
        "E_coupling_zeta": np.asarray(coupling, dtype=float),
        "E_u": 0.5 * vessel.m11 * u * u,
        "E_v": 0.5 * vessel.m22 * v * v,
        "E_r": 0.5 * vessel.m33 * r * r,
        "E_coupling_nu": vessel.m23 * v * r,
    }


def energy_split(
    series: Mapping[str, FloatArray], vessel: VesselParams, current: OceanCurrent | None = None
) -> EnergySplit:
    """The split of a run's time series (needs t, u, v, r; psi with a current).

    With an ocean current the energy is that of the motion relative to the
    water, like K_m (metrics.compute_metrics)."""
    t = np.asarray(series["t"], dtype=float)
    u_r, v_r = water_relative(series, current)
    per = energy_split_series(vessel, u_r, v_r, series["r"])
    keys = ["KE"] + [k for k, _, _ in ZETA_COMPONENTS] + [k for k, _, _ in NU_COMPONENTS]
    means = {k: time_mean(per[k], t) for k in keys}
    km = means["KE"]
    shares = {k: (means[k] / km if km != 0.0 else float("nan")) for k in keys}
    return EnergySplit(t, per, means, shares)


def format_energy_table(splits: Mapping[str, EnergySplit]) -> str:
    """Time-mean energy per component (J) and its share of K_m, one column per run."""
    names = list(splits)
    width = max([22] + [len(n) for n in names])
    head = f"{'component':<38} " + " ".join(f"{n:>{width}}" for n in names)
    lines = [head]

    def row(key: str, label: str) -> str:
        cells = []
        for n in names:
            s = splits[n]
            cells.append(f"{s.means[key]:>11.5g} J {100 * s.shares[key]:>6.2f}%".rjust(width))
        return f"{label:<38} " + " ".join(cells)

    lines.append(row("KE", "K_m = mean 1/2 nu^T M nu"))
    lines.append("along the quasi-velocities zeta = [u, v - Y23 r, r]:")
    for key, label, _ in ZETA_COMPONENTS:
        lines.append(row(key, "  " + label))
    lines.append("for contrast, along nu = [u, v, r]:")
    for key, label, _ in NU_COMPONENTS:
        lines.append(row(key, "  " + label))
    return "\n".join(lines)
