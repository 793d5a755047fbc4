"""Message <-> numerics (ros_conversions), the reference reconstruction and the metric series."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("nav_msgs.msg")

from iqv_controller.runtime import COMMON_INTERNALS, reference_from_point
from iqv_metrics.evaluation.series import build_series
from iqv_trajectory.reference import ReferenceGenerator
from iqv_trajectory.trajectories import Circle, Cycloid, Linear
from iqv_trajectory.trajectory_node import point_from_reference
from iqv_vessel_sim import frames
from iqv_vessel_sim.ros import conversions as conv

STATE = (3.5, -12.25, 2.9, 0.61, -0.07, 0.021)  # x, y, psi, u, v, r (NED/FRD)


@pytest.mark.parametrize("convention", frames.CONVENTIONS)
def test_odometry_round_trip(convention):
    world, body = frames.resolve_frame_ids(convention)
    msg = conv.fill_odometry(conv.new_odometry(world, body), 123_030_000_000, convention, *STATE)
    o = conv.decode_odometry(msg)
    assert o.stamp_ns == 123_030_000_000
    assert (o.x, o.y, o.u, o.v, o.r) == (STATE[0], STATE[1], STATE[3], STATE[4], STATE[5])  # exact
    assert o.psi == pytest.approx(STATE[2], abs=1e-15)


def test_odometry_enu_semantics():
    msg = conv.fill_odometry(conv.new_odometry("odom", "base_link"), 0, "enu", *STATE)
    p = msg.pose.pose
    assert (p.position.x, p.position.y) == (STATE[1], STATE[0])  # east, north
    assert frames.quaternion_to_yaw(
        p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w
    ) == pytest.approx(math.pi / 2 - STATE[2])
    tw = msg.twist.twist
    assert (tw.linear.x, tw.linear.y, tw.angular.z) == (STATE[3], -STATE[4], -STATE[5])


def test_odometry_read_by_its_frame_ids():
    """A message in NED frames decodes the same, whatever the receiver's own convention."""
    ned = conv.fill_odometry(conv.new_odometry("odom_ned", "base_link_frd"), 5, "ned", *STATE)
    enu = conv.fill_odometry(conv.new_odometry("odom", "base_link"), 5, "enu", *STATE)
    a, b = conv.decode_odometry(ned), conv.decode_odometry(enu)
    assert a[:2] == b[:2] and a[4:] == b[4:]
    assert a.psi == pytest.approx(b.psi, abs=1e-15)


def test_odometry_rejects_nonfinite_and_mixed_frames():
    msg = conv.fill_odometry(conv.new_odometry("odom", "base_link"), 0, "enu", *STATE)
    msg.twist.twist.linear.x = math.nan
    with pytest.raises(ValueError, match="non-finite"):
        conv.decode_odometry(msg)
    msg = conv.fill_odometry(conv.new_odometry("odom", "base_link"), 0, "enu", *STATE)
    msg.pose.pose.position.y = math.inf
    with pytest.raises(ValueError, match="non-finite"):
        conv.decode_odometry(msg)
    mixed = conv.fill_odometry(conv.new_odometry("odom_ned", "base_link"), 0, "ned", *STATE)
    with pytest.raises(ValueError, match="mix"):
        conv.decode_odometry(mixed)


@pytest.mark.parametrize("convention", frames.CONVENTIONS)
def test_wrench_round_trip(convention):
    _, body = frames.resolve_frame_ids(convention)
    msg = conv.fill_wrench(conv.new_wrench(body), 42, convention, 131.5, -2.25)
    assert msg.wrench.torque.z == (-2.25 if convention == "ned" else 2.25)
    w = conv.decode_wrench(msg)
    assert (w.stamp_ns, w.tau_u, w.tau_r) == (42, 131.5, -2.25)
    msg.wrench.force.x = math.nan
    with pytest.raises(ValueError):
        conv.decode_wrench(msg)


def test_stamps_are_exact_integers():
    m = conv.make_clock(16667 * 30_000_000)
    assert (m.clock.sec, m.clock.nanosec) == (500, 10_000_000)
    assert conv.stamp_ns(m.clock) == 16667 * 30_000_000
    assert conv.seconds_to_ns(0.03) == 30_000_000


def _points(traj, n=40, dt_ns=30_000_000, dt=0.03, heading=0.0):
    gen = ReferenceGenerator(traj, initial_heading=heading)
    refs = [gen(j * dt) for j in range(n)]
    return refs, [point_from_reference(j * dt_ns, r) for j, r in enumerate(refs)]


