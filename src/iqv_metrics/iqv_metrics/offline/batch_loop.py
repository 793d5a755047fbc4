"""The batch kernel's loop (compiled by ``batch._compile``; see the batch module's docstring).

Only sequencing lives here, in the order of ``engine._run_sampled`` and
``engine._run_continuous``; each equation is the ``@scalar`` function of the package
that owns it. Imported (with numba) only when a batch is first run.

The run's parameters are read out of the packed rows once, before the time loop, into
scalars and records (the vessel models, the gains and the sensor model as the NamedTuples
the scalar functions take, read by ``record_reader``'s functions generated from the records'
fields; the other values at the layout's named offsets): inside the loop the only arrays are
the disturbance terms and the small buffers of the running sums, so the compiler keeps the
parameters in registers and no array reference is counted per call.
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from iqv_controller.cl import ClDesired, ClGainValues, ClOptions, ClStates, cl_law, cl_sampled, cl_state_derivative
from iqv_controller.errors import pose_error_values_at
from iqv_controller.factory import sensed_velocity_values
from iqv_controller.iqv import (
    Desired,
    IqvGainValues,
    IqvOptions,
    IqvStates,
    Measured,
    iqv_errors,
    iqv_errors_at,
    iqv_initial_states,
    iqv_law,
    iqv_sampled_at,
    iqv_state_derivative,
    saturate,
)
from iqv_metrics.evaluation.metrics import (
    LIMIT_SIGNALS,
    N_METRICS,
    PAIRWISE_BLOCK,
    block_sum,
    finish_metrics,
    metric_integrands,
    pairwise_plan,
    time_above_increment,
    trapezoid_increment,
)
from iqv_metrics.offline.layout import (
    COUPLING_CONTINUOUS,
    CTRL_IQV,
    F_AFTER,
    F_BIAS,
    F_DEADBAND,
    F_DT,
    F_ENVELOPE,
    F_GAINS,
    F_L_E,
    F_N1,
    F_N3,
    F_NOMINAL,
    F_PATH,
    F_PLANT,
    F_SENSORS,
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
    I_COUPLING,
    I_CTRL,
    I_CTRL_STEPS,
    I_DEGREES,
    I_LATENCY,
    I_LIMITS,
    I_MODE,
    I_PATH,
    I_PLANT_SAT,
    I_SEED,
    I_SENSING,
    I_STEPS,
    I_TERMS,
    I_WATER,
    I_ZERO_INIT,
    N_REFERENCE,
    R_PSI_D,
    SensorValues,
)
from iqv_trajectory.reference import reference_values
from iqv_trajectory.trajectories import circle_path, cycloid_path, figure_eight_path, linear_path
from iqv_vessel_sim.current import water_relative_velocity
from iqv_vessel_sim.envelope import ENVELOPE_FLOATS
from iqv_vessel_sim.model import DIVERGENCE_LIMIT, HullValues, clamp_wrench, kinetic_energy_of
from iqv_vessel_sim.sim.disturbances import sinusoid
from iqv_vessel_sim.sim.integrators import BS3_C2, BS3_C3, bs3_update
from iqv_vessel_sim.sim.plant import deadband, plant_rates, state_sane
from iqv_vessel_sim.sim.sensors import CH_DRIFT_X, CH_DRIFT_Y, gauss_markov, measurement, sample_dropped

N_SUMS = N_METRICS + len(LIMIT_SIGNALS)  # the metrics' trapezoids and the times above the limits


def _block_reader(name, width, callee, namespace, doc):
    """A function name(a, o) -> callee(a[o], ..., a[o + width - 1]) (callee "" for a plain tuple), generated:
    numba needs the values named one by one (a slice unpacked into a record does not compile)."""
    values = "".join(f"a[o + {i}], " for i in range(width))
    source = f"def {name}(a, o):\n    return {callee}({values})\n"
    namespace = {**namespace, "__name__": __name__}
    exec(compile(source, f"<{name}>", "exec"), namespace)
    reader = namespace[name]
    reader.__doc__ = doc
    return reader


def record_reader(record):
    """A function (a, o) -> record(a[o], a[o + 1], ...): a record block of a packed row (layout) read back
    as its record, one value per field. Generated from the record's fields, so no count or index is kept here."""
    width = len(record._fields)
    doc = f"The {width} values at a[o:] as {record.__name__} (generated: record_reader)."
    return _block_reader(f"_read_{record.__name__}", width, "record", {"record": record}, doc)


def floats_reader(width, name):
    """A function (a, o) -> (a[o], ..., a[o + width - 1]): a block of a packed row read back as a tuple of
    floats."""
    return _block_reader(name, width, "", {}, f"The {width} values at a[o:] as a tuple (generated: floats_reader).")


