"""Trajectories (62), (63), circle, figure eight, waypoints and the derived reference."""

from __future__ import annotations

import math
from itertools import pairwise
from typing import Any

import pytest
import yaml

from iqv_trajectory.reference import SPEED_EPSILON, ReferenceGenerator, derive_reference
from iqv_trajectory.trajectories import (
    TRAJECTORY_TYPES,
    Circle,
    Linear,
    PathSample,
    trajectory_from_config,
)
from iqv_trajectory.waypoints import Waypoints, septic_hermite

WAYPOINTS = [
    [0.0, 0.0, 0.0],
    [20.0, 10.0, 0.0],
    [40.0, 10.0, 10.0],
    [55.0, 0.0, 12.0],
    [80.0, -5.0, 0.0],
    [100.0, 0.0, 0.0],
]

CONFIGS: dict[str, dict[str, Any]] = {
    "linear": {"type": "linear", "start": [1.0, -2.0], "velocity": [0.4, -0.3]},
    "cycloid": {"type": "cycloid"},
    "circle": {"type": "circle", "radius": 8.0, "omega": -0.07, "center": [1.0, 2.0], "phase": 0.3},
    "figure_eight": {"type": "figure_eight", "amplitude_x": 12.0, "amplitude_y": 6.0, "omega": 0.04},
    "waypoints": {"type": "waypoints", "points": WAYPOINTS},
}

# generic times inside the motion, away from the waypoint knots (0, 20, 40, 55, 80, 100)
TIMES = (3.1, 13.7, 27.9, 47.3, 61.5, 77.2, 91.9)
STEP = 1e-3  # s, central-difference step: truncation ~ (STEP / time scale)^2, round-off ~ 1e-16 |p| / STEP
REL = 1e-6


def _vec(p: PathSample, k: int) -> tuple[float, ...]:
    return (p.x, p.y, p.x1, p.y1, p.x2, p.y2, p.x3, p.y3)[2 * k : 2 * k + 2]


def _close(analytic: tuple[float, ...], numeric: tuple[float, ...], scale: float, rel: float = REL) -> bool:
    return all(abs(a - n) <= rel * scale + 1e-12 for a, n in zip(analytic, numeric, strict=True))


@pytest.mark.parametrize("name", sorted(CONFIGS))
@pytest.mark.parametrize("k", [1, 2, 3])
def test_derivative_matches_central_difference(name: str, k: int) -> None:
    traj = trajectory_from_config(CONFIGS[name])
    checked_nonzero = False
    for t in TIMES:
        lo, hi = _vec(traj.sample(t - STEP), k - 1), _vec(traj.sample(t + STEP), k - 1)
        fd = tuple((b - a) / (2.0 * STEP) for a, b in zip(lo, hi, strict=True))
        an = _vec(traj.sample(t), k)
        scale = math.hypot(*an)
        checked_nonzero |= scale > 1e-9
        # relative to the derivative's own size: a wrong sign or factor is an O(1) relative error
        assert _close(an, fd, scale), (name, k, t, an, fd)
    if name != "linear" or k == 1:
        assert checked_nonzero, "the check must not be vacuous"


def test_every_type_is_registered() -> None:
    trajectory_from_config(CONFIGS["linear"])
    assert set(CONFIGS) <= set(TRAJECTORY_TYPES)


def test_linear_is_paper_62() -> None:
    traj = trajectory_from_config({"type": "linear"})  # defaults are (62)
    for t in (0.0, 10.0, 123.4, 200.0):
        assert traj.sample(t) == pytest.approx((0.4 * t, 0.2 * t, 0.4, 0.2, 0.0, 0.0, 0.0, 0.0), abs=1e-12)


