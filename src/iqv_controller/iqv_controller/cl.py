"""The comparison controller "CL": input-output linearisation of a hand point, eqs. (71)-(77).

Specification: docs/cl_controller.md (a reconstruction of the paper's ref. [42]).
The output is a hand point at distance s ahead of the body origin; with the
pivot point x* = m23/m22 (where tau_r does not drive sway) and l_e = s - x*,
the hand-point dynamics are feedback-linearised with a PID-like outer law.

    zeta1 = x + s cos psi,   zeta2 = y + s sin psi
    zeta3 = u cos psi - (v + s r) sin psi,   zeta4 = u sin psi + (v + s r) cos psi
    [zeta3', zeta4'] = [F_zeta3, F_zeta4] + G(psi) [tau_u/m11, tau_r/N3]      (74)
    [tau_u/m11, tau_r/N3] = G^-1 (-F + mu)                                   (75)
    mu = -k_v (zeta_vel - zeta_vel_d) - k_p (zeta_pos - zeta_pos_d) - k_I I + zeta_vel_d'   (76)-(77)

The controller uses its nominal model and the measured velocity; it does not
know the current V (so its nu_r is the measured nu). Controller states: (I1, I2),
I' = zeta_pos - zeta_pos_d, I(0) = 0.

The equations are ``@scalar`` functions over floats (iqv_vessel_sim.scalar):
``hand_point_values``, ``desired_hand_point_values``, ``cl_law`` (71)-(77),
``cl_state_derivative`` and ``cl_sampled`` (one digital sample); ``ClController`` calls them, and the campaigns'
batch kernel compiles the same functions.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

from iqv_controller.errors import PoseErrors, pose_errors
from iqv_controller.iqv import Measured, SampledController, saturate
from iqv_trajectory.reference import Reference
from iqv_vessel_sim.model import HullValues, VesselParams, body_acceleration_of
from iqv_vessel_sim.scalar import scalar
from iqv_vessel_sim.schema import Block, positive_gain

#: The ``controller.gains`` block of the CL controller (scenario files, the node's ``gains.*``
#: parameters and the docs tables); defaults are the Kambara set (79).
CL_GAINS = Block(
    "controller.gains",
    (
        positive_gain("k_vx", 20.0, "1/s", "Velocity gain, x axis (76)."),
        positive_gain("k_vy", 20.0, "1/s", "Velocity gain, y axis (77)."),
        positive_gain("k_px", 2.5, "1/s^2", "Position gain, x axis (76)."),
        positive_gain("k_py", 2.5, "1/s^2", "Position gain, y axis (77)."),
        positive_gain("k_Ix", 0.1, "1/s^3", "Integral gain, x axis (76); k_vx k_px > k_Ix."),
        positive_gain("k_Iy", 0.1, "1/s^3", "Integral gain, y axis (77); k_vy k_py > k_Iy."),
        positive_gain("hand_offset", 1.2, "m", "Hand-point offset s ahead of the body origin."),
    ),
)


@dataclass(frozen=True)
class ClGains:
    """Gains of (76)-(77) and the hand-point offset; units, ranges and meaning in ``CL_GAINS``."""

    k_vx: float = CL_GAINS["k_vx"].default
    k_vy: float = CL_GAINS["k_vy"].default
    k_px: float = CL_GAINS["k_px"].default
    k_py: float = CL_GAINS["k_py"].default
    k_Ix: float = CL_GAINS["k_Ix"].default
    k_Iy: float = CL_GAINS["k_Iy"].default
    hand_offset: float = CL_GAINS["hand_offset"].default

    @property
    def packed(self) -> ClGainValues:
        """(k_vx, k_vy, k_px, k_py, k_Ix, k_Iy, hand_offset) as one record of floats."""
        return ClGainValues(*(float(getattr(self, k)) for k in CL_GAIN_ORDER))


CL_GAIN_ORDER = ("k_vx", "k_vy", "k_px", "k_py", "k_Ix", "k_Iy", "hand_offset")


class ClGainValues(NamedTuple):
    """The CL gains as one record of floats (ClGains.packed), what the ``@scalar`` law takes (units in CL_GAINS)."""

    k_vx: float
    k_vy: float
    k_px: float
    k_py: float
    k_Ix: float
    k_Iy: float
    hand_offset: float


assert ClGainValues._fields == CL_GAIN_ORDER, "ClGainValues must list CL_GAIN_ORDER in order"


def cl_gains_from_config(cfg: Mapping[str, Any], where: str = "controller.gains") -> ClGains:
    gains = ClGains(**CL_GAINS.validate(cfg, where))
    for axis in ("x", "y"):
        kv, kp, ki = (getattr(gains, f"k_{n}{axis}") for n in ("v", "p", "I"))
        if not kv * kp > ki:
            raise ValueError(
                f"{where}.k_I{axis}: the error dynamics e''' + k_v e'' + k_p e' + k_I e = 0 need "
                f"k_v{axis} k_p{axis} > k_I{axis} (Routh-Hurwitz), got {kv} * {kp} <= {ki}"
            )
    return gains


def closed_loop_poles(k_v: float, k_p: float, k_I: float) -> list[complex]:
    """Roots of s^3 + k_v s^2 + k_p s + k_I (the per-axis error dynamics), by numpy."""
    import numpy as np

    return [complex(z) for z in np.roots([1.0, k_v, k_p, k_I])]


class HandPoint(NamedTuple):
    zeta1: float  # m, hand-point x (NED)
    zeta2: float  # m
    zeta3: float  # m/s, hand-point velocity over ground (with the measured velocity)
    zeta4: float  # m/s


def hand_point(x: float, y: float, psi: float, u: float, v: float, r: float, s: float) -> HandPoint:
    return HandPoint(*hand_point_values(x, y, psi, u, v, r, s))


@scalar
def hand_point_values(
    x: float, y: float, psi: float, u: float, v: float, r: float, s: float
) -> tuple[float, float, float, float]:
    """(zeta1, zeta2, zeta3, zeta4): the hand point at s (m) ahead and its velocity over ground."""
    c, sn = math.cos(psi), math.sin(psi)
    w = v + s * r
    return x + s * c, y + s * sn, u * c - w * sn, u * sn + w * c


def desired_hand_point(ref: Reference, s: float) -> tuple[float, float, float, float, float, float]:
    """(zeta1d, zeta2d, zeta3d, zeta4d, zeta3d', zeta4d') from the reference (docs/cl_controller.md)."""
    return desired_hand_point_values(*ClDesired.of(ref), s)


@scalar
def desired_hand_point_values(
    x: float, y: float, x1: float, y1: float, x2: float, y2: float, psi_d: float, r_d: float, r_dd: float, s: float
) -> tuple[float, float, float, float, float, float]:
    """(zeta1d, zeta2d, zeta3d, zeta4d, zeta3d', zeta4d') from the path and the derived heading."""
    c, sn = math.cos(psi_d), math.sin(psi_d)
    return (
        x + s * c,
        y + s * sn,
        x1 - s * r_d * sn,
        y1 + s * r_d * c,
        x2 - s * (r_dd * sn + r_d * r_d * c),
        y2 + s * (r_dd * c - r_d * r_d * sn),
    )


ClLawValues = tuple[
    float,
    float,
    float,
    float,
    tuple[float, float, float, float],
    tuple[float, float, float, float, float, float],
    float,
    float,
]


@scalar
def cl_law(
    G: ClGainValues,
    P: HullValues,
    N3: float,
    l_e: float,
    x: float,
    y: float,
    psi: float,
    u: float,
    v: float,
    r: float,
    px: float,
    py: float,
    px1: float,
    py1: float,
    px2: float,
    py2: float,
    psi_d: float,
    r_d: float,
    r_dd: float,
    I1: float,
    I2: float,
) -> ClLawValues:
    """(tau_u, tau_r, tau_u/m11, tau_r/N3, hand point, desired hand point, mu1, mu2), eqs. (74)-(77).

    G = ClGains.packed, P the nominal model (packed), N3 its N3, l_e = s - x* (m)."""
    s = G.hand_offset
    h = hand_point_values(x, y, psi, u, v, r, s)
    d = desired_hand_point_values(px, py, px1, py1, px2, py2, psi_d, r_d, r_dd, s)
    # drift accelerations -M^-1 (C + D) nu of the nominal model, with nu_r = measured nu (V unknown)
    f_u, f_v, f_r = body_acceleration_of(P, u, v, r, 0.0, 0.0, 0.0)
    a_u = f_u - r * (v + s * r)
    a_w = f_v + s * f_r + r * u
    c, sn = math.cos(psi), math.sin(psi)
    F3 = c * a_u - sn * a_w
    F4 = sn * a_u + c * a_w
    mu1 = -G.k_vx * (h[2] - d[2]) - G.k_px * (h[0] - d[0]) - G.k_Ix * I1 + d[4]  # (76)
    mu2 = -G.k_vy * (h[3] - d[3]) - G.k_py * (h[1] - d[1]) - G.k_Iy * I2 + d[5]  # (77)
    b1, b2 = mu1 - F3, mu2 - F4
    acc_u = c * b1 + sn * b2  # tau_u/m11, G^-1 row 1 (75)
    acc_r = (-sn * b1 + c * b2) / l_e  # tau_r/N3, G^-1 row 2
    return acc_u * P.m11, acc_r * N3, acc_u, acc_r, h, d, mu1, mu2


class ClOptions(NamedTuple):
    """What one CL controller's sample reads besides its gains and nominal model (``ClController.options``)."""

    N3: float  # the nominal N3_hat, eq. (6)
    l_e: float  # m, the hand point's lever of (75)
    has_limits: bool  # the controller saturates onto E, with anti-windup
    E: tuple[float, ...]  # the packed thrust set (iqv_vessel_sim.envelope)
    dt: float  # s, the sample period