_model = record_reader(HullValues)  # the packed model parameters (VesselParams.packed)
_gains = record_reader(IqvGainValues)  # the packed IQV gains
_cl_gains = record_reader(ClGainValues)  # the packed CL gains, in the same block
_sensors = record_reader(SensorValues)  # the sensor model
# the packed thrust set (iqv_vessel_sim.envelope), a tuple as the controllers hold it: as an array (a copy of
# the row's block), every sample counted a reference on it where the options and the law's arguments pass it
_envelope = floats_reader(ENVELOPE_FLOATS, "_read_envelope")


def _force(bias, terms, axis, count, t):
    """f_E on one axis at t: bias + the sinusoid terms, in the order of BodyDisturbance."""
    total = bias
    for j in range(count):
        total += sinusoid(terms[axis, j, 0], terms[axis, j, 1], terms[axis, j, 2], terms[axis, j, 3] != 0.0, t)
    return total


def _forces(bias, counts, terms, t):
    """f_E = (f_u, f_v, f_r) at t (BodyDisturbance)."""
    return (
        _force(bias[0], terms, 0, counts[0], t),
        _force(bias[1], terms, 1, counts[1], t),
        _force(bias[2], terms, 2, counts[2], t),
    )


def _step_forces(bias, counts, terms, t, h2, h3):
    """f_E at the three rk3 stages t, t + h2, t + h3 of a step, evaluated now (a run without a table).

    A run with a table reads it in run_one itself: a helper taking the table (an inlined one binds its
    array arguments) counted a reference on it at every stage of every step, since LLVM merges the
    branches' decrements and the reference-count pruning no longer pairs them."""
    return _forces(bias, counts, terms, t), _forces(bias, counts, terms, t + h2), _forces(bias, counts, terms, t + h3)


def fill_forces(fl, it, terms, table):
    """table[k, s] = f_E at stage s (t_k, t_k + h2, t_k + h3) of step k = 0..n-1, as run_one's times."""
    bias = (fl[F_BIAS], fl[F_BIAS + 1], fl[F_BIAS + 2])
    counts = (it[I_TERMS], it[I_TERMS + 1], it[I_TERMS + 2])
    dt = fl[F_DT]
    h2, h3 = BS3_C2 * dt, BS3_C3 * dt
    for k in range(it[I_STEPS]):
        t = k * dt
        table[k, 0, 0], table[k, 0, 1], table[k, 0, 2] = _forces(bias, counts, terms, t)
        table[k, 1, 0], table[k, 1, 1], table[k, 1, 2] = _forces(bias, counts, terms, t + h2)
        table[k, 2, 0], table[k, 2, 1], table[k, 2, 2] = _forces(bias, counts, terms, t + h3)


def _derivative(P, f, V_x, V_y, c, sn, u, v, r, tau_u, tau_r):
    """Plant.derivative: the plant's d/dt (x, y, psi, u, v, r) with tau held and f_E = f, at the heading
    whose cosine and sine are (c, sn)."""
    return plant_rates(P, c, sn, u, v, r, tau_u + f[0], f[1], tau_r + f[2], V_x, V_y)


def _held_step(P, V_x, V_y, dt, h2, h3, fa, fb, fc, x, y, psi, cos_psi, sin_psi, u, v, r, ap_u, ap_r):
    """One Bogacki-Shampine plant step with the wrench held, (cos_psi, sin_psi) the cosine and sine of psi: the
    sampled coupling's step of run_one, expression for expression."""
    a = _derivative(P, fa, V_x, V_y, cos_psi, sin_psi, u, v, r, ap_u, ap_r)
    pb = psi + h2 * a[2]
    b = _derivative(
        P, fb, V_x, V_y, math.cos(pb), math.sin(pb), u + h2 * a[3], v + h2 * a[4], r + h2 * a[5], ap_u, ap_r
    )
    pc = psi + h3 * b[2]
    c = _derivative(
        P, fc, V_x, V_y, math.cos(pc), math.sin(pc), u + h3 * b[3], v + h3 * b[4], r + h3 * b[5], ap_u, ap_r
    )
    return (
        bs3_update(x, dt, a[0], b[0], c[0]),
        bs3_update(y, dt, a[1], b[1], c[1]),
        bs3_update(psi, dt, a[2], b[2], c[2]),
        bs3_update(u, dt, a[3], b[3], c[3]),
        bs3_update(v, dt, a[4], b[4], c[4]),
        bs3_update(r, dt, a[5], b[5], c[5]),
    )


def _path(code, pp, t):
    if code == 0:
        return linear_path(t, pp[0], pp[1], pp[2], pp[3])
    if code == 1:
        return cycloid_path(t, pp[0], pp[1], pp[2], pp[3], pp[4])
    if code == 2:
        return circle_path(t, pp[0], pp[1], pp[2], pp[3], pp[4])
    return figure_eight_path(t, pp[0], pp[1], pp[2], pp[3], pp[4])


