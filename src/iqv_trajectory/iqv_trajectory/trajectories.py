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
from iqv_trajectory.waypoints import waypoints_from_config
from iqv_vessel_sim.scalar import scalar
from iqv_vessel_sim.validation import check_keys, require_choice, require_number, require_vector

__all__ = ["PathSample", "Trajectory", "TRAJECTORY_TYPES", "register_trajectory", "trajectory_from_config"]


@dataclass(frozen=True)
class Linear:
    """p_d = start + velocity t, eq. (62) with start (0, 0), velocity (0.4, 0.2)."""

    start: tuple[float, float] = (0.0, 0.0)  # m
    velocity: tuple[float, float] = (0.4, 0.2)  # m/s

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

    speed: float = 0.6  # a, m/s
    radius: float = 3.0  # R, m
    omega: float = 0.02  # w, rad/s
    center: tuple[float, float] = (0.0, 10.0)  # (x0, y0), m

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

    radius: float = 10.0  # m
    omega: float = 0.05  # rad/s
    center: tuple[float, float] = (0.0, 0.0)  # m
    phase: float = 0.0  # rad

    def sample(self, t: float) -> PathSample:
        return PathSample(*circle_path(t, self.radius, self.omega, self.center[0], self.center[1], self.phase))

    def path_parameters(self) -> tuple[float, ...]:
        return (self.radius, self.omega, self.center[0], self.center[1], self.phase)


@scalar
def circle_path(t: float, R: float, w: float, x0: float, y0: float, phase: float) -> PathValues:
    """(x0, y0) + R (cos(w t + phase), sin(w t + phase)) and its derivatives."""
    th = w * t + phase
    c, s = math.cos(th), math.sin(th)
    w3 = w**3
    return x0 + R * c, y0 + R * s, -R * w * s, R * w * c, -R * w * w * c, -R * w * w * s, R * w3 * s, -R * w3 * c


@dataclass(frozen=True)
class FigureEight:
    """Lemniscate of Gerono: p_d = center + [A sin(w t), B sin(2 w t) / 2]."""

    amplitude_x: float = 10.0  # A, m
    amplitude_y: float = 10.0  # B, m
    omega: float = 0.03  # rad/s
    center: tuple[float, float] = (0.0, 0.0)  # m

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
    w3 = w**3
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


def _linear(cfg: Mapping[str, Any], where: str) -> Trajectory:
    check_keys(cfg, required=("type",), optional=("start", "velocity"), where=where)
    return Linear(
        start=require_vector(cfg.get("start", [0.0, 0.0]), f"{where}.start", 2),  # type: ignore[arg-type]
        velocity=require_vector(cfg.get("velocity", [0.4, 0.2]), f"{where}.velocity", 2),  # type: ignore[arg-type]
    )


def _cycloid(cfg: Mapping[str, Any], where: str) -> Trajectory:
    check_keys(cfg, required=("type",), optional=("speed", "radius", "omega", "center"), where=where)
    return Cycloid(
        speed=require_number(cfg.get("speed", 0.6), f"{where}.speed"),
        radius=require_number(cfg.get("radius", 3.0), f"{where}.radius", minimum=0.0),
        omega=require_number(cfg.get("omega", 0.02), f"{where}.omega"),
        center=require_vector(cfg.get("center", [0.0, 10.0]), f"{where}.center", 2),  # type: ignore[arg-type]
    )


def _circle(cfg: Mapping[str, Any], where: str) -> Trajectory:
    check_keys(cfg, required=("type",), optional=("radius", "omega", "center", "phase"), where=where)
    return Circle(
        radius=require_number(cfg.get("radius", 10.0), f"{where}.radius", minimum=0.0, exclusive=True),
        omega=require_number(cfg.get("omega", 0.05), f"{where}.omega"),
        center=require_vector(cfg.get("center", [0.0, 0.0]), f"{where}.center", 2),  # type: ignore[arg-type]
        phase=require_number(cfg.get("phase", 0.0), f"{where}.phase"),
    )


def _figure_eight(cfg: Mapping[str, Any], where: str) -> Trajectory:
    check_keys(cfg, required=("type",), optional=("amplitude_x", "amplitude_y", "omega", "center"), where=where)
    return FigureEight(
        amplitude_x=require_number(cfg.get("amplitude_x", 10.0), f"{where}.amplitude_x", minimum=0.0, exclusive=True),
        amplitude_y=require_number(cfg.get("amplitude_y", 10.0), f"{where}.amplitude_y", minimum=0.0, exclusive=True),
        omega=require_number(cfg.get("omega", 0.03), f"{where}.omega"),
        center=require_vector(cfg.get("center", [0.0, 0.0]), f"{where}.center", 2),  # type: ignore[arg-type]
    )


TRAJECTORY_TYPES: dict[str, TrajectoryFactory] = {
    "linear": _linear,
    "cycloid": _cycloid,
    "circle": _circle,
    "figure_eight": _figure_eight,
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