class ClStates(NamedTuple):
    """The CL controller's integral states (m s), of (76)-(77)."""

    I1: float
    I2: float


class ClDesired(NamedTuple):
    """The reference at one sample as the CL law reads it: the path's position and first two derivatives,
    and eq. (16)'s heading, yaw rate and its rate."""

    x_d: float  # m
    y_d: float  # m
    x1_d: float  # m/s
    y1_d: float  # m/s
    x2_d: float  # m/s^2
    y2_d: float  # m/s^2
    psi_d: float  # rad
    r_d: float  # rad/s
    r_d_dot: float  # rad/s^2

    @classmethod
    def of(cls, ref: Reference) -> ClDesired:
        p = ref.path
        return cls(p.x, p.y, p.x1, p.y1, p.x2, p.y2, ref.psi_d, ref.r_d, ref.r_d_dot)


@scalar
def cl_sampled(
    G: ClGainValues,
    P: HullValues,
    o: ClOptions,
    st: ClStates,
    m: Measured,
    w: ClDesired,
    fed_back_u: bool,
    fed_back_r: bool,
) -> tuple[ClLawValues, tuple[float, float], tuple[float, float]]:
    """Update-then-act: I += dt (zeta_pos - zeta_pos_d) unless saturating (anti-windup), then the law.

    Returns (cl_law at the new states, the command after saturation, the new (I1, I2))."""
    N3, l_e, has_limits, E, dt = o.N3, o.l_e, o.has_limits, o.E, o.dt
    I1, I2 = st
    x, y, psi, u, v, r = m.x, m.y, m.psi, m.u, m.v, m.r
    px, py, px1, py1, px2, py2 = w.x_d, w.y_d, w.x1_d, w.y1_d, w.x2_d, w.y2_d
    psi_d, r_d, r_dd = w.psi_d, w.r_d, w.r_d_dot
    s = G.hand_offset
    h = hand_point_values(x, y, psi, u, v, r, s)
    d = desired_hand_point_values(px, py, px1, py1, px2, py2, psi_d, r_d, r_dd, s)
    sat_u = sat_r = False
    if has_limits:
        law0 = cl_law(G, P, N3, l_e, x, y, psi, u, v, r, px, py, px1, py1, px2, py2, psi_d, r_d, r_dd, I1, I2)
        _, _, sat_u, sat_r = saturate(law0[0], law0[1], True, E)
        sat_u, sat_r = sat_u or fed_back_u, sat_r or fed_back_r
    if not (sat_u or sat_r):  # the integral's rate, (76)-(77): cl_state_derivative's
        rate = cl_state_derivative(h[0], d[0], h[1], d[1], sat_u, sat_r)
        I1, I2 = I1 + dt * rate[0], I2 + dt * rate[1]
    law = cl_law(G, P, N3, l_e, x, y, psi, u, v, r, px, py, px1, py1, px2, py2, psi_d, r_d, r_dd, I1, I2)
    su, sr, _, _ = saturate(law[0], law[1], has_limits, E)
    return law, (su, sr), (I1, I2)