def _reference(code, pp, t, held):
    """The reference at t from the held heading (ReferenceGenerator), as layout.REFERENCE_COLUMNS."""
    px, py, px1, py1, px2, py2, px3, py3 = _path(code, pp, t)
    psi_d, u_d, u_d_dot, r_d, r_d_dot = reference_values(px1, py1, px2, py2, px3, py3, held)
    return px, py, px1, py1, px2, py2, psi_d, u_d, u_d_dot, r_d, r_d_dot


def _stage_reference(reffed, ref, j, stage, code, pp, t, held):
    """The reference at sample j, rk3 stage ``stage`` (time t): from the batch's table of this trajectory
    and time grid (fill_reference), or evaluated now when the run has none (``reffed`` False)."""
    if reffed:  # element by element: a row view would count a reference on the shared table each step
        return (
            ref[j, stage, 0], ref[j, stage, 1], ref[j, stage, 2], ref[j, stage, 3], ref[j, stage, 4],
            ref[j, stage, 5], ref[j, stage, 6], ref[j, stage, 7], ref[j, stage, 8], ref[j, stage, 9],
            ref[j, stage, 10],
        )  # fmt: skip
    return _reference(code, pp, t, held)


def _put(table, j, stage, w):
    for c in range(N_REFERENCE):
        table[j, stage, c] = w[c]