def test_cycloid_is_paper_63() -> None:
    traj = trajectory_from_config({"type": "cycloid"})  # defaults are (63)
    # t = 0: p = [-3, 10], p' = [0.6, -0.06], p'' = [0.0012, 0], p''' = [0, 0.000024]
    assert traj.sample(0.0) == pytest.approx((-3.0, 10.0, 0.6, -0.06, 0.0012, 0.0, 0.0, 2.4e-5), abs=1e-12)
    # 0.02 t = pi/2: p = [15 pi, 7], p' = [0.66, 0], p'' = [0, 0.0012], p''' = [-0.000024, 0]
    assert traj.sample(25.0 * math.pi) == pytest.approx(
        (15.0 * math.pi, 7.0, 0.66, 0.0, 0.0, 0.0012, -2.4e-5, 0.0), abs=1e-12
    )
    # 0.02 t = pi: p = [30 pi + 3, 10], p' = [0.6, 0.06], p'' = [-0.0012, 0], p''' = [0, -0.000024]
    assert traj.sample(50.0 * math.pi) == pytest.approx(
        (30.0 * math.pi + 3.0, 10.0, 0.6, 0.06, -0.0012, 0.0, 0.0, -2.4e-5), abs=1e-12
    )
    t = 321.0
    x = 0.6 * t - 3.0 * math.cos(0.02 * t)
    y = 10.0 - 3.0 * math.sin(0.02 * t)
    assert traj.sample(t)[:2] == pytest.approx((x, y), abs=1e-12)


def _wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_reference_matches_finite_differences(name: str) -> None:
    traj = trajectory_from_config(CONFIGS[name])
    for t in TIMES:
        ref = derive_reference(t, traj.sample(t))
        lo_p, hi_p = traj.sample(t - STEP), traj.sample(t + STEP)
        p = traj.sample(t)
        assert ref.x_d == p.x and ref.y_d == p.y and ref.path == p
        assert ref.psi_d == pytest.approx(math.atan2(p.y1, p.x1), abs=1e-12)
        assert ref.u_d == pytest.approx(math.hypot(p.x1, p.y1), rel=1e-12)
        psi_fd = _wrap(math.atan2(hi_p.y1, hi_p.x1) - math.atan2(lo_p.y1, lo_p.x1)) / (2.0 * STEP)
        u_fd = (math.hypot(hi_p.x1, hi_p.y1) - math.hypot(lo_p.x1, lo_p.y1)) / (2.0 * STEP)
        r_lo = derive_reference(t - STEP, lo_p).r_d
        r_hi = derive_reference(t + STEP, hi_p).r_d
        r_fd = (r_hi - r_lo) / (2.0 * STEP)
        assert ref.r_d == pytest.approx(psi_fd, rel=1e-5, abs=1e-11), (name, t)
        assert ref.u_d_dot == pytest.approx(u_fd, rel=1e-5, abs=1e-11), (name, t)
        assert ref.r_d_dot == pytest.approx(r_fd, rel=1e-5, abs=1e-11), (name, t)


def test_reference_values_are_not_trivially_zero() -> None:
    """The finite-difference comparison above must exercise nonzero r_d, u_d_dot, r_d_dot."""
    for name in ("cycloid", "figure_eight", "waypoints"):
        traj = trajectory_from_config(CONFIGS[name])
        refs = [derive_reference(t, traj.sample(t)) for t in TIMES]
        assert max(abs(r.r_d) for r in refs) > 1e-4
        assert max(abs(r.u_d_dot) for r in refs) > 1e-4
        assert max(abs(r.r_d_dot) for r in refs) > 1e-6


@pytest.mark.parametrize("omega", [0.05, -0.12])
def test_circle_turn_rate_is_omega(omega: float) -> None:
    R = 7.5
    traj = Circle(radius=R, omega=omega, center=(3.0, -4.0), phase=1.1)
    for t in (0.0, 4.2, 17.0, 55.5):
        ref = derive_reference(t, traj.sample(t))
        assert ref.r_d == pytest.approx(omega, rel=1e-12)
        assert ref.r_d_dot == pytest.approx(0.0, abs=1e-14)
        assert ref.u_d == pytest.approx(R * abs(omega), rel=1e-12)
        assert ref.u_d_dot == pytest.approx(0.0, abs=1e-14)
        # tangent: position angle + pi/2 (omega > 0) or - pi/2 (omega < 0)
        expected = omega * t + 1.1 + math.copysign(math.pi / 2.0, omega)
        assert _wrap(ref.psi_d - expected) == pytest.approx(0.0, abs=1e-12)


