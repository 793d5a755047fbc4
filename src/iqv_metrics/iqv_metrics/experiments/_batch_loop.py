"""The batch kernel's loop (compiled by ``batch._compile``; see the batch module's docstring).

Only sequencing lives here, in the order of ``engine._run_sampled``; each equation
is the ``@scalar`` function of the package that owns it. Imported (with numba) only
when a batch is first run.
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from iqv_controller.cl import cl_sampled
from iqv_controller.errors import pose_error_values
from iqv_controller.factory import sensed_velocity_values
from iqv_controller.iqv import iqv_sampled
from iqv_metrics.evaluation.metrics import metric_integrands, pairwise_sum, trapezoid_increment
from iqv_metrics.experiments.batch import (
    CTRL_IQV,
    DIVERGENCE_LIMIT,
    F_BIAS,
    F_CTRL_TR,
    F_CTRL_TU,
    F_DT,
    F_GAINS,
    F_L_E,
    F_N1,
    F_N3,
    F_NOMINAL,
    F_PATH,
    F_PLANT,
    F_START,
    F_TAU_R_MAX,
    F_TAU_R_PLANT,
    F_TAU_U_MAX,
    F_TAU_U_PLANT,
    F_U_MAX,
    F_V_MAX,
    F_VX,
    F_VY,
    F_W_RATIO,
    F_Y23,
    I_ACT_FIRST,
    I_CTRL,
    I_DEGREES,
    I_LIMITS,
    I_MODE,
    I_PATH,
    I_PLANT_SAT,
    I_STEPS,
    I_TERMS,
    I_WATER,
    I_ZERO_INIT,
)
from iqv_trajectory.reference import reference_values
from iqv_trajectory.trajectories import circle_path, cycloid_path, figure_eight_path, linear_path
from iqv_vessel_sim.current import current_in_body
from iqv_vessel_sim.model import clamp_wrench, kinetic_energy_of
from iqv_vessel_sim.sim.disturbances import sinusoid
from iqv_vessel_sim.sim.integrators import BS3_C2, BS3_C3, bs3_update
from iqv_vessel_sim.sim.plant import plant_derivative, state_sane

N_METRICS = 13  # len(METRIC_LABELS)
MIA_UE, MIA_RE, MIAC_TU_NORM, MIAC_TR_NORM, RMS_E = 5, 6, 11, 12, 9


def _force(fl, it, terms, axis, t):
    """f_E on one axis at t: bias + the sinusoid terms, in the order of BodyDisturbance."""
    total = fl[F_BIAS + axis]
    for j in range(it[I_TERMS + axis]):
        total += sinusoid(terms[axis, j, 0], terms[axis, j, 1], terms[axis, j, 2], terms[axis, j, 3] != 0.0, t)
    return total


def _derivative(fl, it, terms, P, t, psi, u, v, r, tau_u, tau_r):
    """Plant.derivative: the plant's d/dt (x, y, psi, u, v, r) with tau held."""
    return plant_derivative(
        P,
        psi,
        u,
        v,
        r,
        tau_u + _force(fl, it, terms, 0, t),
        _force(fl, it, terms, 1, t),
        tau_r + _force(fl, it, terms, 2, t),
        fl[F_VX],
        fl[F_VY],
    )


def _path(code, fl, t):
    p = F_PATH
    if code == 0:
        return linear_path(t, fl[p], fl[p + 1], fl[p + 2], fl[p + 3])
    if code == 1:
        return cycloid_path(t, fl[p], fl[p + 1], fl[p + 2], fl[p + 3], fl[p + 4])
    if code == 2:
        return circle_path(t, fl[p], fl[p + 1], fl[p + 2], fl[p + 3], fl[p + 4])
    return figure_eight_path(t, fl[p], fl[p + 1], fl[p + 2], fl[p + 3], fl[p + 4])


