"""The IQV trajectory-tracking controller of the paper (Section 4), pure Python.

Kinematic part: virtual velocities (24)-(25) from the tracking errors (17)-(21),
rotated by the heading (default) or, as a paper-compatibility option, by the
heading read in degrees (``error_rotation``, see errors.py).
Dynamic part: adaptive integral sliding-mode laws (40)-(57) in quasi-velocities.
Choices where the paper is silent follow docs/interpretation.md (nominal model
(1 - W) times the true one, tanh(gamma S) with gamma = 10, constant Gamma,
analytic zeta_d_dot, integral states started so that S(0) = 0).

Controller states: (int_zeta1e, int_zeta3e, f_u_hat, f_zeta3_hat).

The equations are ``@scalar`` functions over floats (iqv_vessel_sim.scalar):
``iqv_errors`` (17)-(25), ``iqv_law`` (40)-(57), ``iqv_state_derivative``,
``iqv_initial_states`` and ``iqv_sampled`` (one digital sample, from the records ``IqvOptions``,
``IqvStates``, ``Measured`` and ``Desired``, numba NamedTuples like the gains). ``IqvController`` packs its gains
(``IqvGains.packed``, order ``IQV_GAIN_ORDER``) and nominal model
(``VesselParams.packed``) and calls them; the campaigns' batch kernel compiles the
same functions, so the node, the offline engine and the kernel share one source.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Generic, NamedTuple, TypeVar

from iqv_controller.errors import DEG, ERROR_ROTATIONS, pose_error_values_at, wrap_angle
from iqv_trajectory.reference import Reference
from iqv_vessel_sim.envelope import box_envelope, saturate_onto
from iqv_vessel_sim.model import HullValues, VesselParams, damping_of, n3_of
from iqv_vessel_sim.quasi_velocity import quasi_forces_of, zeta_from_nu
from iqv_vessel_sim.scalar import scalar
from iqv_vessel_sim.schema import Block, Field, nonnegative_gain, positive_gain
from iqv_vessel_sim.validation import require_choice

#: constant Gamma (69)/(70); both by (46)/(55); or Gamma_1 constant and Gamma_2 by (55)
GAMMA_MODES = ("constant", "bounds", "bounds_yaw")
SAMPLED_ORDERS = ("update_then_act", "act_then_update")
INTEGRAL_INITS = ("zero_surface", "zero")


#: The ``controller.gains`` block of an IQV controller (scenario files, the node's ``gains.*``
#: parameters and the docs tables); defaults are the Kambara set (70).
IQV_GAINS = Block(
    "controller.gains",
    (
        positive_gain("k_x", 25.0, "1/s", "Surge position gain of the virtual velocity (24)."),
        positive_gain("k_psi", 1.2, "rad/s", "Heading gain of the virtual velocity (25)."),
        positive_gain("lambda_1", 0.1, "1/s", "Integral weight of the surge sliding surface S1 (40)."),
        positive_gain("lambda_2", 0.1, "1/s", "Integral weight of the yaw sliding surface S2 (49)."),
        nonnegative_gain("Gamma_1", 0.1, "N", "Robust gain of the surge law (42), constant mode."),
        nonnegative_gain("Gamma_2", 0.1, "N m", "Robust gain of the yaw law (51), constant mode."),
        positive_gain("beta_1", 0.2, "m/N", "Adaptation gain: f_u_hat' = S1/beta_1 (S1 in m/s, f_u_hat' in N/s)."),
        positive_gain(
            "beta_2",
            0.01,
            "rad/(N m)",
            "Adaptation gain: f_zeta3_hat' = S2/beta_2 (S2 in rad/s, f_zeta3_hat' in N m/s).",
        ),
        positive_gain("gamma", 10.0, "s/m", "Slope of tanh(gamma S), the smooth sgn(S)."),
        Field(
            "gamma_mode",
            "constant",
            "",
            "Robust gains: constant Gamma_1, Gamma_2 (69)/(70); bounds: both by "
            "(46)/(55); bounds_yaw: Gamma_1 constant, Gamma_2 by (55).",
            kind="choice",
            choices=GAMMA_MODES,
        ),
        nonnegative_gain("delta_1", 0.1, "N", "Margin of the bounds mode (46)."),
        nonnegative_gain("delta_2", 0.1, "N m", "Margin of the bounds mode (55)."),
    ),
)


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

    @property
    def packed(self) -> IqvGainValues:
        """The numeric gains as one record of floats, in the order IQV_GAIN_ORDER."""
        return IqvGainValues(*(float(getattr(self, k)) for k in IQV_GAIN_ORDER))

    @property
    def mode_code(self) -> int:
        """gamma_mode as its index in GAMMA_MODES (0 constant, 1 bounds, 2 bounds_yaw)."""
        return GAMMA_MODES.index(self.gamma_mode)


#: Order of IqvGains.packed.
IQV_GAIN_ORDER = (
    "k_x",
    "k_psi",
    "lambda_1",
    "lambda_2",
    "Gamma_1",
    "Gamma_2",
    "beta_1",
    "beta_2",
    "gamma",
    "delta_1",
    "delta_2",
)


class IqvGainValues(NamedTuple):
    """The numeric IQV gains as one record of floats (IqvGains.packed): what the ``@scalar`` laws take and
    the batch kernel rebuilds from its packed rows (units in IQV_GAINS)."""

    k_x: float
    k_psi: float
    lambda_1: float
    lambda_2: float
    Gamma_1: float
    Gamma_2: float
    beta_1: float
    beta_2: float
    gamma: float
    delta_1: float
    delta_2: float


assert IqvGainValues._fields == IQV_GAIN_ORDER, "IqvGainValues must list IQV_GAIN_ORDER in order"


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
    "zeta_1",
    "zeta_2",
    "zeta_3",
    "zeta_1d",
    "zeta_3d",
    "zeta_1d_dot",
    "zeta_3d_dot",
    "S1",
    "S2",
    "int_zeta_1e",
    "int_zeta_3e",
    "f_u_hat",
    "f_zeta3_hat",
    "tau_u_unsat",
    "tau_r_unsat",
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
            z[0],
            z[1],
            z[2],
            e.zeta_1d,
            e.zeta_3d,
            e.zeta_1d_dot,
            e.zeta_3d_dot,
            self.S1,
            self.S2,
            st[0],
            st[1],
            st[2],
            st[3],
            self.tau_u_unsat,
            self.tau_r_unsat,
        )


def tracking_errors(
    gains: IqvGains,
    x: float,
    y: float,
    psi: float,
    u: float,
    v: float,
    r: float,
    ref: Reference,
    error_rotation: str = "heading",
) -> TrackingErrors:
    """Errors (17)-(21) and virtual velocities (24)-(25) with analytic derivatives.

    ``error_rotation`` = "heading_degrees" rotates (17)-(18) by theta = psi pi/180
    (errors.rotation_angle) and differentiates that rotation instead of (19)-(20).
    """
    degrees = error_rotation == "heading_degrees"
    return TrackingErrors(*iqv_errors(gains.k_x, gains.k_psi, degrees, x, y, psi, u, v, r, *Desired.of(ref)))


ErrorValues = tuple[float, float, float, float, float, float, float, float, float, float, float]


@scalar
def iqv_errors(
    k_x: float,
    k_psi: float,
    degrees: bool,
    x: float,
    y: float,
    psi: float,
    u: float,
    v: float,
    r: float,
    x_d: float,
    y_d: float,
    psi_d: float,
    u_d: float,
    u_d_dot: float,
    r_d: float,
    r_d_dot: float,
    x1_d: float,
    y1_d: float,
) -> ErrorValues:
    """The fields of TrackingErrors: errors (17)-(21), virtual velocities (24)-(25) and their derivatives.
    (x1_d, y1_d): the path's velocity (m/s), for the degrees reading's rotation rate."""
    return iqv_errors_at(
        k_x, k_psi, degrees, x, y, psi, math.cos(psi), math.sin(psi), u, v, r, x_d, y_d, psi_d, u_d, u_d_dot, r_d,
        r_d_dot, x1_d, y1_d,
    )  # fmt: skip


@scalar
def iqv_errors_at(
    k_x: float,
    k_psi: float,
    degrees: bool,
    x: float,
    y: float,
    psi: float,
    cos_psi: float,
    sin_psi: float,
    u: float,
    v: float,
    r: float,
    x_d: float,
    y_d: float,
    psi_d: float,
    u_d: float,
    u_d_dot: float,
    r_d: float,
    r_d_dot: float,
    x1_d: float,
    y1_d: float,
) -> ErrorValues:
    """iqv_errors with cos(psi) and sin(psi) given (the batch kernel shares them with its plant's stage)."""
    x_E, y_E, psi_e, x_e, y_e = pose_error_values_at(x, y, psi, cos_psi, sin_psi, x_d, y_d, psi_d, degrees)  # (17)-(18)
    cpe, spe = math.cos(psi_e), math.sin(psi_e)
    if degrees:
        theta = wrap_angle(psi) * DEG  # rad
        theta_dot = r * DEG  # rad/s
        ct, st = math.cos(theta), math.sin(theta)
        x_E_dot = u * cos_psi - v * sin_psi - x1_d  # m/s, earth frame
        y_E_dot = u * sin_psi + v * cos_psi - y1_d
        x_e_dot = theta_dot * y_e + ct * x_E_dot + st * y_E_dot  # d/dt of (17)
        y_e_dot = -theta_dot * x_e - st * x_E_dot + ct * y_E_dot  # d/dt of (18)
    else:
        x_e_dot = u - u_d * cpe + r * y_e  # (19)
        y_e_dot = v + u_d * spe - r * x_e  # (20)
    psi_e_dot = r - r_d  # (21)
    zeta_1d = u_d * cpe - k_x * x_e  # (24)
    zeta_3d = r_d - u_d * y_e - k_psi * spe  # (25)
    zeta_1d_dot = u_d_dot * cpe - u_d * spe * psi_e_dot - k_x * x_e_dot
    zeta_3d_dot = r_d_dot - u_d_dot * y_e - u_d * y_e_dot - k_psi * cpe * psi_e_dot
    return x_E, y_E, psi_e, x_e, y_e, zeta_1d, zeta_3d, zeta_1d_dot, zeta_3d_dot, u - zeta_1d, r - zeta_3d


@scalar
def iqv_robust_gains(
    G: IqvGainValues,
    P: HullValues,
    Y23: float,
    w_ratio: float,
    u: float,
    v: float,
    r: float,
    zeta_1d_dot: float,
    zeta_1e: float,
    zeta_3d_dot: float,
    zeta_3e: float,
) -> tuple[float, float]:
    """(Gamma_1, Gamma_2) by (46)/(55); P the nominal model (packed), w_ratio = W/(1-W)."""
    # Bounds tilde p = W/(1-W) |p_hat| (= W |p| when p_hat = (1-W) p).
    k = w_ratio
    d11, d22, d23, d32, d33 = damping_of(P, u, v, r)
    tm11, tm22, tm23 = k * abs(P.m11), k * abs(P.m22), k * abs(P.m23)
    tN1, tN3 = k * abs(P.m11), k * abs(n3_of(P))  # N1 = m11, N3 of eq. (6)
    aY23 = abs(Y23)
    G1 = (
        tm22 * abs(v * r)
        + tm23 * r * r
        + k * d11 * abs(u)
        + tN1 * abs(zeta_1d_dot)
        + G.lambda_1 * tN1 * abs(zeta_1e)
        + G.delta_1
    )  # (46)
    # (55) as printed, with N3 (not N2) in the lambda term and zeta_3d_dot by
    # analogy with (46); abs() keeps the bound non-negative.
    G2 = (
        abs(tm22 - tm11) * abs(u * v)
        + (tm23 + aY23 * tm11) * abs(u * r)
        + k * (d32 + aY23 * d22) * abs(v)
        + k * (d33 + aY23 * d23) * abs(r)
        + tN3 * abs(zeta_3d_dot)
        + G.lambda_2 * tN3 * abs(zeta_3e)
        + G.delta_2
    )
    return G1, G2


@scalar
def sliding_surfaces(G: IqvGainValues, zeta_1e: float, zeta_3e: float, s0: float, s1: float) -> tuple[float, float]:
    """(S1, S2) of eqs. (40) and (49) (rad/s for S2, m/s for S1), from the integral states s0, s1."""
    return zeta_1e + G.lambda_1 * s0, zeta_3e + G.lambda_2 * s1


@scalar
def iqv_law(
    G: IqvGainValues,
    mode: int,
    P: HullValues,
    Y23: float,
    N1: float,
    N3: float,
    w_ratio: float,
    u: float,
    v: float,
    r: float,
    zeta_1d_dot: float,
    zeta_3d_dot: float,
    zeta_1e: float,
    zeta_3e: float,
    s0: float,
    s1: float,
    s2: float,
    s3: float,
) -> tuple[float, float, float, float]:
    """(tau_u, tau_r, S1, S2) from eqs. (40), (42), (49), (51) with the states (s0..s3).

    G = IqvGains.packed, mode = IqvGains.mode_code, P/Y23/N1/N3 the nominal model."""
    S1, S2 = sliding_surfaces(G, zeta_1e, zeta_3e, s0, s1)
    F1, _, F3 = quasi_forces_of(P, Y23, u, v, r)  # F_hat, (13)/(15)
    if mode == 0:
        G1, G2 = G.Gamma_1, G.Gamma_2
    else:
        G1, G2 = iqv_robust_gains(G, P, Y23, w_ratio, u, v, r, zeta_1d_dot, zeta_1e, zeta_3d_dot, zeta_3e)
        if mode == 2:
            G1 = G.Gamma_1  # only the yaw loop by (55)
    tau_u = -F1 + N1 * zeta_1d_dot - N1 * G.lambda_1 * zeta_1e - s2 - G1 * math.tanh(G.gamma * S1)  # (42)
    tau_r = -F3 + N3 * zeta_3d_dot - N3 * G.lambda_2 * zeta_3e - s3 - G2 * math.tanh(G.gamma * S2)  # (51)
    return tau_u, tau_r, S1, S2


@scalar
def saturate(tau_u: float, tau_r: float, has_limits: bool, E: tuple[float, ...]) -> tuple[float, float, bool, bool]:
    """(tau_u, tau_r) saturated onto the packed thrust set ``E`` when ``has_limits``, and whether each axis moved.

    ``E``: the box (``box_envelope``: the per-axis clamp) or the thrusters' envelope, yaw first
    (``iqv_vessel_sim.envelope.saturate_onto``)."""
    if not has_limits:
        return tau_u, tau_r, False, False
    return saturate_onto(tau_u, tau_r, E)


def controller_set(limits: tuple[float, float] | None, envelope: tuple[float, ...] | None) -> tuple[float, ...]:
    """The packed set a controller saturates onto: the envelope when given, else the limits' box."""
    if envelope is not None:
        return tuple(float(v) for v in envelope)
    return box_envelope(*(limits if limits is not None else (0.0, 0.0)))


@scalar
def iqv_state_derivative(
    G: IqvGainValues, zeta_1e: float, zeta_3e: float, S1: float, S2: float, sat_u: bool, sat_r: bool
) -> tuple[float, float, float, float]:
    """(zeta_1e, zeta_3e, S1/beta1, S2/beta2), each axis frozen while it saturates (anti-windup)."""
    du = 0.0 if sat_u else 1.0
    dr = 0.0 if sat_r else 1.0
    return du * zeta_1e, dr * zeta_3e, du * S1 / G.beta_1, dr * S2 / G.beta_2


@scalar
def iqv_initial_states(
    G: IqvGainValues, zero_init: bool, zeta_1e: float, zeta_3e: float
) -> tuple[float, float, float, float]:
    """The states at the first sample: int(zeta_e)(0) = -zeta_e(0)/lambda (S(0) = 0), or 0; f_hat(0) = 0."""
    if zero_init:
        return 0.0, 0.0, 0.0, 0.0
    return -zeta_1e / G.lambda_1, -zeta_3e / G.lambda_2, 0.0, 0.0


class IqvOptions(NamedTuple):
    """What one IQV controller's sample reads besides its gains and nominal model, fixed at construction
    (``IqvController.options``; the batch kernel builds it from its packed rows)."""

    mode: int  # IqvGains.mode_code
    Y23: float  # the nominal model's Y23_hat = -m23_hat/m22_hat, eq. (6)
    N1: float  # N1_hat, eq. (6)
    N3: float  # N3_hat, eq. (6)
    w_ratio: float  # W/(1-W) for Gamma by (46)/(55); NaN without the model uncertainty
    has_limits: bool  # the controller saturates onto E, with anti-windup
    E: tuple[float, ...]  # the packed thrust set (iqv_vessel_sim.envelope)
    act_first: bool  # sampled_order act_then_update
    zero_init: bool  # integral_init zero
    degrees: bool  # error_rotation heading_degrees
    dt: float  # s, the sample period


class Measured(NamedTuple):
    """The vessel's state as the controller receives it (odometry: pose in the earth frame, body velocity)."""

    x: float  # m
    y: float  # m
    psi: float  # rad
    u: float  # m/s, ground or water-relative (IqvController.measured_velocity)
    v: float  # m/s
    r: float  # rad/s


class Desired(NamedTuple):
    """The reference at one sample as the IQV law reads it: the desired position, eq. (16)'s heading,
    speed and yaw rate with their rates, and the path's velocity (for the degrees reading's rotation)."""

    x_d: float  # m
    y_d: float  # m
    psi_d: float  # rad
    u_d: float  # m/s
    u_d_dot: float  # m/s^2
    r_d: float  # rad/s
    r_d_dot: float  # rad/s^2
    x1_d: float  # m/s, x_d'
    y1_d: float  # m/s, y_d'

    @classmethod
    def of(cls, ref: Reference) -> Desired:
        return cls(ref.x_d, ref.y_d, ref.psi_d, ref.u_d, ref.u_d_dot, ref.r_d, ref.r_d_dot, ref.path.x1, ref.path.y1)


class IqvStates(NamedTuple):
    """The controller's states before (or after) a sample."""

    int_zeta_1e: float  # m, int zeta_1e dt
    int_zeta_3e: float  # rad, int zeta_3e dt
    f_u_hat: float  # N, the surge disturbance's estimate
    f_zeta3_hat: float  # N m, the yaw one


@scalar
def iqv_sampled(
    G: IqvGainValues,
    P: HullValues,
    o: IqvOptions,
    first: bool,
    s: IqvStates,
    m: Measured,
    d: Desired,
    fed_back_u: bool,
    fed_back_r: bool,
) -> tuple[ErrorValues, tuple[float, float, float, float, float, float], tuple[float, float, float, float]]:
    """One sample of the digital controller: (errors, (tau_u, tau_r, unsat u, unsat r, S1, S2), new states).

    G: the gains, P: the nominal model (packed), o: the controller's options; ``first``: the states are
    initialised from this sample (s ignored). See IqvController.sampled_step for the order of update and act.
    """
    return iqv_sampled_at(G, P, o, first, s, m, math.cos(m.psi), math.sin(m.psi), d, fed_back_u, fed_back_r)


@scalar
def iqv_sampled_at(
    G: IqvGainValues,
    P: HullValues,
    o: IqvOptions,
    first: bool,
    s: IqvStates,
    m: Measured,
    cos_psi: float,
    sin_psi: float,
    d: Desired,
    fed_back_u: bool,
    fed_back_r: bool,
) -> tuple[ErrorValues, tuple[float, float, float, float, float, float], tuple[float, float, float, float]]:
    """iqv_sampled with cos(m.psi) and sin(m.psi) given (the batch kernel shares them with its plant)."""
    u, v, r = m.u, m.v, m.r
    e = iqv_errors_at(
        G.k_x, G.k_psi, o.degrees, m.x, m.y, m.psi, cos_psi, sin_psi, u, v, r, d.x_d, d.y_d, d.psi_d, d.u_d,
        d.u_d_dot, d.r_d, d.r_d_dot, d.x1_d, d.y1_d,
    )  # fmt: skip
    mode, Y23, N1, N3, w_ratio, has_limits, E, dt = o.mode, o.Y23, o.N1, o.N3, o.w_ratio, o.has_limits, o.E, o.dt
    s0, s1, s2, s3 = s
    zeta_1d_dot, zeta_3d_dot, zeta_1e, zeta_3e = e[7], e[8], e[9], e[10]
    if first:
        s0, s1, s2, s3 = iqv_initial_states(G, o.zero_init, zeta_1e, zeta_3e)
    if not o.act_first:
        S1, S2 = sliding_surfaces(G, zeta_1e, zeta_3e, s0, s1)
        sat_u = sat_r = False
        if has_limits:
            # anti-windup: freeze where the command from the current states saturates
            tu0, tr0, _, _ = iqv_law(
                G, mode, P, Y23, N1, N3, w_ratio, u, v, r, zeta_1d_dot, zeta_3d_dot, zeta_1e, zeta_3e, s0, s1, s2, s3
            )
            _, _, sat_u, sat_r = saturate(tu0, tr0, True, E)
            sat_u, sat_r = sat_u or fed_back_u, sat_r or fed_back_r
        rate = iqv_state_derivative(G, zeta_1e, zeta_3e, S1, S2, sat_u, sat_r)
        s0, s1, s2, s3 = s0 + dt * rate[0], s1 + dt * rate[1], s2 + dt * rate[2], s3 + dt * rate[3]
        tau_u, tau_r, S1, S2 = iqv_law(
            G, mode, P, Y23, N1, N3, w_ratio, u, v, r, zeta_1d_dot, zeta_3d_dot, zeta_1e, zeta_3e, s0, s1, s2, s3
        )
        su, sr, _, _ = saturate(tau_u, tau_r, has_limits, E)
    else:
        tau_u, tau_r, S1, S2 = iqv_law(
            G, mode, P, Y23, N1, N3, w_ratio, u, v, r, zeta_1d_dot, zeta_3d_dot, zeta_1e, zeta_3e, s0, s1, s2, s3
        )
        su, sr, sat_u, sat_r = saturate(tau_u, tau_r, has_limits, E)
        if has_limits:
            sat_u, sat_r = sat_u or fed_back_u, sat_r or fed_back_r
        rate = iqv_state_derivative(G, zeta_1e, zeta_3e, S1, S2, sat_u, sat_r)
        s0, s1, s2, s3 = s0 + dt * rate[0], s1 + dt * rate[1], s2 + dt * rate[2], s3 + dt * rate[3]
    return e, (su, sr, tau_u, tau_r, S1, S2), (s0, s1, s2, s3)


GainsT = TypeVar("GainsT")
OptionsT = TypeVar("OptionsT")
OutputT = TypeVar("OutputT")


class SampledController(Generic[GainsT, OptionsT, OutputT]):
    """What the IQV and the CL controller share: the nominal model and gains, the thrust set they saturate
    onto (``controller_set``), the per-period record their ``@scalar`` sample reads, and the digital sample's
    interface (``sampled_step``), which hands the measured state on as ``Measured``."""

    #: "ground" (odometry twist) or "water" (velocity relative to the water); set by the factory
    measured_velocity = "ground"

    def __init__(
        self,
        nominal: VesselParams,
        gains: GainsT,
        limits: tuple[float, float] | None,
        envelope: tuple[float, ...] | None,
    ) -> None:
        self.nominal = nominal
        self.gains = gains
        self.limits = limits
        self._P = nominal.packed
        self._has_limits = limits is not None
        self._E = controller_set(limits, envelope)
        self._options: dict[float, OptionsT] = {}

    def _make_options(self, dt: float) -> OptionsT:
        raise NotImplementedError

    def options(self, dt: float) -> OptionsT:
        """The record the controller's ``@scalar`` sample reads, for samples dt apart (built once per period)."""
        options = self._options.get(dt)
        if options is None:
            options = self._options[dt] = self._make_options(dt)
        return options

    def _saturate(self, tau_u: float, tau_r: float) -> tuple[float, float, bool, bool]:
        return saturate(tau_u, tau_r, self._has_limits, self._E)

    def _sample(
        self, m: Measured, ref: Reference, states: Sequence[float] | None, dt: float, fed_back: tuple[bool, bool]
    ) -> OutputT:
        raise NotImplementedError

    def sampled_step(
        self,
        x: float,
        y: float,
        psi: float,
        u: float,
        v: float,
        r: float,
        ref: Reference,
        states: Sequence[float] | None,
        dt: float,
        saturated: tuple[bool, bool] = (False, False),
    ) -> OutputT:
        """One sample of the digital controller at the measured pose (m, m, rad) and body velocity (m/s, m/s,
        rad/s), with the controller ``states`` before it (None at the first sample), dt (s) after the last.

        ``saturated`` (surge, yaw): the actuators did not achieve the last command (from the achieved
        wrench); with anti-windup those axes' states freeze too. The order of update and act: ``_sample``."""
        return self._sample(Measured(x, y, psi, u, v, r), ref, states, dt, (bool(saturated[0]), bool(saturated[1])))


class IqvController(SampledController[IqvGains, IqvOptions, IqvOutput]):
    """IQV controller with nominal model ``nominal`` (already (1 - W) scaled).

    ``uncertainty`` is W, used only by the bounds modes of Gamma (46)/(55).
    ``limits`` (tau_u_max, tau_r_max) enables the controller-side saturation
    with anti-windup (conditional integration: int(zeta_e) and f_hat are frozen
    while the corresponding command saturates). Off by default (the paper's).
    ``envelope`` (a packed ``iqv_vessel_sim.envelope`` polygon, with ``limits``
    given) saturates onto the thrusters' achievable set instead of the box.
    ``error_rotation`` is the rotation of (17)-(18): "heading" (the body frame,
    default) or "heading_degrees" (the paper-compatibility reading).
    """

    internal_names = IQV_INTERNALS

    def __init__(
        self,
        nominal: VesselParams,
        gains: IqvGains,
        limits: tuple[float, float] | None = None,
        sampled_order: str = "update_then_act",
        integral_init: str = "zero_surface",
        uncertainty: float | None = None,
        error_rotation: str = "heading",
        envelope: tuple[float, ...] | None = None,
    ) -> None:
        require_choice(sampled_order, "controller.sampled_order", SAMPLED_ORDERS)
        require_choice(integral_init, "controller.integral_init", INTEGRAL_INITS)
        require_choice(error_rotation, "controller.error_rotation", ERROR_ROTATIONS)
        super().__init__(nominal, gains, limits, envelope)
        self.sampled_order = sampled_order
        self.integral_init = integral_init
        self.error_rotation = error_rotation
        self.Y23 = nominal.Y23  # Y23_hat = -m23_hat/m22_hat, eq. (6)
        self.N1 = nominal.N1  # N1_hat
        self.N3 = nominal.N3  # N3_hat
        # W/(1-W): relative bound of the parameter errors, for Gamma by (46)/(55)
        self._w_ratio: float | None = None if uncertainty is None else uncertainty / (1.0 - uncertainty)
        # the scalar functions' arguments, fixed at construction
        self._G = gains.packed
        self._mode = gains.mode_code
        self._degrees = error_rotation == "heading_degrees"

    def kernel_arguments(self) -> dict[str, Any]:
        """The leading arguments of ``iqv_sampled`` for this controller (the batch kernel packs them)."""
        return {
            "G": self._G,
            "mode": self._mode,
            "P": self._P,
            "Y23": self.Y23,
            "N1": self.N1,
            "N3": self.N3,
            "w_ratio": self._ratio(),
            "has_limits": self._has_limits,
            "E": self._E,
            "act_first": self.sampled_order == "act_then_update",
            "zero_init": self.integral_init == "zero",
            "degrees": self._degrees,
        }

    def _make_options(self, dt: float) -> IqvOptions:
        """The record ``iqv_sampled`` reads (``options``: once per period)."""
        return IqvOptions(
            self._mode,
            self.Y23,
            self.N1,
            self.N3,
            self._ratio(),
            self._has_limits,
            self._E,
            self.sampled_order == "act_then_update",
            self.integral_init == "zero",
            self._degrees,
            dt,
        )

    def _ratio(self) -> float:
        if self._w_ratio is None:
            if self._mode != 0:
                raise ValueError("controller: gamma_mode 'bounds' needs the model uncertainty W (uncertainty=)")
            return math.nan
        return self._w_ratio

    # -- initial controller states ------------------------------------------------
    def initial_states(self, errors: TrackingErrors) -> list[float]:
        """int(zeta_e)(0) = -zeta_e(0)/lambda (S(0) = 0), or 0; f_hat(0) = 0 (``iqv_initial_states``)."""
        return list(iqv_initial_states(self._G, self.integral_init == "zero", errors.zeta_1e, errors.zeta_3e))

    def start_states(self, x: float, y: float, psi: float, u: float, v: float, r: float, ref: Reference) -> list[float]:
        """Controller states at the first sample (continuous coupling)."""
        return self.initial_states(tracking_errors(self.gains, x, y, psi, u, v, r, ref, self.error_rotation))

    def rates(self, out: IqvOutput, sat_u: bool, sat_r: bool) -> tuple[float, float, float, float]:
        """d/dt of the controller states at an output (continuous coupling)."""
        return self.state_derivative(out.errors, out.S1, out.S2, sat_u, sat_r)

    # -- the robust gains -----------------------------------------------------------
    def _robust_gains(self, u: float, v: float, r: float, e: TrackingErrors) -> tuple[float, float]:
        if self._w_ratio is None:
            raise ValueError("controller: gamma_mode 'bounds' needs the model uncertainty W (uncertainty=)")
        return iqv_robust_gains(
            self._G, self._P, self.Y23, self._w_ratio, u, v, r, e.zeta_1d_dot, e.zeta_1e, e.zeta_3d_dot, e.zeta_3e
        )

    # -- the control law ------------------------------------------------------------
    def law(
        self, u: float, v: float, r: float, e: TrackingErrors, states: Sequence[float]
    ) -> tuple[float, float, float, float]:
        """(tau_u, tau_r, S1, S2) from eqs. (42) and (51) with the given states."""
        return iqv_law(
            self._G,
            self._mode,
            self._P,
            self.Y23,
            self.N1,
            self.N3,
            self._ratio(),
            u,
            v,
            r,
            e.zeta_1d_dot,
            e.zeta_3d_dot,
            e.zeta_1e,
            e.zeta_3e,
            states[0],
            states[1],
            states[2],
            states[3],
        )

    def state_derivative(
        self, e: TrackingErrors, S1: float, S2: float, sat_u: bool = False, sat_r: bool = False
    ) -> tuple[float, float, float, float]:
        """d/dt (int zeta1e, int zeta3e, f_u_hat, f_zeta3_hat): (zeta_1e, zeta_3e, S1/beta1, S2/beta2).

        Frozen axis by axis while that command saturates (anti-windup)."""
        return iqv_state_derivative(self._G, e.zeta_1e, e.zeta_3e, S1, S2, sat_u, sat_r)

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

    def _sample(
        self, m: Measured, ref: Reference, states: Sequence[float] | None, dt: float, fed_back: tuple[bool, bool]
    ) -> IqvOutput:
        """One sample of the digital controller (docs/interpretation.md, 'sampled'; ``iqv_sampled``).

        ``states`` are the controller states before this sample (None at the
        first sample: they are then initialised from it). Update-then-act
        (default): the states first take one Euler step with this sample's
        zeta_e and S (from the states before the update), then tau is computed
        from the updated states. ``act_then_update`` computes tau first.
        The returned ``states`` are those after the update.
        """
        first = states is None
        s0, s1, s2, s3 = (0.0, 0.0, 0.0, 0.0) if states is None else states
        e, out, st = iqv_sampled(
            self._G, self._P, self.options(dt), first, IqvStates(s0, s1, s2, s3), m, Desired.of(ref), *fed_back
        )
        zeta = zeta_from_nu(m.u, m.v, m.r, self.Y23)  # (7)-(9)
        return IqvOutput(out[0], out[1], out[2], out[3], out[4], out[5], zeta, TrackingErrors(*e), st)