def test_zero_speed_linear_holds_initial_heading() -> None:
    gen = ReferenceGenerator(Linear(start=(2.0, 3.0), velocity=(0.0, 0.0)), initial_heading=1.2)
    for t in (0.0, 1.0, 50.0):
        ref = gen(t)
        assert (ref.psi_d, ref.u_d, ref.u_d_dot, ref.r_d, ref.r_d_dot) == (1.2, 0.0, 0.0, 0.0, 0.0)
        assert (ref.x_d, ref.y_d) == (2.0, 3.0)


def test_zero_speed_sample_reports_held_heading() -> None:
    ref = derive_reference(5.0, PathSample(1.0, 2.0, 0.0, 0.0, 0.3, -0.2, 0.1, 0.1), held_heading=-2.5)
    assert (ref.psi_d, ref.u_d, ref.u_d_dot, ref.r_d, ref.r_d_dot) == (-2.5, 0.0, 0.0, 0.0, 0.0)


def test_waypoints_hold_heading_before_start_and_after_end() -> None:
    pts = [[5.0, 0.0, 0.0], [25.0, 10.0, 5.0], [45.0, 10.0, 15.0]]
    traj = Waypoints(pts)
    gen = ReferenceGenerator(traj, initial_heading=0.7)
    dt = 0.03
    last_moving: float | None = None
    for j in range(int(60.0 / dt)):
        t = j * dt
        ref = gen(t)
        if t < 5.0:
            assert (ref.psi_d, ref.u_d, ref.r_d, ref.r_d_dot) == (0.7, 0.0, 0.0, 0.0)
            assert (ref.x_d, ref.y_d) == (0.0, 0.0)
        elif t > 45.0:
            assert ref.u_d == 0.0 and ref.r_d == 0.0 and ref.u_d_dot == 0.0
            assert (ref.x_d, ref.y_d) == (10.0, 15.0)
            assert last_moving is not None and ref.psi_d == last_moving
        if ref.u_d > 0.0:
            last_moving = ref.psi_d
    # the held heading is the direction in which the path arrives, not the initial one
    approach = traj.sample(45.0 - 0.05)
    assert last_moving is not None
    assert last_moving == pytest.approx(math.atan2(approach.y1, approach.x1), abs=1e-3)
    assert abs(_wrap(last_moving - 0.7)) > 0.1


