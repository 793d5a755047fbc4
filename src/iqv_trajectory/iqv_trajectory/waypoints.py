"""A C^3 trajectory through timed waypoints: piecewise septic Hermite segments.

Configuration::

    trajectory:
      type: waypoints
      points: [[t0, x0, y0], [t1, x1, y1], ...]   # s, m, m; t strictly increasing, >= 2 points

Construction
------------
Between consecutive waypoints ``t_i < t_{i+1}`` (duration ``h_i``) each
coordinate is a degree-7 polynomial in ``s = (t - t_i) / h_i`` fixed by eight
Hermite conditions: the position, velocity, acceleration and jerk at both
knots. Because neighbouring segments share the four knot values, the path is
C^3 everywhere by construction (the fourth derivative jumps at knots; nothing
downstream uses it), and it passes exactly through every waypoint
(``p(t_i) = p_i`` bit for bit: it is the constant coefficient).

Knot derivatives (per coordinate), with secant slopes ``m_i = (p_{i+1} - p_i) / h_i``:

* first and last waypoint: velocity = acceleration = jerk = 0, so the vessel
  starts and ends at rest (and the hold outside the time span joins C^3);
* interior waypoint ``i``: the derivatives of the parabola through
  ``p_{i-1}, p_i, p_{i+1}`` at ``t_i`` (a three-point rule that reduces to the
  Catmull-Rom central difference for uniform timing)::

      v_i = (h_i m_{i-1} + h_{i-1} m_i) / (h_{i-1} + h_i)
      a_i = 2 (m_i - m_{i-1}) / (h_{i-1} + h_i)
      j_i = 0

  Choosing ``a_i`` from the same parabola (rather than 0) keeps the
  curvature, hence r_d, from being forced to zero at every waypoint; with
  ``a_i = 0`` the turning would bunch up mid-segment (on a six-point
  zig-zag test path the parabola rule gave ~45 % less integrated squared
  jerk and a lower peak r_d than ``a_i = 0``). The rule is local: moving
  waypoint i changes only the segments between waypoints i-2 and i+2. Like
  Catmull-Rom it is not shape preserving: with very uneven timing the path
  can overshoot between waypoints.

Before ``t0`` the trajectory holds the first point, after the last time the
last point (all derivatives zero). There the desired speed is zero and the
reference generator holds the last defined heading.

Note on the ends: approaching a rest point the velocity behaves like
``b3 tau^3 + b4 tau^4`` (``tau = t_end - t``, b3, b4 constant vectors), so
psi_d converges (to the direction of ``b3``) but r_d converges to
``-(b3 x b4) / |b3|^2``, which is generally not zero (likewise at the start);
r_d therefore steps to 0 where the speed drops below the reference's
threshold. That is inherent to any path that stops without being straight at
its stop, and is documented rather than hidden.

Coefficients are computed once at construction; ``sample`` uses plain Python
floats (a bisection and four Horner evaluations per axis). Each segment is
evaluated about its nearer knot (s on the first half, s - 1 on the second), so
the knot values are reproduced exactly from both sides and a segment coming to
rest is evaluated without cancellation.
"""

from __future__ import annotations

from bisect import bisect_right
from collections.abc import Mapping, Sequence
from typing import Any

from iqv_trajectory.path import PathSample, Trajectory
from iqv_vessel_sim.schema import Block, Field
from iqv_vessel_sim.validation import require_vector

#: Inverse of the septic Hermite end-condition matrix: rows give c4..c7 from
#: the residuals (P, V, A, J) of position, h*velocity, h^2*acceleration and
#: h^3*jerk at s = 1 after the cubic part c0..c3 fixed by the s = 0 data.
_SEPTIC_INV = (
    (35.0, -15.0, 2.5, -1.0 / 6.0),
    (-84.0, 39.0, -7.0, 0.5),
    (70.0, -34.0, 6.5, -0.5),
    (-20.0, 10.0, -2.0, 1.0 / 6.0),
)


