"""The closed loop linearised about its steady operating point: eigenvalues and modes (docs/analysis.md).

With G the engine's step map in the path frame (step_map.relative_map), the
operating point is the fixed point z* = G(z*) (Newton's method), J = dG/dz at
z* by central differences, and each eigenvalue mu of J is one sample of a
mode: lambda = log(mu) / dt (1/s) is its continuous-time equivalent, so a mode
grows where Re(lambda) > 0. Participation p_ki = |w_ik v_ki| (v, w the right
and left eigenvectors, normalised to sum 1 per mode) says which states a mode
lives in. Pure numerics (numpy), no ROS.
"""

from __future__ import annotations

import cmath
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from iqv_metrics.analysis.step_map import AnalysisError, EngineStep, PathFrame, check_stationary, relative_map
from iqv_metrics.scenario import Scenario

Vector = NDArray[np.float64]

#: Relative finite-difference step (of max(1, |z_i|)): the map is smooth; roundoff ~1e-16/h, truncation ~h^2.
FD_STEP = 1e-6
#: Newton stops when the largest correction is below this (relative to max(1, |z_i|)).
NEWTON_TOL = 1e-11
NEWTON_ITERATIONS = 30
#: Participation at or above which a state is named as one a mode lives in.
PARTICIPATION_SHOWN = 0.1

#: Which part of the loop a state belongs to (the label of a mode: the group with the most participation).
STATE_GROUPS = {
    "x_p": "surge",
    "u": "surge",
    "int_zeta_1e": "surge",
    "f_u_hat": "surge",
    "y_p": "sway",
    "v": "sway",
    "psi_p": "yaw",
    "r": "yaw",
    "int_zeta_3e": "yaw",
    "f_zeta3_hat": "yaw",
    "I1": "position",
    "I2": "position",
}


@dataclass(frozen=True)
class Mode:
    """One eigenvalue of the linearised loop (a complex pair is one Mode, with Im(lambda) > 0)."""

    mu: complex  # eigenvalue of the one-sample Jacobian
    lam: complex  # log(mu)/dt, 1/s
    participation: dict[str, float]  # state -> share (sums to 1)
    vector: Vector = field(repr=False)  # right eigenvector (path-frame states)
    left: Vector = field(repr=False)  # left eigenvector (w^T J = mu w^T), w^T v = 1

    @property
    def pair(self) -> bool:
        return abs(self.lam.imag) > 0.0

    @property
    def growth(self) -> float:
        """Re(lambda), 1/s: > 0 grows."""
        return self.lam.real

    @property
    def omega(self) -> float:
        """|Im(lambda)|, rad/s."""
        return abs(self.lam.imag)

    @property
    def frequency(self) -> float:
        """Hz."""
        return self.omega / (2.0 * math.pi)

    @property
    def period(self) -> float:
        """s (inf for a real mode)."""
        return 2.0 * math.pi / self.omega if self.omega > 0.0 else math.inf

    @property
    def damping_ratio(self) -> float:
        """-Re(lambda)/|lambda| (1: real decaying, 0: undamped, < 0: growing)."""
        size = abs(self.lam)
        return -self.lam.real / size if size > 0.0 else 0.0

    @property
    def time_constant(self) -> float:
        """-1/Re(lambda), s: the e-folding time of decay (negative: of growth)."""
        return -1.0 / self.lam.real if self.lam.real != 0.0 else math.inf

    @property
    def alternating(self) -> bool:
        """mu on the negative real axis: a sign flip every sample (the sampling's own mode)."""
        return self.mu.real < 0.0 and abs(self.mu.imag) <= 1e-12 * abs(self.mu)

    @property
    def states(self) -> list[str]:
        """The states this mode lives in (participation >= PARTICIPATION_SHOWN, largest first)."""
        ranked = sorted(self.participation.items(), key=lambda kv: -kv[1])
        return [k for k, p in ranked if p >= PARTICIPATION_SHOWN] or [ranked[0][0]]

    @property
    def label(self) -> str:
        """surge, sway, yaw, position or thrusters: the part of the loop with the most participation."""
        shares: dict[str, float] = {}
        for name, p in self.participation.items():
            group = STATE_GROUPS.get(name, "thrusters" if name.startswith("thrust_") else "other")
            shares[group] = shares.get(group, 0.0) + p
        return max(shares.items(), key=lambda kv: kv[1])[0]

    def to_json(self) -> dict[str, Any]:
        return {
            "eigenvalue": [self.lam.real, self.lam.imag],
            "mu": [self.mu.real, self.mu.imag],
            "pair": self.pair,
            "growth_per_s": self.growth,
            "frequency_hz": self.frequency,
            "period_s": None if math.isinf(self.period) else self.period,
            "damping_ratio": self.damping_ratio,
            "time_constant_s": None if math.isinf(self.time_constant) else self.time_constant,
            "stable": self.growth < 0.0,
            "alternating": self.alternating,
            "label": self.label,
            "states": self.states,
            "participation": self.participation,
        }


