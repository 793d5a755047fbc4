"""Tracking errors shared by every controller: earth-frame (x_E, y_E), heading psi_e, body-frame (17)-(18).

The rotation of (17)-(18) is theta = psi (``heading``: the body frame, the
default and the physically correct reading) or theta = psi pi/180
(``heading_degrees``: the heading taken in degrees where the model has
radians, the reading that the paper's Tables 2-3 are consistent with; see
docs/interpretation.md, addendum). The degrees reading uses psi wrapped to
(-pi, pi], as odometry carries it, so that the node set and the offline
engine agree; theta then jumps by 2 pi^2/180 rad where psi crosses +-pi.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

from iqv_trajectory.reference import Reference
from iqv_vessel_sim.frames import wrap_angle
from iqv_vessel_sim.scalar import scalar

__all__ = [
    "DEG",
    "ERROR_ROTATIONS",
    "REFERENCE_SIGNALS",
    "TRACKING_SIGNALS",
    "PoseErrors",
    "pose_errors",
    "reference_signal_values",
    "rotation_angle",
    "tracking_signal_values",
    "wrap_angle",
]

#: Values of controller.error_rotation (node parameter error_rotation).
ERROR_ROTATIONS = ("heading", "heading_degrees")
DEG = math.pi / 180.0  # rad per degree


def rotation_angle(psi: float, error_rotation: str = "heading") -> float:
    """theta of (17)-(18) (rad): psi, or wrap(psi) pi/180 for the degrees reading."""
    return rotation_theta(psi, error_rotation == "heading_degrees")


@scalar
def rotation_theta(psi: float, degrees: bool) -> float:
    """theta of (17)-(18) (rad): psi, or wrap(psi) pi/180 when ``degrees``."""
    if degrees:
        return wrap_angle(psi) * DEG
    return psi


class PoseErrors(NamedTuple):
    x_E: float  # m, x - x_d (earth, NED)
    y_E: float  # m, y - y_d
    psi_e: float  # rad, psi - psi_d wrapped to (-pi, pi]
    x_e: float  # m, rotated by theta, eq. (17)
    y_e: float  # m, eq. (18)


def pose_errors(x: float, y: float, psi: float, ref: Reference, error_rotation: str = "heading") -> PoseErrors:
    """Errors (17)-(18): x_e = cos(theta) x_E + sin(theta) y_E, y_e = -sin(theta) x_E + cos(theta) y_E."""
    return PoseErrors(*pose_error_values(x, y, psi, ref.x_d, ref.y_d, ref.psi_d, error_rotation == "heading_degrees"))


@scalar
def pose_error_values(
    x: float, y: float, psi: float, x_d: float, y_d: float, psi_d: float, degrees: bool
) -> tuple[float, float, float, float, float]:
    """(x_E, y_E, psi_e, x_e, y_e) of (17)-(18); ``degrees``: rotated by wrap(psi) pi/180."""
    return pose_error_values_at(x, y, psi, math.cos(psi), math.sin(psi), x_d, y_d, psi_d, degrees)


@scalar
def pose_error_values_at(
    x: float,
    y: float,
    psi: float,
    cos_psi: float,
    sin_psi: float,
    x_d: float,
    y_d: float,
    psi_d: float,
    degrees: bool,
) -> tuple[float, float, float, float, float]:
    """pose_error_values with cos(psi) and sin(psi) given, for a caller that has them already (the batch
    kernel shares them with the plant's first rk3 stage); the degrees reading makes its own of theta."""
    x_E = x - x_d
    y_E = y - y_d
    if degrees:
        theta = rotation_theta(psi, True)
        c, s = math.cos(theta), math.sin(theta)
    else:
        c, s = cos_psi, sin_psi
    return x_E, y_E, wrap_angle(psi - psi_d), c * x_E + s * y_E, -s * x_E + c * y_E


#: What every controller sample records of its tracking, in order: the pose errors (17)-(18) (m, m, rad,
#: m, m) and the command (N, N m); controller/internals and the offline series both carry them.
TRACKING_SIGNALS = ("x_E", "y_E", "psi_e", "x_e", "y_e", "tau_u", "tau_r")
#: What every controller sample records of its reference, in order (m, m, rad, m/s, rad/s).
REFERENCE_SIGNALS = ("x_d", "y_d", "psi_d", "u_d", "r_d")


def tracking_signal_values(out: Any) -> tuple[float, float, float, float, float, float, float]:
    """The TRACKING_SIGNALS of a controller's output (its ``errors`` start with the PoseErrors fields)."""
    e = out.errors
    return (e.x_E, e.y_E, e.psi_e, e.x_e, e.y_e, out.tau_u, out.tau_r)


def reference_signal_values(ref: Reference) -> tuple[float, float, float, float, float]:
    """The REFERENCE_SIGNALS of a reference sample."""
    return (ref.x_d, ref.y_d, ref.psi_d, ref.u_d, ref.r_d)
