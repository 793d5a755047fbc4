"""The derived reference of Section 4.1: psi_d (16), u_d, r_d and their derivatives.

    psi_d = atan2(y_d', x_d')                      (16)
    u_d   = sqrt(x_d'^2 + y_d'^2)
    r_d   = (x_d' y_d'' - y_d' x_d'') / u_d^2
    u_d'  = (x_d' x_d'' + y_d' y_d'') / u_d
    r_d'  = d/dt r_d  (analytic, needs the third derivative)

Where the desired speed is (numerically) zero psi_d is undefined: the
generator then holds the last defined heading (or ``initial_heading`` before
any) and reports u_d = u_d' = r_d = r_d' = 0.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from iqv_trajectory.trajectories import PathSample, Trajectory
from iqv_vessel_sim.scalar import scalar

#: Below this desired speed (m/s) the heading is held.
SPEED_EPSILON = 1e-9


class Reference(NamedTuple):
    t: float  # s
    x_d: float  # m
    y_d: float  # m
    psi_d: float  # rad, in (-pi, pi]
    u_d: float  # m/s
    u_d_dot: float  # m/s^2
    r_d: float  # rad/s
    r_d_dot: float  # rad/s^2
    path: PathSample  # the position derivatives (CL controller)


def derive_reference(t: float, p: PathSample, held_heading: float = 0.0) -> Reference:
    """The reference at time t from a path sample (pure, no state)."""
    psi_d, u_d, u_d_dot, r_d, r_d_dot = reference_values(p.x1, p.y1, p.x2, p.y2, p.x3, p.y3, held_heading)
    return Reference(t, p.x, p.y, psi_d, u_d, u_d_dot, r_d, r_d_dot, p)


@scalar
def reference_values(
    x1: float, y1: float, x2: float, y2: float, x3: float, y3: float, held_heading: float
) -> tuple[float, float, float, float, float]:
    """(psi_d, u_d, u_d', r_d, r_d') from the path's derivatives (16); held heading and zeros at rest."""
    speed_sq = x1 * x1 + y1 * y1
    u_d = math.sqrt(speed_sq)
    if u_d < SPEED_EPSILON:
        return held_heading, 0.0, 0.0, 0.0, 0.0
    psi_d = math.atan2(y1, x1)
    cross = x1 * y2 - y1 * x2  # x' y'' - y' x''
    dot = x1 * x2 + y1 * y2  # x' x'' + y' y''
    cross_dot = x1 * y3 - y1 * x3
    r_d = cross / speed_sq
    r_d_dot = (cross_dot * speed_sq - 2.0 * cross * dot) / (speed_sq * speed_sq)
    return psi_d, u_d, dot / u_d, r_d, r_d_dot


class ReferenceGenerator:
    """Evaluates a trajectory's reference, holding the heading where speed is zero."""

    def __init__(self, trajectory: Trajectory, initial_heading: float = 0.0) -> None:
        self.trajectory = trajectory
        self._held_heading = initial_heading

    def __call__(self, t: float) -> Reference:
        ref = derive_reference(t, self.trajectory.sample(t), self._held_heading)
        self._held_heading = ref.psi_d
        return ref