@pytest.mark.parametrize("convention", frames.CONVENTIONS)
@pytest.mark.parametrize("traj", [Cycloid(), Linear(), Circle(radius=5.0, omega=0.1)])
def test_reference_window_reconstructs_generator_bit_for_bit(convention, traj):
    refs, points = _points(traj)
    world, _ = frames.resolve_frame_ids(convention)
    window = conv.ReferenceWindow(conv.encode_reference_window(points, convention, world))
    assert window.convention == convention
    for j, ref in enumerate(refs):
        p = window.exact(j * 30_000_000)
        assert p is not None
        got = reference_from_point(p, j * 0.03)
        # every number the IQV controller uses is the generator's, exactly (NED and ENU: swaps only)
        assert (got.x_d, got.y_d, got.psi_d, got.u_d, got.u_d_dot, got.r_d, got.r_d_dot) == (
            ref.x_d,
            ref.y_d,
            ref.psi_d,
            ref.u_d,
            ref.u_d_dot,
            ref.r_d,
            ref.r_d_dot,
        )
        assert (got.path.x1, got.path.y1, got.path.x2, got.path.y2) == (
            ref.path.x1,
            ref.path.y1,
            ref.path.x2,
            ref.path.y2,
        )
    assert window.exact(7) is None
    assert not window.covers(40 * 30_000_000)


def test_reference_zero_speed_keeps_the_held_heading():
    refs, points = _points(Linear(velocity=(0.0, 0.0)), n=3, heading=0.8)
    window = conv.ReferenceWindow(conv.encode_reference_window(points, "enu", "odom"))
    got = reference_from_point(window.exact(0), 0.0)
    assert got.u_d == 0.0 and got.r_d == 0.0 and got.r_d_dot == 0.0
    assert got.psi_d == pytest.approx(0.8, abs=1e-15)


def test_reference_bracket_interpolates_between_samples():
    refs, points = _points(Cycloid(), n=5)
    window = conv.ReferenceWindow(conv.encode_reference_window(points, "ned", "odom_ned"))
    a, b, f = window.bracket(45_000_000)  # halfway between samples 1 and 2
    assert (a.stamp_ns, b.stamp_ns, f) == (30_000_000, 60_000_000, 0.5)
    assert window.bracket(10 * 30_000_000) is None


def test_reference_rejects_nonfinite_samples():
    _, points = _points(Cycloid(), n=3)
    msg = conv.encode_reference_window(points, "enu", "odom")
    msg.points[1].velocities[0].linear.x = math.nan
    with pytest.raises(ValueError, match="non-finite"):
        conv.ReferenceWindow(msg)


def test_named_scalars_and_diagnostics():
    msg = conv.fill_named_scalars(conv.new_named_scalars(("a", "b")), 9, (1, 2.5))
    assert conv.decode_named_scalars(msg) == {"a": 1.0, "b": 2.5}
    d = conv.decode_diagnostics(conv.make_diagnostics(0, "/sim", "kambara", conv.DIAG_WARN, "running", {"k": 3}))
    assert d["/sim"] == {"k": "3", "level": "1", "message": "running"}


def _ns(stamp_ns):
    return SimpleNamespace(sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000)


def test_series_from_plain_attribute_objects():
    """build_series needs attributes only (as mcap-ros2-support's decoded messages have)."""
    odo, ints, app = [], [], []
    names = list(COMMON_INTERNALS) + ["zeta_1d", "zeta_3d"]
    for k in range(4):
        ns = k * 30_000_000
        q = frames.yaw_to_quaternion(frames.yaw_ned_to_enu(0.1 * k))
        odo.append(
            SimpleNamespace(
                header=SimpleNamespace(stamp=_ns(ns), frame_id="odom"),
                child_frame_id="base_link",
                pose=SimpleNamespace(
                    pose=SimpleNamespace(
                        position=SimpleNamespace(x=2.0 * k, y=1.0 * k, z=0.0),
                        orientation=SimpleNamespace(x=q.x, y=q.y, z=q.z, w=q.w),
                    )
                ),
                twist=SimpleNamespace(
                    twist=SimpleNamespace(
                        linear=SimpleNamespace(x=0.5, y=-0.1, z=0.0), angular=SimpleNamespace(x=0.0, y=0.0, z=0.2)
                    )
                ),
            )
        )
        ints.append(
            SimpleNamespace(header=SimpleNamespace(stamp=_ns(ns)), name=names, position=[float(k)] * len(names))
        )
        if k != 2:
            app.append(
                SimpleNamespace(
                    header=SimpleNamespace(stamp=_ns(ns), frame_id="base_link"),
                    wrench=SimpleNamespace(force=SimpleNamespace(x=10.0 * k), torque=SimpleNamespace(z=-1.0)),
                )
            )
    ints.append(ints[0])  # a duplicate stamp (re-published t_0) is kept once
    res = build_series(odo, ints, app)
    s = res.series
    assert list(s["t"]) == [0.0, 0.03, 0.06, 0.09]
    assert list(s["x"]) == [0.0, 1.0, 2.0, 3.0] and list(s["y"]) == [0.0, 2.0, 4.0, 6.0]  # ENU -> NED
    assert np.allclose(s["psi"], [0.0, 0.1, 0.2, 0.3], atol=1e-15)
    assert list(s["v"]) == [0.1] * 4 and list(s["r"]) == [-0.2] * 4
    assert list(s["tau_r_applied"]) == [1.0, 1.0, 2.0, 1.0]  # k = 2 falls back to the command tau_r
    assert res.duplicates == 1
    assert res.missing["wrench_applied"] == [60_000_000]
    assert res.check_grid(0.03, 4) == [4]
