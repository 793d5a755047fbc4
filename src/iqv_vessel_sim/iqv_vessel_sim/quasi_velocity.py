"""Inertial quasi-velocities (IQV) of the paper, eqs. (4)-(15).

M = Y^-T N Y^-1 with Y = [[1,0,0],[0,1,Y23],[0,0,1]], Y23 = -m23/m22 and
N = diag(m11, m22, m33 - m23^2/m22). The quasi-velocities are
zeta = Y^-1 nu = [u, v - Y23 r, r]  (eqs. 7-9).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from iqv_vessel_sim.model import HullValues, VesselParams, damping_of, kinetic_energy
from iqv_vessel_sim.scalar import scalar


def y_matrix(Y23: float) -> NDArray[np.float64]:
    """Y of eq. (6)."""
    return np.array([[1.0, 0.0, 0.0], [0.0, 1.0, Y23], [0.0, 0.0, 1.0]])


def n_diagonal(p: VesselParams) -> tuple[float, float, float]:
    """(N1, N2, N3) of eq. (6) (kg, kg, kg m^2)."""
    return p.N1, p.N2, p.N3


@scalar
def zeta_from_nu(u: float, v: float, r: float, Y23: float) -> tuple[float, float, float]:
    """zeta = Y^-1 nu, eqs. (7)-(9)."""
    return u, v - Y23 * r, r


def nu_from_zeta(z1: float, z2: float, z3: float, Y23: float) -> tuple[float, float, float]:
    """nu = Y zeta, eq. (5)."""
    return z1, z2 + Y23 * z3, z3


def quasi_forces(p: VesselParams, Y23: float, u: float, v: float, r: float) -> tuple[float, float, float]:
    """(F1, F2, F3) of eqs. (13)-(15), with the parameters of ``p``.

    With the true parameters and Y23 = -m23/m22 these give the exact IQV
    dynamics (10)-(12); with nominal parameters they are the controller's
    F_hat.
    """
    return quasi_forces_of(p.packed, Y23, u, v, r)


@scalar
def quasi_forces_of(P: HullValues, Y23: float, u: float, v: float, r: float) -> tuple[float, float, float]:
    """(F1, F2, F3) of eqs. (13)-(15) over VesselParams.packed."""
    d11, d22, d23, d32, d33 = damping_of(P, u, v, r)
    sway_momentum = P.m22 * v + P.m23 * r
    F1 = sway_momentum * r - d11 * u  # (13)
    F2 = -P.m11 * u * r - (d22 * v + d23 * r)  # (14)
    F3 = (
        -sway_momentum * u + P.m11 * u * v - Y23 * P.m11 * u * r - (Y23 * d22 + d32) * v - (Y23 * d23 + d33) * r
    )  # (15)
    return F1, F2, F3


def kinetic_energy_split(p: VesselParams, u: float, v: float, r: float) -> tuple[float, float, float, float]:
    """Kinetic energy along the quasi-velocities: (1/2 N1 z1^2, 1/2 N2 z2^2, 1/2 N3 z3^2, coupling).

    With Y23 = -m23/m22 the coupling share is zero to rounding: the split is
    exact, which is the IQV decomposition's point (1/2 nu^T M nu = 1/2 zeta^T N zeta).
    The coupling term is KE minus the three diagonal shares.
    """
    z1, z2, z3 = zeta_from_nu(u, v, r, p.Y23)
    e1 = 0.5 * p.N1 * z1 * z1
    e2 = 0.5 * p.N2 * z2 * z2
    e3 = 0.5 * p.N3 * z3 * z3
    return e1, e2, e3, kinetic_energy(p, u, v, r) - e1 - e2 - e3
