"""The simulated plant: kinematics (1) + kinetics (2), with f_E and an ocean current.

State: (x, y, psi, u, v, r), earth-fixed (NED) pose and body (FRD) velocity over
ground. With a current V the kinetics act on the relative velocity
nu_r = nu - R(psi)^T [V_x, V_y, 0] (docs/cl_controller.md):

    eta_dot = R(psi) nu
    M nu_r_dot + C(nu_r) nu_r + D(nu_r) nu_r = tau + f_E
    nu_dot = nu_r_dot + r [vc_v, -vc_u, 0]  with [vc_u, vc_v] = R^T V

With no current this is exactly eqs. (1)-(2).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

from ..current import OceanCurrent
from ..model import VesselParams, body_acceleration
from iqv_vessel_sim.sim.disturbances import NO_DISTURBANCE, BodyDisturbance
from iqv_vessel_sim.sim.integrators import Integrator, get_integrator

State = tuple[float, float, float, float, float, float]


@dataclass(frozen=True)
class Plant:
    params: VesselParams
    disturbance: BodyDisturbance = NO_DISTURBANCE
    current: OceanCurrent = field(default_factory=OceanCurrent)

    def derivative(self, t: float, s: Sequence[float], tau_u: float, tau_r: float) -> list[float]:
        """d/dt (x, y, psi, u, v, r) at time t (s) with tau held (N, N m)."""
        psi, u, v, r = s[2], s[3], s[4], s[5]
        fu, fv, fr = self.disturbance(t)
        c, sn = math.cos(psi), math.sin(psi)
        V = self.current
        if V.is_zero:
            du, dv, dr = body_acceleration(self.params, u, v, r, tau_u + fu, fv, tau_r + fr)
        else:
            vc_u, vc_v = V.in_body_cs(c, sn)
            du, dv, dr = body_acceleration(self.params, u - vc_u, v - vc_v, r, tau_u + fu, fv, tau_r + fr)
            du += r * vc_v
            dv -= r * vc_u
        return [c * u - sn * v, sn * u + c * v, r, du, dv, dr]

    def step(
        self, t: float, s: Sequence[float], tau_u: float, tau_r: float, dt: float, integrator: Integrator | str = "rk3"
    ) -> list[float]:
        """One integration step of length dt with the command held (zero-order hold)."""
        step_fn = get_integrator(integrator) if isinstance(integrator, str) else integrator
        return step_fn(self.derivative, t, s, dt, tau_u, tau_r)


def is_state_sane(s: Sequence[float], limit: float = 1e6) -> bool:
    """False when a state is non-finite or absurdly large (a diverged run)."""
    for value in s:
        if not (-limit < value < limit):  # also False for NaN
            return False
    return True
