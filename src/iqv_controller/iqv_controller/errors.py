"""Tracking errors shared by every controller: earth-frame (x_E, y_E), heading psi_e, body-frame (17)-(18)."""
from __future__ import annotations

import math
from typing import NamedTuple

from iqv_trajectory.reference import Reference
from iqv_vessel_sim.frames import wrap_angle

__all__ = ["PoseErrors", "pose_errors", "wrap_angle"]


class PoseErrors(NamedTuple):
    x_E: float  # m, x - x_d (earth, NED)
    y_E: float  # m, y - y_d
    psi_e: float  # rad, psi - psi_d wrapped to (-pi, pi]
    x_e: float  # m, body frame, eq. (17)
    y_e: float  # m, eq. (18)


def pose_errors(x: float, y: float, psi: float, ref: Reference) -> PoseErrors:
    x_E = x - ref.x_d
    y_E = y - ref.y_d
    c, s = math.cos(psi), math.sin(psi)
    return PoseErrors(x_E, y_E, wrap_angle(psi - ref.psi_d), c * x_E + s * y_E, -s * x_E + c * y_E)
