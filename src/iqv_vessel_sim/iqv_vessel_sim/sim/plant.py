"""The simulated plant: kinematics (1) + kinetics (2), with f_E and an ocean current.

State: (x, y, psi, u, v, r), earth-fixed (NED) pose and body (FRD) velocity over
ground. With a current V the kinetics act on the relative velocity
nu_r = nu - R(psi)^T [V_x, V_y, 0] (docs/cl_controller.md):

    eta_dot = R(psi) nu
    M nu_r_dot + C(nu_r) nu_r + D(nu_r) nu_r = tau + f_E
    nu_dot = nu_r_dot + r [vc_v, -vc_u, 0]  with [vc_u, vc_v] = R^T V

With no current this is exactly eqs. (1)-(2).

``ThrusterPlant`` drives the same hull through the vessel file's thrusters
(``plant_thrusters``): the wrench command is allocated over the layout
(``iqv_vessel_sim.thrusters.ThrustAllocator``, the allocator of
thrust_allocator_node) and each thruster delivers its force through its
first-order lag T_i f_i' = c_i - f_i. The delivered forces are plant states:

    s = (x, y, psi, u, v, r, f_1, ..., f_n)      f_i: delivered force (N)

One step of length h from t_k with the commands c held (zero-order hold, as
the wrench): the lag is solved in closed form, f_i(t_k + s) = c_i + (f_i(t_k)
- c_i) exp(-s/T_i), and every Runge-Kutta stage of the hull at t_k + c_j h is
driven by the wrench B f(t_k + c_j h) that the thrusters deliver at that
stage time; the step ends with the exact f_i(t_k + h). So the lag states are
integrated with the hull, in the same step, exactly for the held command and
stable for any h / T_i (no stiffness limit). In the engine's continuous
coupling the command changes within the step, so there the lag is integrated
by the same Runge-Kutta method as the hull (``continuous_derivative``), which
needs h <= T_i (checked by the scenario loader).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from iqv_vessel_sim.sim.disturbances import NO_DISTURBANCE, BodyDisturbance
from iqv_vessel_sim.sim.integrators import Integrator, get_integrator

from ..current import OceanCurrent, current_in_body
from ..model import DIVERGENCE_LIMIT, HullValues, VesselParams, body_acceleration_of
from ..scalar import scalar
from ..thrusters import Allocation, AllocatorWeights, ThrustAllocator, lag_mean, lag_response

State = tuple[float, float, float, float, float, float]


@dataclass(frozen=True)
class Plant:
    params: VesselParams
    disturbance: BodyDisturbance = NO_DISTURBANCE
    current: OceanCurrent = field(default_factory=OceanCurrent)

    def derivative(self, t: float, s: Sequence[float], tau_u: float, tau_r: float, tau_v: float = 0.0) -> list[float]:
        """d/dt (x, y, psi, u, v, r) at time t (s) with tau held (N, N m; tau_v: a sway force, N)."""
        fu, fv, fr = self.disturbance(t)
        fv += tau_v
        V = self.current
        return list(
            plant_derivative(self.params.packed, s[2], s[3], s[4], s[5], tau_u + fu, fv, tau_r + fr, V.V_x, V.V_y)
        )

    def step(
        self, t: float, s: Sequence[float], tau_u: float, tau_r: float, dt: float, integrator: Integrator | str = "rk3"
    ) -> list[float]:
        """One integration step of length dt with the command held (zero-order hold)."""
        step_fn = get_integrator(integrator) if isinstance(integrator, str) else integrator
        return step_fn(self.derivative, t, s, dt, tau_u, tau_r)


class ThrusterPlant:
    """The plant driven through the vessel's thrusters: allocation, lag, hull (module doc)."""

    def __init__(self, plant: Plant, weights: AllocatorWeights | None = None, deadband: float = 0.0) -> None:
        """``deadband`` (N): a thruster whose allocated command is smaller in magnitude gives no thrust."""
        w = weights or AllocatorWeights()
        self.plant = plant
        self.deadband = deadband
        self.allocator = ThrustAllocator(plant.params.thrusters, yaw_weight=w.yaw_weight, sway_weight=w.sway_weight)
        self.names = self.allocator.names
        self.n = len(self.names)
        self.time_constants = tuple(t.time_constant for t in self.allocator.thrusters)
        B = self.allocator.B
        self._columns = tuple((float(B[0, i]), float(B[1, i]), float(B[2, i])) for i in range(self.n))

    def initial_forces(self) -> list[float]:
        """The delivered forces at t = 0 (N): the thrusters start idle."""
        return [0.0] * self.n

    def command(self, tau_u: float, tau_r: float) -> Allocation:
        """The thruster commands for the wrench command (N, N m; zero sway), and what they achieve (after the
        thrusters' dead zone: a command below it is 0, and the achieved wrench B c is without it)."""
        alloc = self.allocator.allocate(tau_u, tau_r, 0.0)
        if self.deadband > 0.0:
            forces = tuple(deadband(c, self.deadband) for c in alloc.forces)
            if forces != alloc.forces:
                return dataclasses.replace(alloc, forces=forces, achieved=self.wrench(forces))
        return alloc

    def wrench(self, forces: Sequence[float]) -> tuple[float, float, float]:
        """(X, Y, N) = B f of the forces (N, N, N m), body FRD."""
        X = Y = N = 0.0
        for (bx, by, bn), f in zip(self._columns, forces, strict=True):
            X += bx * f
            Y += by * f
            N += bn * f
        return X, Y, N

    def step(
        self, t: float, s: Sequence[float], commanded: Sequence[float], dt: float, integrator: Integrator | str = "rk3"
    ) -> list[float]:
        """One step from t (s) with the thruster commands held: hull by RK, lag exact (module doc)."""
        step_fn = get_integrator(integrator) if isinstance(integrator, str) else integrator
        f0 = tuple(s[6 : 6 + self.n])
        lags = tuple(zip(f0, commanded, self.time_constants, strict=True))
        derivative = self.plant.derivative

        def hull(ti: float, y: Sequence[float]) -> list[float]:
            X, Y, N = self.wrench([lag_response(a, c, T, ti - t) for a, c, T in lags])
            return derivative(ti, y, X, N, Y)

        return step_fn(hull, t, s[:6], dt) + [lag_response(a, c, T, dt) for a, c, T in lags]

    def mean_forces(self, s: Sequence[float], commanded: Sequence[float], dt: float) -> list[float]:
        """The forces delivered on average over the step from state s (N)."""
        return [
            lag_mean(a, c, T, dt) for a, c, T in zip(s[6 : 6 + self.n], commanded, self.time_constants, strict=True)
        ]

    def delivered(self, s: Sequence[float], commanded: Sequence[float]) -> list[float]:
        """The delivered forces of state s (N); a thruster without lag delivers its command."""
        return [c if T <= 0.0 else f for f, c, T in zip(s[6 : 6 + self.n], commanded, self.time_constants, strict=True)]

    def continuous_derivative(self, t: float, s: Sequence[float], commanded: Sequence[float]) -> list[float]:
        """d/dt of (hull, f_1..f_n) with the commands of this instant (the continuous coupling)."""
        f = self.delivered(s, commanded)
        X, Y, N = self.wrench(f)
        d_lag = [0.0 if T <= 0.0 else (c - fi) / T for fi, c, T in zip(f, commanded, self.time_constants, strict=True)]
        return self.plant.derivative(t, s, X, N, Y) + d_lag


