"""Desired planar trajectories p_d(t) = [x_d, y_d] with analytic derivatives.

Every trajectory returns a ``PathSample``: position (m) and its first three
time derivatives (m/s, m/s^2, m/s^3) in the earth (NED) frame. The controllers
need the third derivative for r_d_dot (docs/interpretation.md).

The analytic paths are ``@scalar`` functions of (t, parameters) returning the eight
floats of a PathSample (iqv_vessel_sim.scalar): the classes below and the batch
kernel evaluate the same source. ``ANALYTIC_PATHS`` numbers them for the kernel.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from iqv_trajectory.path import PathSample, Trajectory
from iqv_trajectory.waypoints import WAYPOINTS, type_field, waypoints_from_config
from iqv_vessel_sim.scalar import scalar
from iqv_vessel_sim.schema import Block, Field
from iqv_vessel_sim.validation import require_choice

__all__ = ["PathSample", "Trajectory", "TRAJECTORY_TYPES", "register_trajectory", "trajectory_from_config"]


def _center(default: tuple[float, float], meaning: str = "Centre (x0, y0), NED.") -> Field:
    return Field("center", default, "m", meaning, kind="vector", length=2)


def _omega(default: float, meaning: str = "Angular rate w.") -> Field:
    return Field("omega", default, "rad/s", meaning)


#: The ``trajectory`` block per type: the parameters, their defaults (the classes below take theirs from here).
LINEAR = Block(
    "trajectory (type: linear)",
    (
        type_field("linear", "Straight line p_d = start + velocity t, eq. (62)."),
        Field("start", (0.0, 0.0), "m", "Position at t = 0 (x, y), NED.", kind="vector", length=2),
        Field("velocity", (0.4, 0.2), "m/s", "Constant velocity (x, y), NED.", kind="vector", length=2),
    ),
)
CYCLOID = Block(
    "trajectory (type: cycloid)",
    (
        type_field("cycloid", "p_d = [x0 + a t - R cos(w t), y0 - R sin(w t)], eq. (63)."),
        Field("speed", 0.6, "m/s", "Drift speed a along x."),
        Field("radius", 3.0, "m", "Radius R of the rolling circle.", minimum=0.0),
        _omega(0.02, "Angular rate w of the rolling circle."),
        _center((0.0, 10.0), "(x0, y0), NED."),
    ),
)
CIRCLE = Block(
    "trajectory (type: circle)",
    (
        type_field("circle", "p_d = center + R [cos(w t + phase), sin(w t + phase)]; w > 0 is clockwise from above."),
        Field("radius", 10.0, "m", "Radius R.", minimum=0.0, exclusive_minimum=True),
        _omega(0.05),
        _center((0.0, 0.0)),
        Field("phase", 0.0, "rad", "Angle on the circle at t = 0."),
    ),
)
FIGURE_EIGHT = Block(
    "trajectory (type: figure_eight)",
    (
        type_field("figure_eight", "Lemniscate of Gerono p_d = center + [A sin(w t), B sin(2 w t) / 2]."),
        Field("amplitude_x", 10.0, "m", "A, the half-width along x.", minimum=0.0, exclusive_minimum=True),
        Field(
            "amplitude_y", 10.0, "m", "B (the path spans B/2 either side along y).", minimum=0.0, exclusive_minimum=True
        ),
        _omega(0.03),
        _center((0.0, 0.0)),
    ),
)


@dataclass(frozen=True)
class Linear:
    """p_d = start + velocity t, eq. (62) with start (0, 0), velocity (0.4, 0.2)."""

    start: tuple[float, float] = LINEAR["start"].default  # m
    velocity: tuple[float, float] = LINEAR["velocity"].default  # m/s

    def sample(self, t: float) -> PathSample:
        return PathSample(*linear_path(t, self.start[0], self.start[1], self.velocity[0], self.velocity[1]))

    def path_parameters(self) -> tuple[float, ...]:
        return (self.start[0], self.start[1], self.velocity[0], self.velocity[1])


PathValues = tuple[float, float, float, float, float, float, float, float]


@scalar
def linear_path(t: float, x0: float, y0: float, vx: float, vy: float) -> PathValues:
    """Eq. (62): (x0 + vx t, y0 + vy t) and its derivatives."""
    return x0 + vx * t, y0 + vy * t, vx, vy, 0.0, 0.0, 0.0, 0.0


@dataclass(frozen=True)
class Cycloid:
    """p_d = [x0 + a t - R cos(w t), y0 - R sin(w t)], eq. (63): a=0.6, R=3, w=0.02, y0=10."""

    speed: float = CYCLOID["speed"].default  # a, m/s
    radius: float = CYCLOID["radius"].default  # R, m
    omega: float = CYCLOID["omega"].default  # w, rad/s
    center: tuple[float, float] = CYCLOID["center"].default  # (x0, y0), m

    def sample(self, t: float) -> PathSample:
        return PathSample(*cycloid_path(t, self.speed, self.radius, self.omega, self.center[0], self.center[1]))

    def path_parameters(self) -> tuple[float, ...]:
        return (self.speed, self.radius, self.omega, self.center[0], self.center[1])


@scalar
def cycloid_path(t: float, a: float, R: float, w: float, x0: float, y0: float) -> PathValues:
    """Eq. (63): (x0 + a t - R cos(w t), y0 - R sin(w t)) and its derivatives."""
    c, s = math.cos(w * t), math.sin(w * t)
    Rw, Rw2, Rw3 = R * w, R * w * w, R * w * w * w
    return x0 + a * t - R * c, y0 - R * s, a + Rw * s, -Rw * c, Rw2 * c, Rw2 * s, -Rw3 * s, Rw3 * c


@dataclass(frozen=True)
class Circle:
    """p_d = center + R [cos(w t + phase), sin(w t + phase)]; w > 0 is clockwise seen from above in NED."""

    radius: float = CIRCLE["radius"].default  # m
    omega: float = CIRCLE["omega"].default  # rad/s
    center: tuple[float, float] = CIRCLE["center"].default  # m
    phase: float = CIRCLE["phase"].default  # rad

    def sample(self, t: float) -> PathSample:
        return PathSample(*circle_path(t, self.radius, self.omega, self.center[0], self.center[1], self.phase))

    def path_parameters(self) -> tuple[float, ...]:
        return (self.radius, self.omega, self.center[0], self.center[1], self.phase)


@scalar
def circle_path(t: float, R: float, w: float, x0: float, y0: float, phase: float) -> PathValues:
    """(x0, y0) + R (cos(w t + phase), sin(w t + phase)) and its derivatives."""
    th = w * t + phase
    c, s = math.cos(th), math.sin(th)
    w3 = w**3.0  # pow(w, 3.0) in numba too (w**3 compiles to w*w*w, which can differ by an ulp)
    return x0 + R * c, y0 + R * s, -R * w * s, R * w * c, -R * w * w * c, -R * w * w * s, R * w3 * s, -R * w3 * c


@dataclass(frozen=True)
class FigureEight:
    """Lemniscate of Gerono: p_d = center + [A sin(w t), B sin(2 w t) / 2]."""

    amplitude_x: float = FIGURE_EIGHT["amplitude_x"].default  # A, m
    amplitude_y: float = FIGURE_EIGHT["amplitude_y"].default  # B, m
    omega: float = FIGURE_EIGHT["omega"].default  # rad/s
    center: tuple[float, float] = FIGURE_EIGHT["center"].default  # m

    def sample(self, t: float) -> PathSample:
        return PathSample(
            *figure_eight_path(t, self.amplitude_x, self.amplitude_y, self.omega, self.center[0], self.center[1])
        )

    def path_parameters(self) -> tuple[float, ...]:
        return (self.amplitude_x, self.amplitude_y, self.omega, self.center[0], self.center[1])


@scalar
def figure_eight_path(t: float, A: float, B: float, w: float, x0: float, y0: float) -> PathValues:
    """Lemniscate of Gerono (x0 + A sin(w t), y0 + B sin(2 w t) / 2) and its derivatives."""
    s1, c1 = math.sin(w * t), math.cos(w * t)
    s2, c2 = math.sin(2.0 * w * t), math.cos(2.0 * w * t)
    hb = 0.5 * B
    w3 = w**3.0  # pow(w, 3.0) in numba too (w**3 compiles to w*w*w, which can differ by an ulp)
    return (
        x0 + A * s1,
        y0 + hb * s2,
        A * w * c1,
        hb * 2.0 * w * c2,
        -A * w * w * s1,
        -hb * 4.0 * w * w * s2,
        -A * w3 * c1,
        -hb * 8.0 * w3 * c2,
    )


#: The analytic paths by kernel code: (class, scalar function); parameters from ``path_parameters()``.
ANALYTIC_PATHS = {
    0: (Linear, linear_path),
    1: (Cycloid, cycloid_path),
    2: (Circle, circle_path),
    3: (FigureEight, figure_eight_path),
}


TrajectoryFactory = Callable[[Mapping[str, Any], str], Trajectory]


def _from_block(block: Block, cls: type) -> TrajectoryFactory:
    """A factory validating the type's block and building ``cls`` from its fields (``type`` aside)."""

    def make(cfg: Mapping[str, Any], where: str) -> Trajectory:
        values = block.validate(cfg, where)
        del values["type"]
        return cls(**values)

    return make