def septic_hermite(
    h: float,
    p0: float,
    v0: float,
    a0: float,
    j0: float,
    p1: float,
    v1: float,
    a1: float,
    j1: float,
) -> tuple[float, ...]:
    """Coefficients c0..c7 in s in [0, 1] of the septic matching p, v, a, j (per second) at both ends."""
    c0, c1, c2, c3 = p0, v0 * h, 0.5 * a0 * h * h, j0 * h**3 / 6.0
    res = (
        p1 - (c0 + c1 + c2 + c3),
        v1 * h - (c1 + 2.0 * c2 + 3.0 * c3),
        a1 * h * h - (2.0 * c2 + 6.0 * c3),
        j1 * h**3 - 6.0 * c3,
    )
    hi = tuple(sum(k * r for k, r in zip(row, res, strict=True)) for row in _SEPTIC_INV)
    return (c0, c1, c2, c3) + hi


def _about_end(c: tuple[float, ...], h: float, p1: float, v1: float, a1: float, j1: float) -> tuple[float, ...]:
    """The same septic's coefficients in sigma = s - 1 (Taylor shift to s = 1).

    The orders 0..3 are the end data themselves, set exactly, so evaluating near
    s = 1 does not difference large coefficients down to a small result (which
    would make r_d_dot noisy where a segment comes to rest).
    """
    binom = (
        (1,),
        (1, 1),
        (1, 2, 1),
        (1, 3, 3, 1),
        (1, 4, 6, 4, 1),
        (1, 5, 10, 10, 5, 1),
        (1, 6, 15, 20, 15, 6, 1),
        (1, 7, 21, 35, 35, 21, 7, 1),
    )
    hi = tuple(sum(binom[j][k] * c[j] for j in range(k, 8)) for k in range(4, 8))
    return (p1, v1 * h, 0.5 * a1 * h * h, j1 * h**3 / 6.0) + hi


def _knot_derivatives(times: Sequence[float], values: Sequence[float]) -> list[tuple[float, float, float]]:
    """(velocity, acceleration, jerk) at every knot for one coordinate."""
    n = len(times)
    out = [(0.0, 0.0, 0.0)] * n
    for i in range(1, n - 1):
        h0, h1 = times[i] - times[i - 1], times[i + 1] - times[i]
        m0 = (values[i] - values[i - 1]) / h0
        m1 = (values[i + 1] - values[i]) / h1
        out[i] = ((h1 * m0 + h0 * m1) / (h0 + h1), 2.0 * (m1 - m0) / (h0 + h1), 0.0)
    return out


def _eval(c: tuple[float, ...], s: float) -> tuple[float, float, float, float]:
    """q(s), q'(s), q''(s), q'''(s) of the septic with coefficients c (Horner)."""
    c0, c1, c2, c3, c4, c5, c6, c7 = c
    q = c0 + s * (c1 + s * (c2 + s * (c3 + s * (c4 + s * (c5 + s * (c6 + s * c7))))))
    d1 = c1 + s * (2.0 * c2 + s * (3.0 * c3 + s * (4.0 * c4 + s * (5.0 * c5 + s * (6.0 * c6 + s * 7.0 * c7)))))
    d2 = 2.0 * c2 + s * (6.0 * c3 + s * (12.0 * c4 + s * (20.0 * c5 + s * (30.0 * c6 + s * 42.0 * c7))))
    d3 = 6.0 * c3 + s * (24.0 * c4 + s * (60.0 * c5 + s * (120.0 * c6 + s * 210.0 * c7)))
    return q, d1, d2, d3