@scalar
def cl_state_derivative(
    zeta1: float, zeta1d: float, zeta2: float, zeta2d: float, sat_u: bool, sat_r: bool
) -> tuple[float, float]:
    """d/dt (I1, I2) = zeta_pos - zeta_pos_d (m); both frozen while either command saturates (anti-windup)."""
    if sat_u or sat_r:
        return 0.0, 0.0
    return zeta1 - zeta1d, zeta2 - zeta2d


CL_INTERNALS = (
    "zeta1",
    "zeta2",
    "zeta3",
    "zeta4",
    "zeta1d",
    "zeta2d",
    "zeta3d",
    "zeta4d",
    "mu1",
    "mu2",
    "I1",
    "I2",
    "tau_u_norm",
    "tau_r_norm",
    "tau_u_unsat",
    "tau_r_unsat",
)


class ClOutput(NamedTuple):
    tau_u: float  # N
    tau_r: float  # N m
    tau_u_unsat: float
    tau_r_unsat: float
    hand: HandPoint
    desired: tuple[float, float, float, float, float, float]
    mu: tuple[float, float]  # m/s^2
    normalised: tuple[float, float]  # (tau_u/m11 m/s^2, tau_r/N3 rad/s^2), the law's output (75)
    errors: PoseErrors
    states: tuple[float, float]  # (I1, I2), m s

    def internals(self) -> tuple[float, ...]:
        """Values named by CL_INTERNALS."""
        h, d = self.hand, self.desired
        return (
            h.zeta1,
            h.zeta2,
            h.zeta3,
            h.zeta4,
            d[0],
            d[1],
            d[2],
            d[3],
            self.mu[0],
            self.mu[1],
            self.states[0],
            self.states[1],
            self.normalised[0],
            self.normalised[1],
            self.tau_u_unsat,
            self.tau_r_unsat,
        )


