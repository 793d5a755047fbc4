"""NED/FRD <-> ENU/FLU conversions (pure), against rotation matrices built independently."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from iqv_vessel_sim import frames

# NED -> ENU world axes (x_enu = y_ned, y_enu = x_ned, z_enu = -z_ned); FRD -> FLU body axes.
C_ENU_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
B_FLU_FRD = np.diag([1.0, -1.0, -1.0])


def rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def quat_matrix(x: float, y: float, z: float, w: float) -> np.ndarray:
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


ANGLES = [0.0, 0.3, -0.3, 1.0, math.pi / 2, -math.pi / 2, 2.5, -2.5, math.pi, 3.1, -3.1] + [
    random.Random(7).uniform(-math.pi, math.pi) for _ in range(20)
]


def test_compass_points():
    # heading north in NED is yaw +90 deg in ENU (facing +y = north); east is yaw 0
    assert frames.yaw_ned_to_enu(0.0) == pytest.approx(math.pi / 2)
    assert frames.yaw_ned_to_enu(math.pi / 2) == pytest.approx(0.0, abs=1e-15)
    assert frames.yaw_ned_to_enu(math.pi) == pytest.approx(-math.pi / 2)
    assert frames.yaw_ned_to_enu(-math.pi / 2) == pytest.approx(math.pi)


@pytest.mark.parametrize("psi", ANGLES)
def test_yaw_matches_rotation_matrices(psi):
    """R_enu_flu = C R_ned_frd(psi) B^T is a yaw about up by yaw_ned_to_enu(psi)."""
    r_enu_flu = C_ENU_NED @ rz(psi) @ B_FLU_FRD.T
    yaw = math.atan2(r_enu_flu[1, 0], r_enu_flu[0, 0])
    assert np.allclose(r_enu_flu, rz(yaw), atol=1e-15)
    assert frames.wrap_angle(frames.yaw_ned_to_enu(psi) - yaw) == pytest.approx(0.0, abs=1e-15)


@pytest.mark.parametrize("psi", ANGLES)
def test_yaw_round_trips(psi):
    back = frames.yaw_enu_to_ned(frames.yaw_ned_to_enu(psi))
    assert frames.wrap_angle(back - psi) == pytest.approx(0.0, abs=1e-15)
    yaw = frames.yaw_ned_to_enu(psi)
    assert frames.wrap_angle(frames.yaw_ned_to_enu(frames.yaw_enu_to_ned(yaw)) - yaw) == pytest.approx(0.0, abs=1e-15)
    assert -math.pi < frames.yaw_ned_to_enu(psi) <= math.pi


@pytest.mark.parametrize("yaw", ANGLES)
def test_quaternion_round_trip_and_matrix(yaw):
    q = frames.yaw_to_quaternion(yaw)
    assert np.allclose(quat_matrix(q.x, q.y, q.z, q.w), rz(yaw), atol=1e-15)
    assert frames.wrap_angle(frames.quaternion_to_yaw(*q) - yaw) == pytest.approx(0.0, abs=1e-15)
    # the negated quaternion is the same rotation
    assert frames.wrap_angle(frames.quaternion_to_yaw(-q.x, -q.y, -q.z, -q.w) - yaw) == pytest.approx(0.0, abs=1e-15)


def test_quaternion_to_yaw_ignores_roll_pitch_and_scale():
    # yaw 0.7, pitch 0.1, roll -0.2 (Z-Y-X): the yaw is read back
    cy, sy = math.cos(0.35), math.sin(0.35)
    cp, sp = math.cos(0.05), math.sin(0.05)
    cr, sr = math.cos(-0.1), math.sin(-0.1)
    w = cr * cp * cy + sr * sp * sy
    x = sr * cp * cy - cr * sp * sy
    y = cr * sp * cy + sr * cp * sy
    z = cr * cp * sy - sr * sp * cy
    assert frames.quaternion_to_yaw(x, y, z, w) == pytest.approx(0.7, abs=1e-12)
    assert frames.quaternion_to_yaw(2 * x, 2 * y, 2 * z, 2 * w) == pytest.approx(0.7, abs=1e-12)


@pytest.mark.parametrize("bad", [(0.0, 0.0, 0.0, 0.0), (math.nan, 0.0, 0.0, 1.0), (0.0, 0.0, math.inf, 1.0)])
def test_quaternion_to_yaw_rejects_bad(bad):
    with pytest.raises(ValueError, match="quaternion"):
        frames.quaternion_to_yaw(*bad)


@pytest.mark.parametrize("psi", ANGLES[:8])
def test_twist_wrench_and_world_velocity_consistent(psi):
    """The same physical motion in both conventions: body twist via B, world velocity via C."""
    u, v, r = 0.7, -0.2, 0.05
    vx, vy, wz = frames.body_twist_frd_to(frames.ENU, u, v, r)
    lin = B_FLU_FRD @ np.array([u, v, 0.0])
    ang = B_FLU_FRD @ np.array([0.0, 0.0, r])
    assert (vx, vy, wz) == (lin[0], lin[1], ang[2])  # exact: negations only
    # world velocity: C (R_ned(psi) nu_frd) == R_enu(yaw) nu_flu
    w_ned = rz(psi) @ np.array([u, v, 0.0])
    w_enu = rz(frames.yaw_ned_to_enu(psi)) @ np.array([vx, vy, 0.0])
    assert np.allclose(C_ENU_NED @ w_ned, w_enu, atol=1e-15)
    # wrench: force x unchanged, torque about up = - torque about down
    fx, tz = frames.body_wrench_frd_to(frames.ENU, 120.0, -3.5)
    torque = B_FLU_FRD @ np.array([0.0, 0.0, -3.5])
    assert (fx, tz) == (120.0, torque[2])


@pytest.mark.parametrize("conv", frames.CONVENTIONS)
def test_exact_round_trips(conv):
    rng = random.Random(3)
    for _ in range(200):
        x, y, a, b = (rng.uniform(-1e3, 1e3) for _ in range(4))
        assert frames.world_xy_to_ned(conv, *frames.world_xy_ned_to(conv, x, y)) == (x, y)
        assert frames.body_twist_to_frd(conv, *frames.body_twist_frd_to(conv, x, y, a)) == (x, y, a)
        assert frames.body_wrench_to_frd(conv, *frames.body_wrench_frd_to(conv, a, b)) == (a, b)
        assert frames.yaw_rate_to_ned(conv, frames.yaw_rate_ned_to(conv, b)) == b
        px, py, _ = frames.pose_to_ned(conv, *frames.pose_ned_to(conv, x, y, 0.4))
        assert (px, py) == (x, y)
    assert frames.world_xy_ned_to(frames.ENU, 1.0, 2.0) == (2.0, 1.0)
    assert frames.world_xy_ned_to(frames.NED, 1.0, 2.0) == (1.0, 2.0)
    assert frames.pose_ned_to(frames.NED, 1.0, 2.0, 0.3) == (1.0, 2.0, 0.3)


@pytest.mark.parametrize(
    "frame_id, world, body",
    [
        ("odom", frames.ENU, frames.ENU),
        ("map", frames.ENU, frames.ENU),
        ("odom_ned", frames.NED, frames.ENU),
        ("map_ned", frames.NED, frames.ENU),
        ("/boat1/odom_ned", frames.NED, frames.ENU),
        ("base_link", frames.ENU, frames.ENU),
        ("base_link_frd", frames.ENU, frames.NED),
        ("boat1/base_link_frd", frames.ENU, frames.NED),
        ("", frames.ENU, frames.ENU),
    ],
)
def test_frame_id_detection(frame_id, world, body):
    assert frames.world_convention(frame_id) == world
    assert frames.body_convention(frame_id) == body


def test_resolve_frame_ids():
    assert frames.resolve_frame_ids("enu") == ("odom", "base_link")
    assert frames.resolve_frame_ids("ned") == ("odom_ned", "base_link_frd")
    assert frames.resolve_frame_ids("ned", "map_ned", "hull_frd") == ("map_ned", "hull_frd")
    with pytest.raises(ValueError, match="world_frame_id"):
        frames.resolve_frame_ids("enu", "odom_ned")
    with pytest.raises(ValueError, match="body_frame_id"):
        frames.resolve_frame_ids("ned", "", "base_link")
    with pytest.raises(ValueError, match="frame_convention"):
        frames.resolve_frame_ids("nwu")


def test_the_hull_outline_is_closed_symmetric_and_spans_length_and_beam() -> None:
    pts = frames.outline_points(2.0, 0.8)
    assert pts[0] == pts[-1] and len(pts) == 6  # a closed line strip: 5 corners and the first again
    xs, ys = [p[0] for p in pts], [p[1] for p in pts]
    assert (min(xs), max(xs), min(ys), max(ys)) == (-1.0, 1.0, -0.4, 0.4)
    assert (1.0, 0.0) in pts  # the bow on the x axis
    assert sorted(pts[:-1]) == sorted((x, -y) for x, y in pts[:-1])  # mirrored in y: the same in FLU and FRD


@pytest.mark.parametrize("length, beam", [(0.0, 0.8), (2.0, -0.1), (math.nan, 0.8), (2.0, math.nan)])
def test_a_hull_outline_without_a_positive_size_is_refused(length: float, beam: float) -> None:
    with pytest.raises(ValueError, match="length > 0 and beam > 0"):
        frames.outline_points(length, beam)
