"""Frame conventions at the ROS boundary: NED/FRD (the numerics) <-> ENU/FLU (REP-103/105).

Pure Python, no rclpy: the one home of every frame conversion of the node set.

Numerics (the paper, Fossen): earth frame NED (x north, y east, z down), body
frame FRD (x forward, y starboard, z down); yaw psi about the down axis,
positive clockwise seen from above.

ROS default (REP-103/REP-105): world ENU (``odom``/``map``: x east, y north,
z up), body FLU (``base_link``: x forward, y port, z up); yaw about the up
axis, positive counter-clockwise.

NED variants (draft REP-156): ``odom_ned``/``map_ned`` and ``base_link_frd``.

Exactness: positions, velocities and forces convert by swaps and negations
(exact in floating point). Yaw converts by psi_enu = pi/2 - psi_ned (one
rounding), and every yaw <-> quaternion conversion rounds too (~1 ulp).

A frame id's convention is read from its name: a world frame id ending in
``_ned`` is NED, any other is ENU; a body frame id ending in ``_frd`` is FRD,
any other FLU (a tf prefix such as ``boat1/odom_ned`` is fine). The empty id
counts as the default (ENU/FLU).
"""

from __future__ import annotations

import math
from typing import NamedTuple

from iqv_vessel_sim.scalar import scalar

ENU = "enu"
NED = "ned"
CONVENTIONS = (ENU, NED)

#: Default frame ids of each convention (REP-105 / draft REP-156).
DEFAULT_WORLD_FRAME = {ENU: "odom", NED: "odom_ned"}
DEFAULT_MAP_FRAME = {ENU: "map", NED: "map_ned"}
DEFAULT_BODY_FRAME = {ENU: "base_link", NED: "base_link_frd"}

HALF_PI = 0.5 * math.pi


# ---------------------------------------------------------------------------
# Frame ids
# ---------------------------------------------------------------------------
def _leaf(frame_id: str) -> str:
    return frame_id.strip().lstrip("/").rsplit("/", 1)[-1]


def world_convention(frame_id: str) -> str:
    """'ned' for a world frame id like ``odom_ned``/``map_ned``, else 'enu'."""
    return NED if _leaf(frame_id).endswith("_ned") else ENU


def body_convention(frame_id: str) -> str:
    """'ned' (body FRD) for a body frame id like ``base_link_frd``, else 'enu' (FLU)."""
    return NED if _leaf(frame_id).endswith("_frd") else ENU


def check_convention(value: str, name: str = "frame_convention") -> str:
    if value not in CONVENTIONS:
        raise ValueError(f"{name}: expected one of {', '.join(CONVENTIONS)}, got {value!r}")
    return value


def resolve_frame_ids(convention: str, world_frame_id: str = "", body_frame_id: str = "") -> tuple[str, str]:
    """The (world, body) frame ids to emit: the given ones or the convention's defaults.

    A given id must name a frame of the same convention (so that receivers,
    which detect the convention from the id, read it right).
    """
    check_convention(convention)
    world = world_frame_id or DEFAULT_WORLD_FRAME[convention]
    body = body_frame_id or DEFAULT_BODY_FRAME[convention]
    if world_convention(world) != convention:
        raise ValueError(
            f"world_frame_id: {world!r} reads as a {world_convention(world).upper()} frame but "
            f"frame_convention is {convention!r} (NED world frame ids end in '_ned')"
        )
    if body_convention(body) != convention:
        raise ValueError(
            f"body_frame_id: {body!r} reads as a {'FRD' if body_convention(body) == NED else 'FLU'} frame "
            f"but frame_convention is {convention!r} (FRD body frame ids end in '_frd')"
        )
    return world, body


# ---------------------------------------------------------------------------
# Angles and quaternions
# ---------------------------------------------------------------------------
@scalar
def wrap_angle(a: float) -> float:
    """Wrap to (-pi, pi] (rad)."""
    # Python's float % is fmod plus the divisor where the signs differ: the same values as
    # math.fmod followed by the += below, and in numba's nopython subset (math.fmod is not)
    w = (a + math.pi) % (2.0 * math.pi)
    if w <= 0.0:
        w += 2.0 * math.pi
    return w - math.pi


def yaw_ned_to_enu(psi: float) -> float:
    """Heading about the down axis from north -> yaw about the up axis from east (rad)."""
    return wrap_angle(HALF_PI - psi)


def yaw_enu_to_ned(yaw: float) -> float:
    """Yaw about the up axis from east -> heading about the down axis from north (rad)."""
    return wrap_angle(HALF_PI - yaw)


class Quaternion(NamedTuple):
    x: float
    y: float
    z: float
    w: float