@dataclass(frozen=True)
class Analysis:
    scenario: Scenario
    path: str  # "straight" | "circle"
    state_names: tuple[str, ...]
    operating_point: Vector  # z*, path frame
    jacobian: Vector  # dG/dz at z*, one sample
    modes: list[Mode]  # sorted by growth, largest first
    command: tuple[float, float]  # (tau_u N, tau_r N m) at the operating point
    residual: float  # max |G(z*) - z*|

    @property
    def dt(self) -> float:
        return self.scenario.dt

    @property
    def slowest(self) -> Mode:
        """The mode with the largest growth rate (the least stable)."""
        return self.modes[0]

    @property
    def stable(self) -> bool:
        return self.slowest.growth < 0.0

    def to_json(self) -> dict[str, Any]:
        return {
            "scenario": self.scenario.name,
            "coupling": self.scenario.coupling,
            "dt": self.dt,
            "path": self.path,
            "states": list(self.state_names),
            "operating_point": dict(zip(self.state_names, map(float, self.operating_point), strict=True)),
            "command": {"tau_u": self.command[0], "tau_r": self.command[1]},
            "residual": self.residual,
            "stable": self.stable,
            "modes": [m.to_json() for m in self.modes],
        }


def jacobian(G: Callable[[Vector], Vector], z: Vector, rel_step: float = FD_STEP) -> Vector:
    """dG/dz by central differences, step rel_step max(1, |z_i|) per component."""
    n = z.size
    J = np.empty((n, n))
    for i in range(n):
        h = rel_step * max(1.0, abs(z[i]))
        zp, zm = z.copy(), z.copy()
        zp[i] += h
        zm[i] -= h
        J[:, i] = (G(zp) - G(zm)) / (2.0 * h)
    return J


def fixed_point(G: Callable[[Vector], Vector], guess: Vector) -> tuple[Vector, float]:
    """z* = G(z*) by Newton's method with a halving line search; (z*, max |G(z*) - z*|)."""
    z = guess.astype(float).copy()
    eye = np.eye(z.size)
    res = G(z) - z
    for _ in range(NEWTON_ITERATIONS):
        try:
            dz = np.linalg.solve(jacobian(G, z) - eye, -res)
        except np.linalg.LinAlgError:
            raise AnalysisError("operating point: the linearised loop has an eigenvalue 1 (a free state)") from None
        step = 1.0
        while True:
            z_new = z + step * dz
            res_new = G(z_new) - z_new
            if np.all(np.isfinite(res_new)) and np.max(np.abs(res_new)) <= max(np.max(np.abs(res)), 1e-300):
                break
            step *= 0.5
            if step < 1e-6:
                raise AnalysisError(
                    f"operating point: Newton's method stalled (residual {np.max(np.abs(res)):.3g}); the loop may "
                    "have no steady operating point near the path"
                )
        z, res = z_new, res_new
        if np.max(np.abs(step * dz) / np.maximum(1.0, np.abs(z))) < NEWTON_TOL:
            return z, float(np.max(np.abs(res)))
    raise AnalysisError(
        f"operating point: Newton's method did not converge in {NEWTON_ITERATIONS} iterations "
        f"(residual {np.max(np.abs(res)):.3g})"
    )


def modes_of(J: Vector, dt: float, names: tuple[str, ...]) -> list[Mode]:
    """The modes of a one-sample Jacobian (one entry per real eigenvalue or complex pair)."""
    mu, V = np.linalg.eig(J)
    Wl = np.linalg.inv(V)  # rows: left eigenvectors with w_i^T v_i = 1
    out = []
    for i, m in enumerate(mu):
        if m.imag < -1e-14 * max(1.0, abs(m)):
            continue  # the conjugate of a pair, listed once
        part = np.abs(V[:, i] * Wl[i, :])
        part = part / part.sum()
        lam = cmath.log(complex(m)) / dt
        if m.imag == 0.0 or abs(m.imag) <= 1e-14 * abs(m):
            lam = complex(lam.real, 0.0 if m.real > 0.0 else math.pi / dt)
        out.append(
            Mode(complex(m), lam, dict(zip(names, map(float, part), strict=True)), V[:, i].copy(), Wl[i, :].copy())
        )
    out.sort(key=lambda md: -md.growth)
    return out


def analyze(scenario: Scenario) -> Analysis:
    """Linearise the scenario's closed loop about its steady operating point (module doc)."""
    path = check_stationary(scenario)
    step = EngineStep(scenario)
    frame = PathFrame(step)
    G = relative_map(step, frame)
    z, residual = fixed_point(G, frame.guess())
    # the map must not depend on when it is taken (a stationary reference): compare a later sample
    later = relative_map(step, frame, t0=997 * scenario.dt)(z)
    drift = float(np.max(np.abs(later - G(z)) / np.maximum(1.0, np.abs(z))))
    if drift > 1e-7:
        raise AnalysisError(
            f"operating point: the step map in the path frame changes with time (by {drift:.3g}); the "
            "scenario has no steady operating point"
        )
    J = jacobian(G, z)
    plant, ctrl = frame.absolute(0.0, z)
    return Analysis(
        scenario=scenario,
        path=path,
        state_names=step.state_names,
        operating_point=z,
        jacobian=J,
        modes=modes_of(J, scenario.dt, step.state_names),
        command=step.command(0.0, plant, ctrl),
        residual=residual,
    )