def fill_reference(fl, it, table):
    """table[j, s] = the reference run_one reads at its j-th sample (s = 0) and, in the continuous coupling,
    at the stages t_j + h2, t_j + h3 (s = 1, 2; a batch without a continuous run has stage 0 only,
    batch.reference_stages): the same calls at the same times in the same order, the
    held heading carried through them as run_one carries it, so the values are the run's own."""
    code = it[I_PATH]
    pp = (fl[F_PATH], fl[F_PATH + 1], fl[F_PATH + 2], fl[F_PATH + 3], fl[F_PATH + 4], fl[F_PATH + 5])
    dt, n, m = fl[F_DT], it[I_STEPS], it[I_CTRL_STEPS]
    h2, h3 = BS3_C2 * dt, BS3_C3 * dt
    held = fl[F_START + 2]  # ReferenceGenerator(initial_heading = start psi)
    if it[I_COUPLING] != COUPLING_CONTINUOUS:
        for j in range(n // m + 1):
            w = _reference(code, pp, (j * m) * dt, held)
            held = w[R_PSI_D]
            _put(table, j, 0, w)
        return
    held = _reference(code, pp, 0.0, held)[R_PSI_D]  # controller.start_states at refgen(0.0)
    for k in range(n + 1):
        t = k * dt
        w = _reference(code, pp, t, held)
        held = w[R_PSI_D]
        _put(table, k, 0, w)
        if k < n:
            w = _reference(code, pp, t + h2, held)
            held = w[R_PSI_D]
            _put(table, k, 1, w)
            w = _reference(code, pp, t + h3, held)
            held = w[R_PSI_D]
            _put(table, k, 2, w)


def _leaf_full(leaf, partial, merges, top, li, count, lo, hi):
    """Leaf li full (count values in rows lo..hi-1 of leaf): summed onto the stacks of partial sums at top,
    and the pair sums it completes made (the plan of metrics.pairwise_plan), so the sums are numpy's np.sum
    of the values bit for bit. Returns the new (top, li).

    run_one counts the values in scalars and calls this only when a leaf is full (once every
    PAIRWISE_BLOCK values): passing the arrays to a helper at every value counted a reference on each of
    them twice a step."""
    for j in range(lo, hi):
        partial[j, top] = block_sum(leaf[j], count)
    top += 1
    for _ in range(merges[li]):
        for j in range(lo, hi):
            partial[j, top - 2] = partial[j, top - 2] + partial[j, top - 1]
        top -= 1
    return top, li + 1


def _output(iqv, law, w, x, y, psi, cos_psi, sin_psi, u, v, r, c0, c1, c2, c3):
    """controller.output at a state with given controller states (the continuous coupling's evaluate);
    (cos_psi, sin_psi) the cosine and sine of psi, which the plant's derivative at the same stage shares.

    law: the controller's fixed arguments (run_one); w: the reference (_reference). Returns the reference's
    heading (held on), the command (after the controller's saturation), the errors (x_E, y_E, psi_e, x_e,
    y_e), the virtual velocities (zeta_1d, zeta_3d; 0 for CL), CL's normalised command (0 for IQV) and the
    controller states' rates."""
    G, Gc, mode, Pn, Y23, N1, N3, w_ratio, l_e, has_limits, E, degrees, water, V_x, V_y = law
    px, py, px1, py1, px2, py2, psi_d, u_d, u_d_dot, r_d, r_d_dot = w
    um, vm = sensed_velocity_values(water, V_x, V_y, psi, u, v)
    if iqv:
        e = iqv_errors_at(
            G.k_x, G.k_psi, degrees, x, y, psi, cos_psi, sin_psi, um, vm, r, px, py, psi_d, u_d, u_d_dot, r_d,
            r_d_dot, px1, py1,
        )  # fmt: skip
        tau_u, tau_r, S1, S2 = iqv_law(
            G, mode, Pn, Y23, N1, N3, w_ratio, um, vm, r, e[7], e[8], e[9], e[10], c0, c1, c2, c3
        )
        su, sr, sat_u, sat_r = saturate(tau_u, tau_r, has_limits, E)
        d0, d1, d2, d3 = iqv_state_derivative(G, e[9], e[10], S1, S2, sat_u, sat_r)
        return psi_d, su, sr, e[0], e[1], e[2], e[3], e[4], e[5], e[6], 0.0, 0.0, d0, d1, d2, d3
    lv = cl_law(Gc, Pn, N3, l_e, x, y, psi, um, vm, r, px, py, px1, py1, px2, py2, psi_d, r_d, r_d_dot, c0, c1)
    su, sr, sat_u, sat_r = saturate(lv[0], lv[1], has_limits, E)
    h, d = lv[4], lv[5]
    d0, d1 = cl_state_derivative(h[0], d[0], h[1], d[1], sat_u, sat_r)
    x_E, y_E, psi_e, x_e, y_e = pose_error_values_at(x, y, psi, cos_psi, sin_psi, px, py, psi_d, False)
    return psi_d, su, sr, x_E, y_E, psi_e, x_e, y_e, 0.0, 0.0, lv[2], lv[3], d0, d1, 0.0, 0.0


def _sample(iqv, law, opts, first, c0, c1, c2, c3, xm, ym, psim, cm, sm, um, vm, rm, x, y, psi, cos_psi, sin_psi, w):
    """One sample of the digital controller (options opts: IqvOptions) from the measurement (xm, ym, psim,
    um, vm, rm; (cm, sm) the cosine and sine of psim) and the reference w (_reference): the new controller
    states, the pose errors (x_E, y_E, psi_e, x_e, y_e), the virtual velocities (0 for CL), the command and
    CL's normalised command (0 for IQV). (cos_psi, sin_psi): the cosine and sine of the true psi."""
    G, Gc, mode, Pn, Y23, N1, N3, w_ratio, l_e, has_limits, E, degrees, water, V_x, V_y = law
    px, py, px1, py1, px2, py2, psi_d, u_d, u_d_dot, r_d, r_d_dot = w
    if iqv:
        e, ov, st = iqv_sampled_at(
            G,
            Pn,
            opts,
            first,
            IqvStates(c0, c1, c2, c3),
            Measured(xm, ym, psim, um, vm, rm),
            cm,
            sm,
            Desired(px, py, psi_d, u_d, u_d_dot, r_d, r_d_dot, px1, py1),
            False,
            False,
        )
        return st[0], st[1], st[2], st[3], e[0], e[1], e[2], e[3], e[4], e[5], e[6], ov[0], ov[1], 0.0, 0.0
    lv, cmd, ist = cl_sampled(
        Gc,
        Pn,
        ClOptions(N3, l_e, has_limits, E, opts.dt),
        ClStates(c0, c1),
        Measured(xm, ym, psim, um, vm, rm),
        ClDesired(px, py, px1, py1, px2, py2, psi_d, r_d, r_d_dot),
        False,
        False,
    )
    x_E, y_E, psi_e, x_e, y_e = pose_error_values_at(x, y, psi, cos_psi, sin_psi, px, py, psi_d, False)
    return ist[0], ist[1], 0.0, 0.0, x_E, y_E, psi_e, x_e, y_e, 0.0, 0.0, cmd[0], cmd[1], lv[2], lv[3]


def run_one(fl, it, terms, table, ref, out):
    """One run: out[:] = metrics (METRIC_LABELS order), limit columns, diverged_at (NaN: none).

    table: the disturbance at every stage (fill_forces), shared by the batch's runs with the same
    disturbance and time grid, or an empty array (the run evaluates its own); ref: the reference at
    every sample (and stage), shared likewise (fill_reference), or empty."""
    P = _model(fl, F_PLANT)
    Pn = _model(fl, F_NOMINAL)
    G = _gains(fl, F_GAINS)  # the IQV gains (their record); Gc the same slots as the CL gains
    Gc = _cl_gains(fl, F_GAINS)
    pp = (fl[F_PATH], fl[F_PATH + 1], fl[F_PATH + 2], fl[F_PATH + 3], fl[F_PATH + 4], fl[F_PATH + 5])
    code = it[I_PATH]
    bias = (fl[F_BIAS], fl[F_BIAS + 1], fl[F_BIAS + 2])
    counts = (it[I_TERMS], it[I_TERMS + 1], it[I_TERMS + 2])
    dt = fl[F_DT]
    n = it[I_STEPS]
    continuous = it[I_COUPLING] == COUPLING_CONTINUOUS
    iqv = it[I_CTRL] == CTRL_IQV
    mode = it[I_MODE]
    has_limits = it[I_LIMITS] != 0
    act_first = it[I_ACT_FIRST] != 0
    zero_init = it[I_ZERO_INIT] != 0
    degrees = it[I_DEGREES] != 0
    plant_sat = it[I_PLANT_SAT] != 0
    water = it[I_WATER] != 0
    Y23, N1, N3, w_ratio, l_e = fl[F_Y23], fl[F_N1], fl[F_N3], fl[F_W_RATIO], fl[F_L_E]
    E = _envelope(fl, F_ENVELOPE)  # the thrust set, packed
    tu_plant, tr_plant = fl[F_TAU_U_PLANT], fl[F_TAU_R_PLANT]
    V_x, V_y = fl[F_VX], fl[F_VY]
    still = V_x == 0.0 and V_y == 0.0
    law = (G, Gc, mode, Pn, Y23, N1, N3, w_ratio, l_e, has_limits, E, degrees, water, V_x, V_y)
    x, y, psi = fl[F_START], fl[F_START + 1], fl[F_START + 2]
    u, v, r = fl[F_START + 3], fl[F_START + 4], fl[F_START + 5]
    h2, h3 = BS3_C2 * dt, BS3_C3 * dt
    tabled = table.shape[0] > 0
    reffed = ref.shape[0] > 0
    held = psi  # ReferenceGenerator(initial_heading = start psi)
    # the loop's imperfections (engine._run_sampled): the controller every m steps, from a measurement
    m = it[I_CTRL_STEPS]
    dt_c = m * dt
    opts = IqvOptions(mode, Y23, N1, N3, w_ratio, has_limits, E, act_first, zero_init, degrees, dt_c)
    sensing = it[I_SENSING] != 0
    seed, lat = it[I_SEED], it[I_LATENCY]
    S = _sensors(fl, F_SENSORS)
    s_pos, s_b, d_a, d_q = S.position_noise, S.position_drift, S.drift_a, S.drift_q
    s_psi, s_vel, s_r, dropout = S.heading_noise, S.velocity_noise, S.yaw_rate_noise, S.dropout
    db_u, db_r = fl[F_DEADBAND], fl[F_DEADBAND + 1]
    dead = db_u > 0.0 or db_r > 0.0
    ring = np.empty((lat + 1 if sensing else 1, 8))  # (x, y, psi, u, v, r, b_x, b_y) of the last L + 1 steps
    bx = by = 0.0  # the position drift (m)
    xm, ym, psim, umt, vmt, rm = x, y, psi, u, v, r  # the controller's measurement
    ap_u = ap_r = 0.0
    first = True
    # controller states: IQV (int zeta_1e, int zeta_3e, f_u_hat, f_zeta3_hat), CL (I1, I2, -, -)
    c0 = c1 = c2 = c3 = 0.0
    if continuous:
        # controller.start_states at refgen(0.0) (which sets the held heading, as in the engine)
        px, py, px1, py1, px2, py2, px3, py3 = _path(code, pp, 0.0)
        psi_d, u_d, u_d_dot, r_d, r_d_dot = reference_values(px1, py1, px2, py2, px3, py3, held)
        held = psi_d
        if iqv:
            um, vm = sensed_velocity_values(water, V_x, V_y, psi, u, v)
            e = iqv_errors(
                G.k_x, G.k_psi, degrees, x, y, psi, um, vm, r, px, py, psi_d, u_d, u_d_dot, r_d, r_d_dot, px1, py1
            )
            c0, c1, c2, c3 = iqv_initial_states(G, zero_init, e[9], e[10])
    # the trapezoids of every metric (rows 0-12) and the times above each limit (13-16), summed
    # while the run goes in numpy's pairwise order (the plan of metrics.pairwise_plan: a leaf of up
    # to PAIRWISE_BLOCK values at a time, then the pair sums it completes): the kernel's metrics
    # are then the engine's np.sum of its trapezoids bit for bit, without a series in memory. The metrics
    # score the samples from metrics.after on (compute_metrics keeps t_k >= t_0 + after): their own plan.
    after = fl[F_AFTER]
    kept = 0  # the first sample scored
    while kept < n // m and (kept * m) * dt < after:
        kept += 1
    t_first = (kept * m) * dt
    leaves = np.zeros(n // 32 + 2, dtype=np.int64)
    merges = np.zeros(n // 32 + 2, dtype=np.int64)
    pairwise_plan(n // m, leaves, merges)
    leaves_m = np.zeros(n // 32 + 2, dtype=np.int64)
    merges_m = np.zeros(n // 32 + 2, dtype=np.int64)
    pairwise_plan(n // m - kept, leaves_m, merges_m)
    leaf = np.empty((N_SUMS, PAIRWISE_BLOCK))  # the values of the current leaves
    partial = np.zeros((N_SUMS, 128))  # the stacks of partial sums
    top_m = leaf_m = in_m = 0  # the metrics' stack top, leaf and values in it (_leaf_full)
    top_l = leaf_l = in_l = 0  # the times above the limits'
    ks = 0  # the controller's samples so far
    u_max, v_max, tau_u_max, tau_r_max = fl[F_U_MAX], fl[F_V_MAX], fl[F_TAU_U_MAX], fl[F_TAU_R_MAX]
    prev = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # the integrands at t_{k-1}
    peak_u = peak_v = peak_tu = peak_tr = 0.0
    was_u = was_v = was_tu = was_tr = 0.0  # the limit report's signals at t_{k-1}
    t_prev = 0.0
    phase = 0  # k % m, counted (a division per step otherwise)
    for k in range(n + 1):
        t = k * dt
        between = phase != 0
        phase = phase + 1 if phase + 1 < m else 0
        # the heading's cosine and sine: the controller's errors, the metrics and the plant's first rk3
        # stage read the same psi, so one sincos serves them all
        cos_psi, sin_psi = math.cos(psi), math.sin(psi)
        if sensing:
            bx = gauss_markov(seed, k, CH_DRIFT_X, bx, s_b, d_a, d_q)
            by = gauss_markov(seed, k, CH_DRIFT_Y, by, s_b, d_a, d_q)
            slot = k % (lat + 1)
            ring[slot, 0], ring[slot, 1], ring[slot, 2], ring[slot, 3] = x, y, psi, u
            ring[slot, 4], ring[slot, 5], ring[slot, 6], ring[slot, 7] = v, r, bx, by
        if between:  # between the controller's samples: the wrench held, nothing logged
            if tabled:  # the table read here, not in a helper: no reference counted per step
                fa = (table[k, 0, 0], table[k, 0, 1], table[k, 0, 2])
                fb = (table[k, 1, 0], table[k, 1, 1], table[k, 1, 2])
                fc = (table[k, 2, 0], table[k, 2, 1], table[k, 2, 2])
            else:
                fa, fb, fc = _step_forces(bias, counts, terms, t, h2, h3)
            x, y, psi, u, v, r = _held_step(
                P, V_x, V_y, dt, h2, h3, fa, fb, fc, x, y, psi, cos_psi, sin_psi, u, v, r, ap_u, ap_r
            )
            if not state_sane(x, y, psi, u, v, r, DIVERGENCE_LIMIT):
                out[:] = math.nan
                out[out.shape[0] - 1] = (k + 1) * dt
                return
            continue
        if continuous:
            o = _output(
                iqv, law, _stage_reference(reffed, ref, k, 0, code, pp, t, held), x, y, psi, cos_psi, sin_psi, u, v,
                r, c0, c1, c2, c3,
            )  # fmt: skip
            held = o[0]
            tau_u, tau_r = o[1], o[2]
            x_E, y_E, psi_e, x_e, y_e = o[3], o[4], o[5], o[6], o[7]
            zeta_1d, zeta_3d, norm_u, norm_r = o[8], o[9], o[10], o[11]
        else:
            w = _stage_reference(reffed, ref, ks, 0, code, pp, t, held)
            px, py, px1, py1, px2, py2, psi_d, u_d, u_d_dot, r_d, r_d_dot = w
            held = psi_d
            ks += 1
            if sensing:
                if not sample_dropped(seed, k, dropout):
                    sl = max(k - lat, 0) % (lat + 1)
                    xm, ym, psim, umt, vmt, rm = measurement(
                        seed, max(k - lat, 0), ring[sl, 0], ring[sl, 1], ring[sl, 2], ring[sl, 3], ring[sl, 4],
                        ring[sl, 5], ring[sl, 6], ring[sl, 7], s_pos, s_psi, s_vel, s_r,
                    )  # fmt: skip
                cm, sm = math.cos(psim), math.sin(psim)
            else:
                xm, ym, psim, umt, vmt, rm = x, y, psi, u, v, r
                cm, sm = cos_psi, sin_psi
            um, vm = sensed_velocity_values(water, V_x, V_y, psim, umt, vmt)
            c0, c1, c2, c3, x_E, y_E, psi_e, x_e, y_e, zeta_1d, zeta_3d, tau_u, tau_r, norm_u, norm_r = _sample(
                iqv, law, opts, first, c0, c1, c2, c3, xm, ym, psim, cm, sm, um, vm, rm, x, y, psi, cos_psi, sin_psi, w
            )
            if sensing:  # the metrics score the true pose (engine.true_errors)
                x_E, y_E, psi_e, x_e, y_e = pose_error_values_at(x, y, psi, cos_psi, sin_psi, px, py, psi_d, degrees)
            first = False
        if plant_sat:
            ap_u, ap_r = clamp_wrench(tau_u, tau_r, tu_plant, tr_plant)
        else:
            ap_u, ap_r = tau_u, tau_r
        if dead:
            ap_u, ap_r = deadband(ap_u, db_u), deadband(ap_r, db_r)
        # metrics of eq. (68): running trapezoids over t_k = k dt
        if still:  # compute_metrics' water_relative: the ground velocity without a current
            u_r, v_r = u, v
        else:
            u_r, v_r = water_relative_velocity(cos_psi, sin_psi, u, v, V_x, V_y)
        ke = kinetic_energy_of(P, u_r, v_r, r)
        cur = metric_integrands(x_E, y_E, psi_e, x_e, y_e, u, zeta_1d, r, zeta_3d, ap_u, ap_r, ke, norm_u, norm_r)
        if k > 0:
            if t_prev >= after:  # the pair of samples scored
                for j in range(N_METRICS):
                    leaf[j, in_m] = trapezoid_increment(prev[j], cur[j], t_prev, t)
                in_m += 1
                if in_m == leaves_m[leaf_m]:
                    top_m, leaf_m = _leaf_full(leaf, partial, merges_m, top_m, leaf_m, in_m, 0, N_METRICS)
                    in_m = 0
            # the limit report (velocities and the commanded wrench; LIMIT_SIGNALS), as metrics.time_above
            leaf[N_METRICS, in_l] = time_above_increment(t_prev, t, was_u, u_max)
            leaf[N_METRICS + 1, in_l] = time_above_increment(t_prev, t, was_v, v_max)
            leaf[N_METRICS + 2, in_l] = time_above_increment(t_prev, t, was_tu, tau_u_max)
            leaf[N_METRICS + 3, in_l] = time_above_increment(t_prev, t, was_tr, tau_r_max)
            in_l += 1
            if in_l == leaves[leaf_l]:
                top_l, leaf_l = _leaf_full(leaf, partial, merges, top_l, leaf_l, in_l, N_METRICS, N_SUMS)
                in_l = 0
        prev = cur
        was_u, was_v, was_tu, was_tr = u, v, tau_u, tau_r
        a_u, a_v, a_tu, a_tr = abs(u), abs(v), abs(tau_u), abs(tau_r)
        peak_u = a_u if a_u > peak_u else peak_u
        peak_v = a_v if a_v > peak_v else peak_v
        peak_tu = a_tu if a_tu > peak_tu else peak_tu
        peak_tr = a_tr if a_tr > peak_tr else peak_tr
        t_prev = t
        if k == n:
            break
        # one Bogacki-Shampine step (integrators.rk3_step)
        if tabled:  # the table read here, not in a helper: no reference counted per step
            fa = (table[k, 0, 0], table[k, 0, 1], table[k, 0, 2])
            fb = (table[k, 1, 0], table[k, 1, 1], table[k, 1, 2])
            fc = (table[k, 2, 0], table[k, 2, 1], table[k, 2, 2])
        else:
            fa, fb, fc = _step_forces(bias, counts, terms, t, h2, h3)
        if not continuous:  # the wrench held over the step, as between the samples
            x, y, psi, u, v, r = _held_step(
                P, V_x, V_y, dt, h2, h3, fa, fb, fc, x, y, psi, cos_psi, sin_psi, u, v, r, ap_u, ap_r
            )
        else:
            a = _derivative(P, fa, V_x, V_y, cos_psi, sin_psi, u, v, r, ap_u, ap_r)
            # plant and controller states together; the controller evaluated at every stage. The first
            # stage's evaluation at (t_k, y_k) is the sample's above (the same inputs, the same held heading).
            a0, a1, a2, a3 = o[12], o[13], o[14], o[15]
            pb = psi + h2 * a[2]
            cb, sb = math.cos(pb), math.sin(pb)  # shared by the controller and the plant at this stage
            ob = _output(
                iqv, law, _stage_reference(reffed, ref, k, 1, code, pp, t + h2, held), x + h2 * a[0], y + h2 * a[1],
                pb, cb, sb, u + h2 * a[3], v + h2 * a[4], r + h2 * a[5], c0 + h2 * a0, c1 + h2 * a1, c2 + h2 * a2,
                c3 + h2 * a3,
            )  # fmt: skip
            held = ob[0]
            bu, br = clamp_wrench(ob[1], ob[2], tu_plant, tr_plant) if plant_sat else (ob[1], ob[2])
            b = _derivative(P, fb, V_x, V_y, cb, sb, u + h2 * a[3], v + h2 * a[4], r + h2 * a[5], bu, br)
            b0, b1, b2, b3 = ob[12], ob[13], ob[14], ob[15]
            pc = psi + h3 * b[2]
            cc, sc = math.cos(pc), math.sin(pc)
            oc = _output(
                iqv, law, _stage_reference(reffed, ref, k, 2, code, pp, t + h3, held), x + h3 * b[0], y + h3 * b[1],
                pc, cc, sc, u + h3 * b[3], v + h3 * b[4], r + h3 * b[5], c0 + h3 * b0, c1 + h3 * b1, c2 + h3 * b2,
                c3 + h3 * b3,
            )  # fmt: skip
            held = oc[0]
            cu, cr = clamp_wrench(oc[1], oc[2], tu_plant, tr_plant) if plant_sat else (oc[1], oc[2])
            c = _derivative(P, fc, V_x, V_y, cc, sc, u + h3 * b[3], v + h3 * b[4], r + h3 * b[5], cu, cr)
            c0 = bs3_update(c0, dt, a0, b0, oc[12])
            c1 = bs3_update(c1, dt, a1, b1, oc[13])
            c2 = bs3_update(c2, dt, a2, b2, oc[14])
            c3 = bs3_update(c3, dt, a3, b3, oc[15])
            x = bs3_update(x, dt, a[0], b[0], c[0])
            y = bs3_update(y, dt, a[1], b[1], c[1])
            psi = bs3_update(psi, dt, a[2], b[2], c[2])
            u = bs3_update(u, dt, a[3], b[3], c[3])
            v = bs3_update(v, dt, a[4], b[4], c[4])
            r = bs3_update(r, dt, a[5], b[5], c[5])
        # is_state_sane over every integrated state (the continuous coupling's include the controller's)
        sane = state_sane(x, y, psi, u, v, r, DIVERGENCE_LIMIT)
        if continuous and sane:
            sane = state_sane(c0, c1, c2, c3, 0.0, 0.0, DIVERGENCE_LIMIT)
        if not sane:
            out[:] = math.nan
            out[out.shape[0] - 1] = (k + 1) * dt
            return
    _finish(out, partial, t_prev - t_first, iqv, peak_u, peak_v, peak_tu, peak_tr)


def _finish(out, partial, span, iqv, peak_u, peak_v, peak_tu, peak_tr):
    """out[:] of a run that did not diverge: the metrics (the means over span = the last sample's time -
    the first scored one's, finished by compute_metrics' finish_metrics: IQV has the desired velocities,
    CL the normalised commands), the limit columns, no diverged_at."""
    for j in range(N_METRICS):
        out[j] = (0.0 + partial[j, 0]) / span  # pairwise_sum's value (0.0 + the tree's sum)
    finish_metrics(out, iqv, not iqv)  # out[:N_METRICS] in METRIC_LABELS order (layout.OUTPUT_COLUMNS)
    out[N_METRICS], out[N_METRICS + 2], out[N_METRICS + 4], out[N_METRICS + 6] = peak_u, peak_v, peak_tu, peak_tr
    for j in range(4):
        out[N_METRICS + 2 * j + 1] = 0.0 + partial[N_METRICS + j, 0]
    out[out.shape[0] - 1] = math.nan


def run_many(fl, it, terms, group, tables, rgroup, refs, out):
    """run_one over the rows, in parallel (numba.prange); row i reads tables[group[i]] and refs[rgroup[i]]
    (-1: none, the run evaluates its own)."""
    no_forces = np.empty((0, 3, 3))
    no_reference = np.empty((0, 3, N_REFERENCE))
    for i in prange(fl.shape[0]):
        g, gr = group[i], rgroup[i]
        table = tables[g] if g >= 0 else no_forces
        ref = refs[gr] if gr >= 0 else no_reference
        run_one(fl[i], it[i], terms[i], table, ref, out[i])


def fill_many(fl, it, terms, rows, tables, ref_rows, refs):
    """tables[g] = fill_forces of row rows[g], refs[g] = fill_reference of row ref_rows[g], in parallel."""
    for g in prange(rows.shape[0] + ref_rows.shape[0]):
        if g < rows.shape[0]:
            fill_forces(fl[rows[g]], it[rows[g]], terms[rows[g]], tables[g])
        else:
            j = g - rows.shape[0]
            fill_reference(fl[ref_rows[j]], it[ref_rows[j]], refs[j])
