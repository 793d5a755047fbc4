"""The IQV trajectory-tracking controller of the paper (Section 4), pure Python.

Kinematic part: virtual velocities (24)-(25) from the tracking errors (17)-(21),
rotated by the heading (default) or, as a paper-compatibility option, by the
heading read in degrees (``error_rotation``, see errors.py).
Dynamic part: adaptive integral sliding-mode laws (40)-(57) in quasi-velocities.
Choices where the paper is silent follow docs/interpretation.md (nominal model
(1 - W) times the true one, tanh(gamma S) with gamma = 10, constant Gamma,
analytic zeta_d_dot, integral states started so that S(0) = 0).

Controller states: (int_zeta1e, int_zeta3e, f_u_hat, f_zeta3_hat).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, NamedTuple, Sequence

from iqv_trajectory.reference import Reference

from iqv_controller.errors import DEG, ERROR_ROTATIONS, pose_errors, wrap_angle  # noqa: F401 - wrap_angle re-exported
from iqv_vessel_sim.model import VesselParams, clamp_wrench, damping_coefficients
from iqv_vessel_sim.quasi_velocity import quasi_forces, zeta_from_nu
from iqv_vessel_sim.schema import GAIN_MAX, Block, Field
from iqv_vessel_sim.validation import require_choice

#: constant Gamma (69)/(70); both by (46)/(55); or Gamma_1 constant and Gamma_2 by (55)
GAMMA_MODES = ("constant", "bounds", "bounds_yaw")
SAMPLED_ORDERS = ("update_then_act", "act_then_update")
INTEGRAL_INITS = ("zero_surface", "zero")


def _positive(name: str, default: float, unit: str, text: str) -> Field:
    return Field(name, default, unit, text, minimum=0.0, exclusive_minimum=True, maximum=GAIN_MAX)


def _nonnegative(name: str, default: float, unit: str, text: str) -> Field:
    return Field(name, default, unit, text, minimum=0.0, maximum=GAIN_MAX)


#: The ``controller.gains`` block of an IQV controller (scenario files, the node's ``gains.*``
#: parameters and the docs tables); defaults are the Kambara set (70).
IQV_GAINS = Block("controller.gains", (
    _positive("k_x", 25.0, "1/s", "Surge position gain of the virtual velocity (24)."),
    _positive("k_psi", 1.2, "rad/s", "Heading gain of the virtual velocity (25)."),
    _positive("lambda_1", 0.1, "1/s", "Integral weight of the surge sliding surface S1 (40)."),
    _positive("lambda_2", 0.1, "1/s", "Integral weight of the yaw sliding surface S2 (49)."),
    _nonnegative("Gamma_1", 0.1, "N", "Robust gain of the surge law (42), constant mode."),
    _nonnegative("Gamma_2", 0.1, "N m", "Robust gain of the yaw law (51), constant mode."),
    _positive("beta_1", 0.2, "m/N", "Adaptation gain: f_u_hat' = S1/beta_1 (S1 in m/s, f_u_hat' in N/s)."),
    _positive("beta_2", 0.01, "rad/(N m)",
              "Adaptation gain: f_zeta3_hat' = S2/beta_2 (S2 in rad/s, f_zeta3_hat' in N m/s)."),
    _positive("gamma", 10.0, "s/m", "Slope of tanh(gamma S), the smooth sgn(S)."),
    Field("gamma_mode", "constant", "", "Robust gains: constant Gamma_1, Gamma_2 (69)/(70); bounds: both by "
          "(46)/(55); bounds_yaw: Gamma_1 constant, Gamma_2 by (55).", kind="choice", choices=GAMMA_MODES),
    _nonnegative("delta_1", 0.1, "N", "Margin of the bounds mode (46)."),
    _nonnegative("delta_2", 0.1, "N m", "Margin of the bounds mode (55)."),
))


@dataclass(frozen=True)
class IqvGains:
    """Gains of eqs. (24)-(25), (40)-(57); units, ranges and meaning in ``IQV_GAINS``."""

    k_x: float = IQV_GAINS["k_x"].default
    k_psi: float = IQV_GAINS["k_psi"].default
    lambda_1: float = IQV_GAINS["lambda_1"].default
    lambda_2: float = IQV_GAINS["lambda_2"].default
    Gamma_1: float = IQV_GAINS["Gamma_1"].default
    Gamma_2: float = IQV_GAINS["Gamma_2"].default
    beta_1: float = IQV_GAINS["beta_1"].default
    beta_2: float = IQV_GAINS["beta_2"].default
    gamma: float = IQV_GAINS["gamma"].default
    gamma_mode: str = IQV_GAINS["gamma_mode"].default
    delta_1: float = IQV_GAINS["delta_1"].default
    delta_2: float = IQV_GAINS["delta_2"].default


def gains_from_config(cfg: Mapping[str, Any], where: str = "controller.gains") -> IqvGains:
    return IqvGains(**IQV_GAINS.validate(cfg, where))


class TrackingErrors(NamedTuple):
    """Kinematic errors and the virtual velocities at one instant."""

    x_E: float  # m, x - x_d (earth)
    y_E: float  # m
    psi_e: float  # rad, wrapped to (-pi, pi]
    x_e: float  # m, rotated by theta (the heading, or the degrees reading), eq. (17)
    y_e: float  # m, eq. (18)
    zeta_1d: float  # m/s, v_du, eq. (24)
    zeta_3d: float  # rad/s, v_dr, eq. (25)
    zeta_1d_dot: float  # m/s^2
    zeta_3d_dot: float  # rad/s^2
    zeta_1e: float  # m/s, u - zeta_1d
    zeta_3e: float  # rad/s, r - zeta_3d


#: Controller-specific signals of IqvOutput.internals(), in order (SI units).
IQV_INTERNALS = (
    "zeta_1", "zeta_2", "zeta_3", "zeta_1d", "zeta_3d", "zeta_1d_dot", "zeta_3d_dot",
    "S1", "S2", "int_zeta_1e", "int_zeta_3e", "f_u_hat", "f_zeta3_hat", "tau_u_unsat", "tau_r_unsat",
)


class IqvOutput(NamedTuple):
    tau_u: float  # N, command (after the controller's own saturation, if enabled)
    tau_r: float  # N m
    tau_u_unsat: float  # N, the law's value before any saturation
    tau_r_unsat: float  # N m
    S1: float  # m/s, eq. (40)
    S2: float  # rad/s, eq. (49)
    zeta: tuple[float, float, float]  # quasi-velocities (7)-(9) with the nominal Y23
    errors: TrackingErrors
    states: tuple[float, float, float, float]  # (int zeta1e, int zeta3e, f_u_hat, f_zeta3_hat)

    def internals(self) -> tuple[float, ...]:
        """Values named by IQV_INTERNALS."""
        e, st, z = self.errors, self.states, self.zeta
        return (
            z[0], z[1], z[2], e.zeta_1d, e.zeta_3d, e.zeta_1d_dot, e.zeta_3d_dot,
            self.S1, self.S2, st[0], st[1], st[2], st[3], self.tau_u_unsat, self.tau_r_unsat,
        )


def tracking_errors(
    gains: IqvGains, x: float, y: float, psi: float, u: float, v: float, r: float, ref: Reference,
    error_rotation: str = "heading",
) -> TrackingErrors:
    """Errors (17)-(21) and virtual velocities (24)-(25) with analytic derivatives.

    ``error_rotation`` = "heading_degrees" rotates (17)-(18) by theta = psi pi/180
    (errors.rotation_angle) and differentiates that rotation instead of (19)-(20).
    """
    x_E, y_E, psi_e, x_e, y_e = pose_errors(x, y, psi, ref, error_rotation)  # (17)-(18)
    cpe, spe = math.cos(psi_e), math.sin(psi_e)
    u_d, r_d = ref.u_d, ref.r_d
    if error_rotation == "heading_degrees":
        theta = wrap_angle(psi) * DEG  # rad
        theta_dot = r * DEG  # rad/s
        ct, st = math.cos(theta), math.sin(theta)
        cp, sp = math.cos(psi), math.sin(psi)
        x_E_dot = u * cp - v * sp - ref.path.x1  # m/s, earth frame
        y_E_dot = u * sp + v * cp - ref.path.y1
        x_e_dot = theta_dot * y_e + ct * x_E_dot + st * y_E_dot  # d/dt of (17)
        y_e_dot = -theta_dot * x_e - st * x_E_dot + ct * y_E_dot  # d/dt of (18)
    else:
        x_e_dot = u - u_d * cpe + r * y_e  # (19)
        y_e_dot = v + u_d * spe - r * x_e  # (20)
    psi_e_dot = r - r_d  # (21)
    zeta_1d = u_d * cpe - gains.k_x * x_e  # (24)
    zeta_3d = r_d - u_d * y_e - gains.k_psi * spe  # (25)
    zeta_1d_dot = ref.u_d_dot * cpe - u_d * spe * psi_e_dot - gains.k_x * x_e_dot
    zeta_3d_dot = ref.r_d_dot - ref.u_d_dot * y_e - u_d * y_e_dot - gains.k_psi * cpe * psi_e_dot
    return TrackingErrors(
        x_E, y_E, psi_e, x_e, y_e, zeta_1d, zeta_3d, zeta_1d_dot, zeta_3d_dot, u - zeta_1d, r - zeta_3d
    )


class IqvController:
    """IQV controller with nominal model ``nominal`` (already (1 - W) scaled).

    ``uncertainty`` is W, used only by the bounds modes of Gamma (46)/(55).
    ``limits`` (tau_u_max, tau_r_max) enables the controller-side saturation
    with anti-windup (conditional integration: int(zeta_e) and f_hat are frozen
    while the corresponding command saturates). Off by default (the paper's).
    ``error_rotation`` is the rotation of (17)-(18): "heading" (the body frame,
    default) or "heading_degrees" (the paper-compatibility reading).
    """

    internal_names = IQV_INTERNALS
    #: "ground" (odometry twist) or "water" (velocity relative to the water); set by the factory
    measured_velocity = "ground"

    def __init__(
        self,
        nominal: VesselParams,
        gains: IqvGains,
        limits: tuple[float, float] | None = None,
        sampled_order: str = "update_then_act",
        integral_init: str = "zero_surface",
        uncertainty: float | None = None,
        error_rotation: str = "heading",
    ) -> None:
        require_choice(sampled_order, "controller.sampled_order", SAMPLED_ORDERS)
        require_choice(integral_init, "controller.integral_init", INTEGRAL_INITS)
        require_choice(error_rotation, "controller.error_rotation", ERROR_ROTATIONS)
        self.nominal = nominal
        self.gains = gains
        self.limits = limits
        self.sampled_order = sampled_order
        self.integral_init = integral_init
        self.error_rotation = error_rotation
        self.Y23 = nominal.Y23  # Y23_hat = -m23_hat/m22_hat, eq. (6)
        self.N1 = nominal.N1  # N1_hat
        self.N3 = nominal.N3  # N3_hat
        # W/(1-W): relative bound of the parameter errors, for Gamma by (46)/(55)
        self._w_ratio: float | None = None if uncertainty is None else uncertainty / (1.0 - uncertainty)

    # -- initial controller states ------------------------------------------------
    def initial_states(self, errors: TrackingErrors) -> list[float]:
        """int(zeta_e)(0) = -zeta_e(0)/lambda (S(0) = 0), or 0; f_hat(0) = 0."""
        if self.integral_init == "zero":
            return [0.0, 0.0, 0.0, 0.0]
        g = self.gains
        return [-errors.zeta_1e / g.lambda_1, -errors.zeta_3e / g.lambda_2, 0.0, 0.0]

    def start_states(self, x: float, y: float, psi: float, u: float, v: float, r: float, ref: Reference) -> list[float]:
        """Controller states at the first sample (continuous coupling)."""
        return self.initial_states(tracking_errors(self.gains, x, y, psi, u, v, r, ref, self.error_rotation))

    def rates(self, out: IqvOutput, sat_u: bool, sat_r: bool) -> tuple[float, float, float, float]:
        """d/dt of the controller states at an output (continuous coupling)."""
        return self.state_derivative(out.errors, out.S1, out.S2, sat_u, sat_r)

    # -- the robust gains -----------------------------------------------------------
    def _robust_gains(self, u: float, v: float, r: float, e: TrackingErrors) -> tuple[float, float]:
        g = self.gains
        if self._w_ratio is None:
            raise ValueError("controller: gamma_mode 'bounds' needs the model uncertainty W (uncertainty=)")
        # Bounds tilde p = W/(1-W) |p_hat| (= W |p| when p_hat = (1-W) p).
        k, p = self._w_ratio, self.nominal
        d11, d22, d23, d32, d33 = damping_coefficients(p, u, v, r)
        tm11, tm22, tm23 = k * abs(p.m11), k * abs(p.m22), k * abs(p.m23)
        tN1, tN3 = k * abs(p.N1), k * abs(p.N3)
        Y23 = abs(self.Y23)
        G1 = (
            tm22 * abs(v * r) + tm23 * r * r + k * d11 * abs(u)
            + tN1 * abs(e.zeta_1d_dot) + g.lambda_1 * tN1 * abs(e.zeta_1e) + g.delta_1
        )  # (46)
        # (55) as printed, with N3 (not N2) in the lambda term and zeta_3d_dot by
        # analogy with (46); abs() keeps the bound non-negative.
        G2 = (
            abs(tm22 - tm11) * abs(u * v) + (tm23 + Y23 * tm11) * abs(u * r)
            + k * (d32 + Y23 * d22) * abs(v) + k * (d33 + Y23 * d23) * abs(r)
            + tN3 * abs(e.zeta_3d_dot) + g.lambda_2 * tN3 * abs(e.zeta_3e) + g.delta_2
        )
        return G1, G2

    # -- the control law ------------------------------------------------------------
    def law(
        self, u: float, v: float, r: float, e: TrackingErrors, states: Sequence[float]
    ) -> tuple[float, float, float, float]:
        """(tau_u, tau_r, S1, S2) from eqs. (42) and (51) with the given states."""
        g = self.gains
        S1 = e.zeta_1e + g.lambda_1 * states[0]  # (40)
        S2 = e.zeta_3e + g.lambda_2 * states[1]  # (49)
        F1, _, F3 = quasi_forces(self.nominal, self.Y23, u, v, r)  # F_hat, (13)/(15)
        if g.gamma_mode == "constant":
            G1, G2 = g.Gamma_1, g.Gamma_2
        else:
            G1, G2 = self._robust_gains(u, v, r, e)
            if g.gamma_mode == "bounds_yaw":
                G1 = g.Gamma_1  # only the yaw loop by (55)
        tau_u = -F1 + self.N1 * e.zeta_1d_dot - self.N1 * g.lambda_1 * e.zeta_1e - states[2] - G1 * math.tanh(
            g.gamma * S1
        )  # (42)
        tau_r = -F3 + self.N3 * e.zeta_3d_dot - self.N3 * g.lambda_2 * e.zeta_3e - states[3] - G2 * math.tanh(
            g.gamma * S2
        )  # (51)
        return tau_u, tau_r, S1, S2

    def _saturate(self, tau_u: float, tau_r: float) -> tuple[float, float, bool, bool]:
        if self.limits is None:
            return tau_u, tau_r, False, False
        su, sr = clamp_wrench(tau_u, tau_r, *self.limits)
        return su, sr, su != tau_u, sr != tau_r

    def state_derivative(
        self, e: TrackingErrors, S1: float, S2: float, sat_u: bool = False, sat_r: bool = False
    ) -> tuple[float, float, float, float]:
        """d/dt (int zeta1e, int zeta3e, f_u_hat, f_zeta3_hat): (zeta_1e, zeta_3e, S1/beta1, S2/beta2).

        Frozen axis by axis while that command saturates (anti-windup)."""
        g = self.gains
        du = 0.0 if sat_u else 1.0
        dr = 0.0 if sat_r else 1.0
        return du * e.zeta_1e, dr * e.zeta_3e, du * S1 / g.beta_1, dr * S2 / g.beta_2

    def output(
        self, x: float, y: float, psi: float, u: float, v: float, r: float, ref: Reference, states: Sequence[float]
    ) -> tuple[IqvOutput, bool, bool]:
        """Evaluate the law at a state with given controller states (continuous coupling)."""
        e = tracking_errors(self.gains, x, y, psi, u, v, r, ref, self.error_rotation)
        tau_u, tau_r, S1, S2 = self.law(u, v, r, e, states)
        su, sr, sat_u, sat_r = self._saturate(tau_u, tau_r)
        zeta = zeta_from_nu(u, v, r, self.Y23)  # (7)-(9)
        out = IqvOutput(su, sr, tau_u, tau_r, S1, S2, zeta, e, tuple(states))  # type: ignore[arg-type]
        return out, sat_u, sat_r

    def sampled_step(
        self,
        x: float, y: float, psi: float, u: float, v: float, r: float,
        ref: Reference,
        states: Sequence[float] | None,
        dt: float,
        saturated: tuple[bool, bool] = (False, False),
    ) -> IqvOutput:
        """One sample of the digital controller (docs/interpretation.md, 'sampled').

        ``states`` are the controller states before this sample (None at the
        first sample: they are then initialised from it). Update-then-act
        (default): the states first take one Euler step with this sample's
        zeta_e and S (from the states before the update), then tau is computed
        from the updated states. ``act_then_update`` computes tau first.
        The returned ``states`` are those after the update. ``saturated``
        (surge, yaw): the actuators did not achieve the last command (from the
        achieved wrench); with anti-windup those axes freeze too.
        """
        e = tracking_errors(self.gains, x, y, psi, u, v, r, ref, self.error_rotation)
        s = self.initial_states(e) if states is None else list(states)
        g = self.gains
        if self.sampled_order == "update_then_act":
            S1 = e.zeta_1e + g.lambda_1 * s[0]
            S2 = e.zeta_3e + g.lambda_2 * s[1]
            if self.limits is not None:
                # anti-windup: freeze where the command from the current states saturates
                tu0, tr0, _, _ = self.law(u, v, r, e, s)
                _, _, sat_u, sat_r = self._saturate(tu0, tr0)
                sat_u, sat_r = sat_u or saturated[0], sat_r or saturated[1]
            else:
                sat_u = sat_r = False
            d = self.state_derivative(e, S1, S2, sat_u, sat_r)
            s = [s[0] + dt * d[0], s[1] + dt * d[1], s[2] + dt * d[2], s[3] + dt * d[3]]
            tau_u, tau_r, S1, S2 = self.law(u, v, r, e, s)
            su, sr = (tau_u, tau_r) if self.limits is None else self._saturate(tau_u, tau_r)[:2]
        else:
            tau_u, tau_r, S1, S2 = self.law(u, v, r, e, s)
            su, sr, sat_u, sat_r = self._saturate(tau_u, tau_r)
            if self.limits is not None:
                sat_u, sat_r = sat_u or saturated[0], sat_r or saturated[1]
            d = self.state_derivative(e, S1, S2, sat_u, sat_r)
            s = [s[0] + dt * d[0], s[1] + dt * d[1], s[2] + dt * d[2], s[3] + dt * d[3]]
        zeta = zeta_from_nu(u, v, r, self.Y23)  # (7)-(9)
        return IqvOutput(su, sr, tau_u, tau_r, S1, S2, zeta, e, tuple(s))  # type: ignore[arg-type]