#: The blocks of the built-in types, for the docs tables.
TRAJECTORY_BLOCKS: dict[str, Block] = {
    "linear": LINEAR,
    "cycloid": CYCLOID,
    "circle": CIRCLE,
    "figure_eight": FIGURE_EIGHT,
    "waypoints": WAYPOINTS,
}


TRAJECTORY_TYPES: dict[str, TrajectoryFactory] = {
    "linear": _from_block(LINEAR, Linear),
    "cycloid": _from_block(CYCLOID, Cycloid),
    "circle": _from_block(CIRCLE, Circle),
    "figure_eight": _from_block(FIGURE_EIGHT, FigureEight),
    "waypoints": waypoints_from_config,
}


def register_trajectory(name: str, factory: TrajectoryFactory) -> None:
    TRAJECTORY_TYPES[name] = factory


def trajectory_from_config(cfg: Mapping[str, Any], where: str = "trajectory") -> Trajectory:
    """Build a trajectory from its configuration block (``type`` plus its parameters)."""
    if not isinstance(cfg, Mapping):
        raise ValueError(f"{where}: expected a mapping with a type")
    kind = require_choice(cfg.get("type"), f"{where}.type", tuple(TRAJECTORY_TYPES))
    return TRAJECTORY_TYPES[kind](cfg, where)
