"""AnchoredTrajectory: the C^3 join from the vessel's state at activation into a path."""

from __future__ import annotations

import math
from typing import Any

import pytest

from iqv_trajectory.anchor import AnchoredTrajectory
from iqv_trajectory.path import PathSample
from iqv_trajectory.trajectories import trajectory_from_config

CONFIGS: dict[str, dict[str, Any]] = {
    "linear": {"type": "linear", "start": [1.0, -2.0], "velocity": [0.4, -0.3]},
    "cycloid": {"type": "cycloid"},
    "circle": {"type": "circle", "radius": 8.0, "omega": -0.07, "center": [1.0, 2.0], "phase": 0.3},
    "waypoints": {"type": "waypoints", "points": [[0.0, 0.0, 0.0], [20.0, 10.0, 0.0], [40.0, 10.0, 10.0]]},
}
T_START = 3.7  # s, off any sample grid
JOIN = 10.0  # s
POSE = (-6.0, 4.5, 2.0)  # m, m, rad: well off every path above
VELOCITY = (0.3, -0.8)  # m/s, NED
STEP = 1e-3  # s, central differences: truncation ~ (STEP / JOIN)^2 relative, round-off ~ 1e-16 |p| / STEP


def _anchored(name: str) -> AnchoredTrajectory:
    return AnchoredTrajectory(trajectory_from_config(CONFIGS[name], "trajectory"), T_START, POSE, VELOCITY, JOIN)


def _close(a: PathSample, b: PathSample, tol: float) -> None:
    for field, va, vb in zip(PathSample._fields, a, b, strict=True):
        assert va == pytest.approx(vb, abs=tol, rel=0.0), (field, va, vb)


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_the_join_starts_at_the_vessel_with_its_velocity_and_no_acceleration(name: str) -> None:
    s = _anchored(name).sample(T_START)
    _close(s, PathSample(POSE[0], POSE[1], VELOCITY[0], VELOCITY[1], 0.0, 0.0, 0.0, 0.0), 1e-9)


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_c3_at_both_ends_of_the_join(name: str) -> None:
    """Values and the first three derivatives agree from both sides of t_start and t_start + T."""
    a = _anchored(name)
    path = a.path
    eps = 1e-9
    # at the start: the constant-velocity motion before, the join after
    before, after = a.sample(T_START - eps), a.sample(T_START + eps)
    _close(before, after, 1e-8)
    # at the end: the join just before, the path itself at and after
    end = T_START + JOIN
    _close(a.sample(end), path.sample(end), 0.0)
    _close(a.sample(math.nextafter(end, -math.inf)), path.sample(end), 1e-9)
    _close(a.sample(end - eps), path.sample(end - eps), 1e-8)


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_derivatives_inside_the_join_match_finite_differences(name: str) -> None:
    a = _anchored(name)
    for frac in (0.05, 0.31, 0.5, 0.62, 0.97):
        t = T_START + frac * JOIN
        lo, mid, hi = a.sample(t - STEP), a.sample(t), a.sample(t + STEP)
        for k in range(3):  # derivative k+1 from derivative k
            for axis in range(2):
                f_lo, f_hi = lo[2 * k + axis], hi[2 * k + axis]
                fd = (f_hi - f_lo) / (2.0 * STEP)
                exact = mid[2 * (k + 1) + axis]
                assert fd == pytest.approx(exact, abs=1e-6 * (1.0 + abs(exact))), (name, frac, k, axis)


def test_the_join_actually_moves_from_the_vessel_to_the_path() -> None:
    """Guards the tests above against a join that is the path all along: mid-way it is neither."""
    a = _anchored("linear")
    mid = T_START + 0.5 * JOIN
    s, p = a.sample(mid), a.path.sample(mid)
    assert math.hypot(s.x - p.x, s.y - p.y) > 1.0
    assert math.hypot(s.x - POSE[0], s.y - POSE[1]) > 1.0


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_identity_after_the_join(name: str) -> None:
    a = _anchored(name)
    for t in (T_START + JOIN, T_START + JOIN + 0.013, 40.0, 123.4):
        assert a.sample(t) == a.path.sample(t)


def test_before_the_start_the_vessel_moves_at_constant_velocity() -> None:
    a = _anchored("circle")
    s = a.sample(T_START - 0.5)
    _close(
        s, PathSample(POSE[0] - 0.5 * VELOCITY[0], POSE[1] - 0.5 * VELOCITY[1], *VELOCITY, 0.0, 0.0, 0.0, 0.0), 1e-12
    )


def test_heading_is_kept_and_optional() -> None:
    path = trajectory_from_config(CONFIGS["linear"], "trajectory")
    assert AnchoredTrajectory(path, 0.0, POSE, VELOCITY, JOIN).heading == POSE[2]
    assert AnchoredTrajectory(path, 0.0, POSE[:2], VELOCITY, JOIN).heading is None


class _NanPath:
    def sample(self, t: float) -> PathSample:
        return PathSample(float("nan"), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"path": object()}, r"^path: expected a trajectory"),
        ({"path": _NanPath()}, r"^path: non-finite sample"),
        ({"t_start": float("nan")}, r"^t_start: expected a finite number"),
        ({"t_start": "0"}, r"^t_start: expected a number"),
        ({"pose": (1.0,)}, r"^pose: expected \(x, y\) or \(x, y, psi\)"),
        ({"pose": "ab"}, r"^pose: expected"),
        ({"pose": (1.0, float("inf"))}, r"^pose\[1\]: expected a finite number"),
        ({"velocity": (1.0, 2.0, 3.0)}, r"^velocity: expected a list of 2 numbers"),
        ({"velocity": (float("nan"), 0.0)}, r"^velocity\[0\]: expected a finite number"),
        ({"join_duration": 0.0}, r"^join_duration: expected"),
        ({"join_duration": -1.0}, r"^join_duration: expected"),
        ({"join_duration": float("inf")}, r"^join_duration: expected a finite number"),
        ({"t_start": 1e308, "join_duration": 1e308}, r"^join_duration: t_start \+ join_duration overflows"),
    ],
)
def test_bad_inputs_name_the_field(kwargs: dict[str, Any], match: str) -> None:
    args: dict[str, Any] = {
        "path": trajectory_from_config(CONFIGS["linear"], "trajectory"),
        "t_start": 0.0,
        "pose": POSE,
        "velocity": VELOCITY,
        "join_duration": JOIN,
    }
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        AnchoredTrajectory(**args)