@scalar
def plant_derivative(
    P: HullValues,
    psi: float,
    u: float,
    v: float,
    r: float,
    f1: float,
    f2: float,
    f3: float,
    V_x: float,
    V_y: float,
) -> tuple[float, float, float, float, float, float]:
    """d/dt (x, y, psi, u, v, r) with the body force f = tau + f_E (N, N, N m) and the current (V_x, V_y) m/s.

    P = VesselParams.packed. Kinematics (1); kinetics (2) on nu_r = nu - R^T V, with no current exactly (2).
    """
    return plant_rates(P, math.cos(psi), math.sin(psi), u, v, r, f1, f2, f3, V_x, V_y)


@scalar
def plant_rates(
    P: HullValues,
    c: float,
    sn: float,
    u: float,
    v: float,
    r: float,
    f1: float,
    f2: float,
    f3: float,
    V_x: float,
    V_y: float,
) -> tuple[float, float, float, float, float, float]:
    """plant_derivative with c = cos(psi) and sn = sin(psi) given, for a caller that has them already (the
    batch kernel's first rk3 stage shares the controller's)."""
    if V_x == 0.0 and V_y == 0.0:
        du, dv, dr = body_acceleration_of(P, u, v, r, f1, f2, f3)
    else:
        vc_u, vc_v = current_in_body(c, sn, V_x, V_y)
        du, dv, dr = body_acceleration_of(P, u - vc_u, v - vc_v, r, f1, f2, f3)
        du += r * vc_v
        dv -= r * vc_u
    return c * u - sn * v, sn * u + c * v, r, du, dv, dr


@scalar
def deadband(value: float, width: float) -> float:
    """An actuator's dead zone: 0 where |value| < width (a command too small to move it), else value."""
    if width > 0.0 and abs(value) < width:
        return 0.0
    return value


@scalar
def state_sane(x: float, y: float, psi: float, u: float, v: float, r: float, limit: float) -> bool:
    """False when a state is non-finite or beyond +-limit (a diverged run)."""
    for value in (x, y, psi, u, v, r):
        if not (-limit < value < limit):  # also False for NaN
            return False
    return True


def is_state_sane(s: Sequence[float], limit: float = DIVERGENCE_LIMIT) -> bool:
    """False when a state is non-finite or absurdly large (a diverged run)."""
    for value in s:
        if not (-limit < value < limit):  # also False for NaN
            return False
    return True