class ClController(SampledController[ClGains, ClOptions, ClOutput]):
    """CL controller with nominal model ``nominal``; optional thrust limits with anti-windup.

    ``envelope`` (a packed ``iqv_vessel_sim.envelope`` polygon, with ``limits`` given): saturate onto
    the thrusters' achievable set instead of the box."""

    internal_names = CL_INTERNALS

    def __init__(
        self,
        nominal: VesselParams,
        gains: ClGains,
        limits: tuple[float, float] | None = None,
        envelope: tuple[float, ...] | None = None,
    ) -> None:
        super().__init__(nominal, gains, limits, envelope)
        self.pivot = nominal.m23 / nominal.m22  # x* (m)
        self.l_e = gains.hand_offset - self.pivot  # m
        if abs(self.l_e) < 1e-6:
            raise ValueError(
                f"controller.gains.hand_offset: must differ from the pivot point x* = m23/m22 = {self.pivot:.4g} m "
                "(G(psi) is singular there)"
            )

        self._G = gains.packed

    def kernel_arguments(self) -> dict[str, Any]:
        """The leading arguments of ``cl_sampled`` for this controller (the batch kernel packs them)."""
        return {
            "G": self._G,
            "P": self._P,
            "N3": self.nominal.N3,
            "l_e": self.l_e,
            "has_limits": self._has_limits,
            "E": self._E,
        }

    def _make_options(self, dt: float) -> ClOptions:
        """The record ``cl_sampled`` reads (``options``: once per period)."""
        return ClOptions(self.nominal.N3, self.l_e, self._has_limits, self._E, dt)

    def start_states(self, *_: Any) -> list[float]:
        return [0.0, 0.0]

    def _law(
        self, x: float, y: float, psi: float, u: float, v: float, r: float, ref: Reference, states: Sequence[float]
    ) -> tuple[float, float, float, float, HandPoint, tuple[float, ...], tuple[float, float]]:
        tau_u, tau_r, acc_u, acc_r, h, d, mu1, mu2 = cl_law(
            self._G, self._P, self.nominal.N3, self.l_e, x, y, psi, u, v, r, *ClDesired.of(ref), states[0], states[1]
        )
        return tau_u, tau_r, acc_u, acc_r, HandPoint(*h), d, (mu1, mu2)

    def output(
        self, x: float, y: float, psi: float, u: float, v: float, r: float, ref: Reference, states: Sequence[float]
    ) -> tuple[ClOutput, bool, bool]:
        tau_u, tau_r, acc_u, acc_r, h, d, mu = self._law(x, y, psi, u, v, r, ref, states)
        su, sr, sat_u, sat_r = self._saturate(tau_u, tau_r)
        out = ClOutput(su, sr, tau_u, tau_r, h, d, mu, (acc_u, acc_r), pose_errors(x, y, psi, ref), tuple(states))  # type: ignore[arg-type]
        return out, sat_u, sat_r

    def rates(self, out: ClOutput, sat_u: bool, sat_r: bool) -> tuple[float, float]:
        """I' = zeta_pos - zeta_pos_d; both frozen while either command saturates (anti-windup)."""
        return cl_state_derivative(out.hand.zeta1, out.desired[0], out.hand.zeta2, out.desired[1], sat_u, sat_r)

    def _sample(
        self, m: Measured, ref: Reference, states: Sequence[float] | None, dt: float, fed_back: tuple[bool, bool]
    ) -> ClOutput:
        """Update-then-act, like the IQV controller: I += dt (zeta_pos - zeta_pos_d), then the law (``cl_sampled``);
        with anti-windup the integrals freeze while a command saturates or ``fed_back`` says one did."""
        I1, I2 = (0.0, 0.0) if states is None else states
        law, cmd, st = cl_sampled(self._G, self._P, self.options(dt), ClStates(I1, I2), m, ClDesired.of(ref), *fed_back)
        return ClOutput(
            cmd[0],
            cmd[1],
            law[0],
            law[1],
            HandPoint(*law[4]),
            law[5],
            (law[6], law[7]),
            (law[2], law[3]),
            pose_errors(m.x, m.y, m.psi, ref),
            st,
        )
