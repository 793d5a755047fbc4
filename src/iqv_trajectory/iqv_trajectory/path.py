"""The common currency of the trajectory package: a path sample and the trajectory protocol.

A ``PathSample`` holds the desired position (m) and its first three time
derivatives (m/s, m/s^2, m/s^3) in the earth (NED) frame; the controllers need
the third derivative for r_d_dot (docs/interpretation.md).
"""

from __future__ import annotations

from typing import NamedTuple, Protocol


class PathSample(NamedTuple):
    x: float
    y: float
    x1: float  # dx/dt
    y1: float
    x2: float  # d2x/dt2
    y2: float
    x3: float  # d3x/dt3
    y3: float


class Trajectory(Protocol):
    def sample(self, t: float) -> PathSample: ...