def yaw_to_quaternion(yaw: float) -> Quaternion:
    """Rotation about the frame's z axis by ``yaw`` (rad)."""
    h = 0.5 * yaw
    return Quaternion(0.0, 0.0, math.sin(h), math.cos(h))


def quaternion_to_yaw(x: float, y: float, z: float, w: float) -> float:
    """The z-axis (yaw) angle of a quaternion, Z-Y-X Euler convention (rad, (-pi, pi]).

    Works for any unit quaternion (roll and pitch are dropped); raises
    ValueError for a zero or non-finite one.
    """
    n2 = x * x + y * y + z * z + w * w
    if not (n2 > 1e-12 and math.isfinite(n2)):
        raise ValueError(f"quaternion: expected a finite non-zero quaternion, got ({x}, {y}, {z}, {w})")
    return math.atan2(2.0 * (w * z + x * y), (w * w + x * x) - (y * y + z * z))


# ---------------------------------------------------------------------------
# Pose, body twist, body wrench, world vectors
# ---------------------------------------------------------------------------
def world_xy_ned_to(convention: str, x: float, y: float) -> tuple[float, float]:
    """A horizontal world-frame vector (position, velocity, acceleration) from NED."""
    return (y, x) if convention == ENU else (x, y)


def world_xy_to_ned(convention: str, x: float, y: float) -> tuple[float, float]:
    """A horizontal world-frame vector into NED (the swap is its own inverse)."""
    return (y, x) if convention == ENU else (x, y)


def world_z_ned_to(convention: str, z: float) -> float:
    return -z if convention == ENU else z


def yaw_ned_to(convention: str, psi: float) -> float:
    """Heading psi (NED) as the yaw of the given world/body convention pair."""
    return yaw_ned_to_enu(psi) if convention == ENU else psi


def yaw_to_ned(convention: str, yaw: float) -> float:
    return yaw_enu_to_ned(yaw) if convention == ENU else yaw


def yaw_rate_ned_to(convention: str, r: float) -> float:
    """A rate about the body/world z axis: about down (NED/FRD) <-> about up (ENU/FLU)."""
    return -r if convention == ENU else r


yaw_rate_to_ned = yaw_rate_ned_to  # the negation is its own inverse


def pose_ned_to(convention: str, x: float, y: float, psi: float) -> tuple[float, float, float]:
    """(x, y, psi) NED -> (x, y, yaw) in the convention's world frame."""
    wx, wy = world_xy_ned_to(convention, x, y)
    return wx, wy, yaw_ned_to(convention, psi)


def pose_to_ned(convention: str, x: float, y: float, yaw: float) -> tuple[float, float, float]:
    """(x, y, yaw) in the convention's world frame -> (x, y, psi) NED."""
    nx, ny = world_xy_to_ned(convention, x, y)
    return nx, ny, yaw_to_ned(convention, yaw)


def body_twist_frd_to(convention: str, u: float, v: float, r: float) -> tuple[float, float, float]:
    """(u, v, r) body FRD -> (linear.x, linear.y, angular.z) in the convention's body frame."""
    return (u, -v, -r) if convention == ENU else (u, v, r)


def body_twist_to_frd(convention: str, vx: float, vy: float, wz: float) -> tuple[float, float, float]:
    """(linear.x, linear.y, angular.z) in the convention's body frame -> (u, v, r) FRD."""
    return (vx, -vy, -wz) if convention == ENU else (vx, vy, wz)


def body_wrench_frd_to(convention: str, tau_u: float, tau_r: float) -> tuple[float, float]:
    """(tau_u, tau_r) FRD -> (force.x, torque.z) in the convention's body frame."""
    return (tau_u, -tau_r) if convention == ENU else (tau_u, tau_r)


def body_wrench_to_frd(convention: str, fx: float, tz: float) -> tuple[float, float]:
    """(force.x, torque.z) in the convention's body frame -> (tau_u, tau_r) FRD."""
    return (fx, -tz) if convention == ENU else (fx, tz)


def body_lateral_to_frd(convention: str, value: float) -> float:
    """A body y (sway) or z component: negated between FLU and FRD."""
    return -value if convention == ENU else value


def outline_points(length: float, beam: float) -> list[tuple[float, float]]:
    """The closed hull outline in the body frame (m): stern corners, bow shoulders at x = L/4, bow. Symmetric
    about the x axis, so the same points in FLU and FRD (the viewers' vessel marker)."""
    if not (length > 0.0 and beam > 0.0):
        raise ValueError(f"vessel outline: expected length > 0 and beam > 0 (m), got {length!r} x {beam!r}")
    h, b = 0.5 * length, 0.5 * beam
    pts = [(-h, -b), (0.5 * h, -b), (h, 0.0), (0.5 * h, b), (-h, b)]
    return pts + [pts[0]]