def run_one(fl, it, terms, out):
    """One run: out[:] = metrics (METRIC_LABELS order), limit columns, diverged_at (NaN: none)."""
    P = fl[F_PLANT : F_PLANT + 18]
    Pn = fl[F_NOMINAL : F_NOMINAL + 18]
    G = fl[F_GAINS : F_GAINS + 11]
    dt = fl[F_DT]
    n = it[I_STEPS]
    iqv = it[I_CTRL] == CTRL_IQV
    has_limits = it[I_LIMITS] != 0
    plant_sat = it[I_PLANT_SAT] != 0
    water = it[I_WATER] != 0
    V_x, V_y = fl[F_VX], fl[F_VY]
    x, y, psi = fl[F_START], fl[F_START + 1], fl[F_START + 2]
    u, v, r = fl[F_START + 3], fl[F_START + 4], fl[F_START + 5]
    held = psi  # ReferenceGenerator(initial_heading = start psi)
    first = True
    s0 = s1 = s2 = s3 = 0.0  # IQV states
    I1 = I2 = 0.0  # CL states
    # the trapezoids of every metric (rows 0-12) and the times above each limit (13-16), summed at
    # the end in numpy's pairwise order: the kernel's metrics are then the engine's bit for bit
    parts = np.empty((N_METRICS + 4, max(n, 1)))
    prev = [0.0] * N_METRICS
    limits = (fl[F_U_MAX], fl[F_V_MAX], fl[F_TAU_U_MAX], fl[F_TAU_R_MAX])
    peaks = [0.0, 0.0, 0.0, 0.0]
    prev_over = [False, False, False, False]
    t_prev = 0.0
    for k in range(n + 1):
        t = k * dt
        px, py, px1, py1, px2, py2, px3, py3 = _path(it[I_PATH], fl, t)
        psi_d, u_d, u_d_dot, r_d, r_d_dot = reference_values(px1, py1, px2, py2, px3, py3, held)
        held = psi_d
        um, vm = sensed_velocity_values(water, V_x, V_y, psi, u, v)
        if iqv:
            e, o, st = iqv_sampled(
                G,
                it[I_MODE],
                Pn,
                fl[F_Y23],
                fl[F_N1],
                fl[F_N3],
                fl[F_W_RATIO],
                has_limits,
                fl[F_CTRL_TU],
                fl[F_CTRL_TR],
                it[I_ACT_FIRST] != 0,
                it[I_ZERO_INIT] != 0,
                first,
                s0,
                s1,
                s2,
                s3,
                x,
                y,
                psi,
                um,
                vm,
                r,
                px,
                py,
                psi_d,
                u_d,
                u_d_dot,
                r_d,
                r_d_dot,
                px1,
                py1,
                it[I_DEGREES] != 0,
                dt,
                False,
                False,
            )
            s0, s1, s2, s3 = st
            x_E, y_E, psi_e, x_e, y_e = e[0], e[1], e[2], e[3], e[4]
            zeta_1d, zeta_3d = e[5], e[6]
            tau_u, tau_r = o[0], o[1]
            norm_u = norm_r = 0.0
        else:
            law, cmd, ist = cl_sampled(
                G,
                Pn,
                fl[F_N3],
                fl[F_L_E],
                has_limits,
                fl[F_CTRL_TU],
                fl[F_CTRL_TR],
                I1,
                I2,
                x,
                y,
                psi,
                um,
                vm,
                r,
                px,
                py,
                px1,
                py1,
                px2,
                py2,
                psi_d,
                r_d,
                r_d_dot,
                dt,
                False,
                False,
            )
            I1, I2 = ist
            x_E, y_E, psi_e, x_e, y_e = pose_error_values(x, y, psi, px, py, psi_d, False)
            zeta_1d = zeta_3d = 0.0
            tau_u, tau_r = cmd[0], cmd[1]
            norm_u, norm_r = law[2], law[3]
        first = False
        if plant_sat:
            ap_u, ap_r = clamp_wrench(tau_u, tau_r, fl[F_TAU_U_PLANT], fl[F_TAU_R_PLANT])
        else:
            ap_u, ap_r = tau_u, tau_r
        # metrics of eq. (68): running trapezoids over t_k = k dt
        if V_x == 0.0 and V_y == 0.0:
            u_r, v_r = u, v
        else:
            vc_u, vc_v = current_in_body(math.cos(psi), math.sin(psi), V_x, V_y)
            u_r, v_r = u - vc_u, v - vc_v
        cur = metric_integrands(
            x_E,
            y_E,
            psi_e,
            x_e,
            y_e,
            u - zeta_1d,
            r - zeta_3d,
            ap_u,
            ap_r,
            kinetic_energy_of(P, u_r, v_r, r),
            norm_u,
            norm_r,
        )
        signals = (u, v, tau_u, tau_r)  # the limit report: velocities and the commanded wrench
        for j in range(N_METRICS):
            if k > 0:
                parts[j, k - 1] = trapezoid_increment(prev[j], cur[j], t_prev, t)
            prev[j] = cur[j]
        for j in range(4):
            a = abs(signals[j])
            if k > 0:  # limits.time_above: diff(t) * (|s_k| > limit)
                parts[N_METRICS + j, k - 1] = (t - t_prev) * (1.0 if prev_over[j] else 0.0)
            prev_over[j] = a > limits[j]
            if a > peaks[j]:
                peaks[j] = a
        t_prev = t
        if k == n:
            break
        # one Bogacki-Shampine step with the wrench held (integrators.rk3_step)
        h2, h3 = BS3_C2 * dt, BS3_C3 * dt
        a = _derivative(fl, it, terms, P, t, psi, u, v, r, ap_u, ap_r)
        b = _derivative(
            fl, it, terms, P, t + h2, psi + h2 * a[2], u + h2 * a[3], v + h2 * a[4], r + h2 * a[5], ap_u, ap_r
        )
        c = _derivative(
            fl, it, terms, P, t + h3, psi + h3 * b[2], u + h3 * b[3], v + h3 * b[4], r + h3 * b[5], ap_u, ap_r
        )
        x = bs3_update(x, dt, a[0], b[0], c[0])
        y = bs3_update(y, dt, a[1], b[1], c[1])
        psi = bs3_update(psi, dt, a[2], b[2], c[2])
        u = bs3_update(u, dt, a[3], b[3], c[3])
        v = bs3_update(v, dt, a[4], b[4], c[4])
        r = bs3_update(r, dt, a[5], b[5], c[5])
        if not state_sane(x, y, psi, u, v, r, DIVERGENCE_LIMIT):
            out[:] = math.nan
            out[out.shape[0] - 1] = (k + 1) * dt
            return
    span = n * dt - 0.0  # t_n - t_0
    for j in range(N_METRICS):
        out[j] = pairwise_sum(parts[j], n) / span
    out[RMS_E] = math.sqrt(out[RMS_E])
    if not iqv:
        out[MIA_UE] = math.nan
        out[MIA_RE] = math.nan
    else:
        out[MIAC_TU_NORM] = math.nan
        out[MIAC_TR_NORM] = math.nan
    for j in range(4):
        out[N_METRICS + 2 * j] = peaks[j]
        out[N_METRICS + 2 * j + 1] = pairwise_sum(parts[N_METRICS + j], n)
    out[out.shape[0] - 1] = math.nan


def run_many(fl, it, terms, out):
    """run_one over the rows, in parallel (numba.prange)."""
    for i in prange(fl.shape[0]):
        run_one(fl[i], it[i], terms[i], out[i])