def validate_points(value: Any, name: str) -> tuple[tuple[float, float, float], ...]:
    """At least two [t, x, y] rows with strictly increasing t."""
    if not isinstance(value, (list, tuple)):
        raise ValueError(f"{name}: expected a list of [t, x, y] waypoints, got {value!r}")
    if len(value) < 2:
        raise ValueError(f"{name}: expected at least 2 waypoints [t, x, y], got {len(value)}")
    rows = tuple(require_vector(row, f"{name}[{i}]", 3) for i, row in enumerate(value))
    for i in range(1, len(rows)):
        if not rows[i][0] > rows[i - 1][0]:
            raise ValueError(
                f"{name}[{i}][0]: times must increase strictly, got {rows[i][0]!r} after {rows[i - 1][0]!r}"
            )
    return rows  # type: ignore[return-value]


class Waypoints:
    """C^3 rest-to-rest path through timed waypoints ``(t, x, y)`` (see the module docstring)."""

    __slots__ = ("points", "times", "_h", "_cx", "_cy", "_ex", "_ey")

    def __init__(self, points: Sequence[Sequence[float]], where: str = "points") -> None:
        self.points = validate_points(points, where)
        self.times = tuple(p[0] for p in self.points)
        xs = [p[1] for p in self.points]
        ys = [p[2] for p in self.points]
        dx = _knot_derivatives(self.times, xs)
        dy = _knot_derivatives(self.times, ys)
        self._h = tuple(self.times[i + 1] - self.times[i] for i in range(len(self.times) - 1))
        self._cx = tuple(septic_hermite(h, xs[i], *dx[i], xs[i + 1], *dx[i + 1]) for i, h in enumerate(self._h))
        self._cy = tuple(septic_hermite(h, ys[i], *dy[i], ys[i + 1], *dy[i + 1]) for i, h in enumerate(self._h))
        # expansions about each segment's end, used on its second half
        self._ex = tuple(
            _about_end(c, h, xs[i + 1], *dx[i + 1]) for i, (c, h) in enumerate(zip(self._cx, self._h, strict=True))
        )
        self._ey = tuple(
            _about_end(c, h, ys[i + 1], *dy[i + 1]) for i, (c, h) in enumerate(zip(self._cy, self._h, strict=True))
        )

    def __repr__(self) -> str:
        return f"Waypoints({[list(p) for p in self.points]!r})"

    def sample(self, t: float) -> PathSample:
        times = self.times
        if t <= times[0]:
            p = self.points[0]
            return PathSample(p[1], p[2], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        if t >= times[-1]:
            p = self.points[-1]
            return PathSample(p[1], p[2], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        i = bisect_right(times, t) - 1
        h = self._h[i]
        s = (t - times[i]) / h
        if s <= 0.5:
            x, x1, x2, x3 = _eval(self._cx[i], s)
            y, y1, y2, y3 = _eval(self._cy[i], s)
        else:
            sigma = (t - times[i + 1]) / h
            x, x1, x2, x3 = _eval(self._ex[i], sigma)
            y, y1, y2, y3 = _eval(self._ey[i], sigma)
        k1 = 1.0 / h
        k2 = k1 * k1
        k3 = k2 * k1
        return PathSample(x, y, x1 * k1, y1 * k1, x2 * k2, y2 * k2, x3 * k3, y3 * k3)


def type_field(name: str, meaning: str) -> Field:
    """The ``type`` key of a trajectory block (required; the registry of types lives in trajectories.py)."""
    return Field("type", name, "", meaning, kind="choice", choices=(name,), required=True)


#: trajectory.type: waypoints.
WAYPOINTS = Block(
    "trajectory (type: waypoints)",
    (
        type_field("waypoints", "C^3 piecewise septic path through timed waypoints, at rest at both ends."),
        Field(
            "points",
            None,
            "s, m, m",
            "Waypoints [[t, x, y], ...] (NED), times strictly increasing.",
            kind="custom",
            check=validate_points,
            allowed="list of >= 2 [t, x, y]",
            required=True,
        ),
    ),
)


def waypoints_from_config(cfg: Mapping[str, Any], where: str) -> Trajectory:
    return Waypoints(WAYPOINTS.validate(cfg, where)["points"], where=f"{where}.points")
