"""A trajectory anchored to the vessel's state at activation: a C^3 join into a path.

Started on a path at full speed, a vessel at rest (or anywhere off the path) is
asked for a step in position and speed at t = 0. ``AnchoredTrajectory`` instead
starts where the vessel is and joins the path smoothly::

    t <  t_start:                  p(t) = p_v + v_v (t - t_start)     (constant velocity, a = j = 0)
    t_start <= t < t_start + T:    per coordinate the septic Hermite from
                                   (p_v, v_v, 0, 0) at t_start to the path's
                                   (p, p', p'', p''') at t_start + T
    t >= t_start + T:              the path itself

with ``p_v`` the vessel's NED position and ``v_v`` its earth-frame velocity
(R(psi) [u, v]^T, eq. (3)) at ``t_start``, and ``T = join_duration``. Position,
velocity, acceleration and jerk are continuous at both ends of the join (C^3,
what the controllers need for r_d_dot); the fourth derivative jumps there, as
at the waypoints of ``iqv_trajectory.waypoints``, whose septic Hermite this
reuses. Before ``t_start`` the reference is the vessel's own constant-velocity
motion, so a preview window that starts a few samples early joins C^3 too.

The join is a polynomial in time, not a shortest path: with a short
``join_duration`` and a path far away it overshoots (the curvature needed grows
like distance / T^2); choose T long enough for the vessel to cover the gap at a
speed it can reach (docs/trajectory.md, "Anchoring at activation").
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from iqv_trajectory.path import PathSample, Trajectory
from iqv_trajectory.waypoints import _about_end, _eval, septic_hermite
from iqv_vessel_sim.validation import require_number, require_vector


class AnchoredTrajectory:
    """``path`` entered from the vessel's ``pose`` and earth-frame ``velocity`` at ``t_start`` (see module doc).

    ``pose`` is (x, y) or (x, y, psi) in NED (m, m, rad; psi is kept as ``heading``
    for the reference's held heading and does not shape the join), ``velocity``
    is (x', y') in NED (m/s), ``t_start`` and ``join_duration`` in seconds of
    the path's time.
    """

    __slots__ = (
        "path",
        "t_start",
        "t_end",
        "join_duration",
        "position",
        "velocity",
        "heading",
        "_cx",
        "_cy",
        "_ex",
        "_ey",
    )

    def __init__(
        self,
        path: Trajectory,
        t_start: float,
        pose: Sequence[float],
        velocity: Sequence[float],
        join_duration: float,
    ) -> None:
        if not callable(getattr(path, "sample", None)):
            raise ValueError(f"path: expected a trajectory with a sample(t) method, got {path!r}")
        self.t_start = require_number(t_start, "t_start")
        self.join_duration = require_number(join_duration, "join_duration", minimum=0.0, exclusive=True)
        if not isinstance(pose, (list, tuple)) or len(pose) not in (2, 3):
            raise ValueError(f"pose: expected (x, y) or (x, y, psi) in m, m, rad, got {pose!r}")
        pose_v = require_vector(pose, "pose", len(pose))
        self.position = (pose_v[0], pose_v[1])
        self.heading = pose_v[2] if len(pose_v) == 3 else None
        self.velocity = require_vector(velocity, "velocity", 2)
        self.path = path
        self.t_end = self.t_start + self.join_duration
        if not math.isfinite(self.t_end):
            raise ValueError(
                f"join_duration: t_start + join_duration overflows ({self.t_start!r} + {self.join_duration!r})"
            )
        end = path.sample(self.t_end)
        if not all(math.isfinite(v) for v in end):
            raise ValueError(f"path: non-finite sample at the end of the join t = {self.t_end!r} s: {end!r}")
        h = self.join_duration
        (x0, y0), (vx0, vy0) = self.position, self.velocity
        self._cx = septic_hermite(h, x0, vx0, 0.0, 0.0, end.x, end.x1, end.x2, end.x3)
        self._cy = septic_hermite(h, y0, vy0, 0.0, 0.0, end.y, end.y1, end.y2, end.y3)
        # about the join's end for its second half: the path's values are reproduced exactly there
        self._ex = _about_end(self._cx, h, end.x, end.x1, end.x2, end.x3)
        self._ey = _about_end(self._cy, h, end.y, end.y1, end.y2, end.y3)

    def __repr__(self) -> str:
        return (
            f"AnchoredTrajectory({self.path!r}, t_start={self.t_start!r}, pose={self.position!r}, "
            f"velocity={self.velocity!r}, join_duration={self.join_duration!r})"
        )

    def sample(self, t: float) -> PathSample:
        if t >= self.t_end:
            return self.path.sample(t)
        if t < self.t_start:
            dt = t - self.t_start
            (x0, y0), (vx0, vy0) = self.position, self.velocity
            return PathSample(x0 + vx0 * dt, y0 + vy0 * dt, vx0, vy0, 0.0, 0.0, 0.0, 0.0)
        h = self.join_duration
        s = (t - self.t_start) / h
        if s <= 0.5:
            x, x1, x2, x3 = _eval(self._cx, s)
            y, y1, y2, y3 = _eval(self._cy, s)
        else:
            sigma = (t - self.t_end) / h
            x, x1, x2, x3 = _eval(self._ex, sigma)
            y, y1, y2, y3 = _eval(self._ey, sigma)
        k1 = 1.0 / h
        k2 = k1 * k1
        k3 = k2 * k1
        return PathSample(x, y, x1 * k1, y1 * k1, x2 * k2, y2 * k2, x3 * k3, y3 * k3)