def test_waypoints_pass_through_points_and_hold_outside() -> None:
    traj = trajectory_from_config(CONFIGS["waypoints"])
    for t, x, y in WAYPOINTS:
        p = traj.sample(t)
        assert (p.x, p.y) == (x, y)
    assert traj.sample(-10.0) == (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert traj.sample(1e6) == (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert all(type(v) is float for v in traj.sample(33.3))


def test_waypoints_rest_at_ends() -> None:
    traj = Waypoints(WAYPOINTS)
    for t in (0.0, 100.0):
        assert traj.sample(t)[2:] == (0.0,) * 6
    # inside, the path moves (so the checks above are not met trivially)
    assert math.hypot(*_vec(traj.sample(10.0), 1)) > 0.1


def _knot_and_switch_times() -> list[float]:
    ts = [w[0] for w in WAYPOINTS]
    return ts + [0.5 * (a + b) for a, b in pairwise(ts)]  # mid-segment: where evaluation switches ends


def test_waypoints_c3_continuity() -> None:
    traj = Waypoints(WAYPOINTS)
    delta = 1e-7
    for tk in _knot_and_switch_times():
        left, right = traj.sample(tk - delta), traj.sample(tk + delta)
        for k in range(4):
            # |left - right| ~ 2 delta |p^(k+1)|; a jump would be of the derivative's own size
            scale = max(math.hypot(*_vec(traj.sample(t), k)) for t in (tk - 1.0, tk, tk + 1.0)) + 0.01
            assert _close(_vec(left, k), _vec(right, k), scale, rel=1e-5), (tk, k, left, right)


def test_waypoints_knot_derivatives_are_the_three_point_rule() -> None:
    # uniform timing: Catmull-Rom velocity and the parabola's acceleration
    pts = [[0.0, 0.0, 0.0], [10.0, 4.0, 1.0], [20.0, 6.0, 5.0], [30.0, 5.0, 9.0]]
    traj = Waypoints(pts)
    p = traj.sample(10.0)
    assert (p.x1, p.y1) == pytest.approx(((6.0 - 0.0) / 20.0, (5.0 - 0.0) / 20.0), rel=1e-12)
    assert (p.x2, p.y2) == pytest.approx(((6.0 - 8.0 + 0.0) / 100.0, (5.0 - 2.0 + 0.0) / 100.0), rel=1e-12)
    assert (p.x3, p.y3) == pytest.approx((0.0, 0.0), abs=1e-15)
    # non-uniform timing: derivative of the parabola through the three points
    traj = Waypoints([[0.0, 0.0, 0.0], [10.0, 10.0, 0.0], [40.0, 40.0, 60.0]])
    p = traj.sample(10.0)
    m0, m1 = (1.0, 0.0), (1.0, 2.0)
    assert (p.x1, p.y1) == pytest.approx(
        tuple((30.0 * a + 10.0 * b) / 40.0 for a, b in zip(m0, m1, strict=True)), rel=1e-12
    )
    assert (p.x2, p.y2) == pytest.approx(tuple(2.0 * (b - a) / 40.0 for a, b in zip(m0, m1, strict=True)), abs=1e-15)


def test_two_waypoints_are_the_septic_smoothstep() -> None:
    # rest to rest: q(s) = 35 s^4 - 84 s^5 + 70 s^6 - 20 s^7
    traj = Waypoints([[2.0, 1.0, -1.0], [12.0, 5.0, 2.0]])
    for s in (0.1, 0.25, 0.5, 0.8, 0.95):
        q = 35 * s**4 - 84 * s**5 + 70 * s**6 - 20 * s**7
        dq = 140 * s**3 - 420 * s**4 + 420 * s**5 - 140 * s**6
        p = traj.sample(2.0 + 10.0 * s)
        assert (p.x, p.y) == pytest.approx((1.0 + 4.0 * q, -1.0 + 3.0 * q), rel=1e-12)
        assert (p.x1, p.y1) == pytest.approx((0.4 * dq, 0.3 * dq), rel=1e-12)
    mid = traj.sample(7.0)
    assert (mid.x1, mid.y1) == pytest.approx((0.4 * 35 / 16, 0.3 * 35 / 16), rel=1e-12)


def test_septic_hermite_meets_all_eight_conditions() -> None:
    h = 2.5
    data = (1.0, -0.7, 0.3, -0.11, 4.0, 0.9, -0.45, 0.2)  # p0 v0 a0 j0 p1 v1 a1 j1
    c = septic_hermite(h, *data)

    def deriv(s: float, k: int) -> float:
        total = 0.0
        for n in range(k, 8):
            total += c[n] * math.factorial(n) / math.factorial(n - k) * s ** (n - k)
        return total / h**k

    for s, base in ((0.0, 0), (1.0, 4)):
        for k in range(4):
            assert deriv(s, k) == pytest.approx(data[base + k], rel=1e-12, abs=1e-12), (s, k)


def test_waypoints_r_d_dot_is_clean_near_rest() -> None:
    """Close to the final stop (speed ~1e-8 m/s) r_d_dot still matches d/dt r_d."""
    traj = Waypoints(WAYPOINTS)
    t, step = 100.0 - 0.02, 1e-3
    ref = derive_reference(t, traj.sample(t))
    assert SPEED_EPSILON < ref.u_d < 1e-7
    r_fd = (
        derive_reference(t + step, traj.sample(t + step)).r_d - derive_reference(t - step, traj.sample(t - step)).r_d
    ) / (2.0 * step)
    assert ref.r_d_dot == pytest.approx(r_fd, rel=0.02, abs=1e-6)


def test_waypoints_from_yaml_with_integers() -> None:
    cfg = yaml.safe_load("type: waypoints\npoints: [[0, 0, 0], [10, 5, 0], [20, 5, 5]]\n")
    traj = trajectory_from_config(cfg)
    assert traj.sample(10.0)[:2] == (5.0, 0.0)
    assert all(type(v) is float for v in traj.sample(20.0))


# --- configuration errors -------------------------------------------------------------------------


def test_unknown_trajectory_type() -> None:
    with pytest.raises(ValueError, match=r"^trajectory\.type: expected one of .*waypoints.*'spiral'"):
        trajectory_from_config({"type": "spiral"})


def test_missing_type_and_non_mapping() -> None:
    with pytest.raises(ValueError, match=r"^trajectory\.type: "):
        trajectory_from_config({"points": WAYPOINTS})
    with pytest.raises(ValueError, match=r"^trajectory: expected a mapping"):
        trajectory_from_config([1, 2])  # type: ignore[arg-type]


@pytest.mark.parametrize("kind", sorted(CONFIGS))
def test_unknown_key(kind: str) -> None:
    cfg = dict(CONFIGS[kind], bogus=1)
    with pytest.raises(ValueError, match=r"^scenario\.trajectory\.bogus: unknown key"):
        trajectory_from_config(cfg, where="scenario.trajectory")


def test_waypoints_missing_points() -> None:
    with pytest.raises(ValueError, match=r"^trajectory\.points: required key is missing"):
        trajectory_from_config({"type": "waypoints"})


@pytest.mark.parametrize(
    "points, index",
    [
        ([[0, 0, 0], [5, 1, 1], [5, 2, 2]], 2),  # equal
        ([[0, 0, 0], [5, 1, 1], [3, 2, 2], [9, 0, 0]], 2),  # decreasing
        ([[1, 0, 0], [0.5, 1, 1]], 1),
    ],
)
def test_waypoints_times_must_increase(points: list, index: int) -> None:
    with pytest.raises(ValueError, match=rf"^trajectory\.points\[{index}\]\[0\]: times must increase"):
        trajectory_from_config({"type": "waypoints", "points": points})


@pytest.mark.parametrize("points", [[], [[0.0, 1.0, 2.0]]])
def test_waypoints_too_few_points(points: list) -> None:
    with pytest.raises(ValueError, match=r"^trajectory\.points: expected at least 2 waypoints"):
        trajectory_from_config({"type": "waypoints", "points": points})


@pytest.mark.parametrize(
    "points, pattern",
    [
        (5, r"^trajectory\.points: expected a list"),
        ([[0, 0], [1, 1, 1]], r"^trajectory\.points\[0\]: expected a list of 3 numbers"),
        ([[0, 0, 0], [1, 1, "a"]], r"^trajectory\.points\[1\]\[2\]: expected a number"),
        ([[0, 0, 0], [float("nan"), 1, 1]], r"^trajectory\.points\[1\]\[0\]: expected a finite number"),
    ],
)
def test_waypoints_malformed_points(points: object, pattern: str) -> None:
    with pytest.raises(ValueError, match=pattern):
        trajectory_from_config({"type": "waypoints", "points": points})


def test_waypoints_direct_construction_validates() -> None:
    with pytest.raises(ValueError, match=r"^points\[1\]\[0\]: times must increase"):
        Waypoints([[0.0, 0.0, 0.0], [0.0, 1.0, 1.0]])
