"""A yardstick for the batch kernel's speed: the same closed loop written once, compactly, for the bench.

The paper's sampled IQV loop on the 3-DOF hull, as ``make bench`` times it against the project's kernel
(``benchmark.py kernel-reference``): the cycloid (63) with the reference of (16), the body disturbance
(65)-(67), errors (17)-(21), virtual velocities (24)-(25), the quasi-forces (13)/(15) of the nominal
model, the law (40)-(42)/(49)-(51) with gamma_mode constant and the update-then-act order, the hull's
kinetics (2)-(3) integrated by Bogacki-Shampine (rk3) with the wrench held, and the metrics of (68) as
running trapezoids. Written from the equations, not from the project's functions (nothing here imports
them), in one function per run with every value a local: what a kernel of only this loop costs.

Covered: what the paper's campaigns run (no thrust limits in the controller or the plant, no current, no
sensor model, the controller every step, the ground velocity). ``shared`` True: the time-only signals (the
reference at each sample, the disturbance at each rk3 stage) computed once per batch into tables that the
runs read; False: each run computes its own. Not bit-identical to the project's kernel (the sums are plain
running sums, not numpy's pairwise order, and some products are grouped differently): its metrics agree
to rounding (the bench prints the largest relative difference).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

#: the hull's 18 parameters in this order (the vessel files' keys)
HULL_KEYS = (
    "m11", "m22", "m23", "m33", "X_u", "X_abs_u_u", "Y_v", "Y_abs_v_v", "Y_abs_r_v", "Y_r", "Y_abs_v_r",
    "Y_abs_r_r", "N_v", "N_abs_v_v", "N_abs_r_v", "N_r", "N_abs_v_r", "N_abs_r_r",
)  # fmt: skip
#: the gains of eq. (70) in this order
GAIN_KEYS = ("k_x", "k_psi", "lambda_1", "lambda_2", "Gamma_1", "Gamma_2", "beta_1", "beta_2", "gamma")
#: one run's output: the 11 metrics of an IQV run, the peaks and times above the limits, diverged_at (NaN: none)
OUTPUT = (
    "MIA_xE", "MIA_yE", "MIA_psie", "MIA_xe", "MIA_ye", "MIA_ue", "MIA_re", "MIAC_tu", "MIAC_tr", "RMS_e", "Km",
    "peak_u", "time_above_u", "peak_v", "time_above_v", "peak_tau_u", "time_above_tau_u", "peak_tau_r",
    "time_above_tau_r", "diverged_at",
)  # fmt: skip
LIMIT = 1e6  # a state beyond this (or not finite) is a diverged run
TWO_PI = 2.0 * math.pi


@njit(error_model="numpy", cache=True)
def _reference(t, cyc, held):
    """(x_d, y_d, x_d', y_d', psi_d, u_d, u_d', r_d, r_d') of the cycloid (63) and eq. (16) at t."""
    a, rad, w, x0, y0 = cyc[0], cyc[1], cyc[2], cyc[3], cyc[4]
    c, s = math.cos(w * t), math.sin(w * t)
    x1, y1 = a + rad * w * s, -rad * w * c
    x2, y2 = rad * w * w * c, rad * w * w * s
    x3, y3 = -rad * w * w * w * s, rad * w * w * w * c
    q = x1 * x1 + y1 * y1
    ud = math.sqrt(q)
    if ud < 1e-9:
        return x0 + a * t - rad * c, y0 - rad * s, x1, y1, held, 0.0, 0.0, 0.0, 0.0
    cr = x1 * y2 - y1 * x2
    dt_ = x1 * x2 + y1 * y2
    rd = cr / q
    rdd = ((x1 * y3 - y1 * x3) * q - 2.0 * cr * dt_) / (q * q)
    return x0 + a * t - rad * c, y0 - rad * s, x1, y1, math.atan2(y1, x1), ud, dt_ / ud, rd, rdd


@njit(error_model="numpy", cache=True)
def _disturbance(t, bias, amp, om, ph, sin_):
    """f_E = (f_u, f_v, f_r) at t: each axis its bias plus its sinusoids (65)-(67)."""
    f0, f1, f2 = bias[0], bias[1], bias[2]
    for j in range(amp.shape[1]):
        f0 += amp[0, j] * (math.sin(om[0, j] * t + ph[0, j]) if sin_[0, j] else math.cos(om[0, j] * t + ph[0, j]))
        f1 += amp[1, j] * (math.sin(om[1, j] * t + ph[1, j]) if sin_[1, j] else math.cos(om[1, j] * t + ph[1, j]))
        f2 += amp[2, j] * (math.sin(om[2, j] * t + ph[2, j]) if sin_[2, j] else math.cos(om[2, j] * t + ph[2, j]))
    return f0, f1, f2


@njit(error_model="numpy", cache=True)
def _tables(n, dt, cyc, held, bias, amp, om, ph, sin_):
    """The time-only signals of a batch: the reference at t_k (n + 1 rows) and f_E at the rk3 stages of step k."""
    ref = np.empty((n + 1, 9))
    dist = np.empty((n, 9))
    for k in range(n + 1):
        w = _reference(k * dt, cyc, held)
        held = w[4]
        for c in range(9):
            ref[k, c] = w[c]
        if k < n:
            t = k * dt
            for s, ts in enumerate((t, t + 0.5 * dt, t + 0.75 * dt)):
                f = _disturbance(ts, bias, amp, om, ph, sin_)
                dist[k, 3 * s], dist[k, 3 * s + 1], dist[k, 3 * s + 2] = f[0], f[1], f[2]
    return ref, dist


@njit(error_model="numpy", cache=True)
def _hull(P, c, s, u, v, r, f0, f1, f2):
    """d/dt (x, y, psi, u, v, r): kinematics (1), kinetics (2)-(3) solved for nu_dot, f = tau + f_E."""
    au, av, ar = abs(u), abs(v), abs(r)
    c13 = -P[1] * v - P[2] * r
    c23 = P[0] * u
    n0 = c13 * r + (P[4] + P[5] * au) * u
    n1 = c23 * r + (P[6] + P[7] * av + P[8] * ar) * v + (P[9] + P[10] * av + P[11] * ar) * r
    n2 = -c13 * u - c23 * v + (P[12] + P[13] * av + P[14] * ar) * v + (P[15] + P[16] * av + P[17] * ar) * r
    b1, b2 = f1 - n1, f2 - n2
    det = P[1] * P[3] - P[2] * P[2]
    return (
        c * u - s * v,
        s * u + c * v,
        r,
        (f0 - n0) / P[0],
        (P[3] * b1 - P[2] * b2) / det,
        (P[1] * b2 - P[2] * b1) / det,
    )


@njit(error_model="numpy", cache=True)
def _run(P, Q, G, start, limits, n, dt, shared, ref, dist, cyc, bias, amp, om, ph, sin_, out):
    """One run of the closed loop; out[:] as OUTPUT."""
    kx, kpsi, l1, l2, G1, G2, be1, be2, gam = G[0], G[1], G[2], G[3], G[4], G[5], G[6], G[7], G[8]
    N1 = Q[0]
    Y23 = -Q[2] / Q[1]
    N3 = Q[3] - Q[2] * Q[2] / Q[1]
    x, y, psi, u, v, r = start[0], start[1], start[2], start[3], start[4], start[5]
    held = psi
    s0 = s1 = s2 = s3 = 0.0
    sums = np.zeros(15)  # 11 trapezoid sums, 4 times above the limits
    prev = np.zeros(11)
    cur = np.zeros(11)
    pk_u = pk_v = pk_tu = pk_tr = 0.0
    over = np.zeros(4)
    h2, h3 = 0.5 * dt, 0.75 * dt
    for k in range(n + 1):
        t = k * dt
        if shared:
            xd, yd, x1d, y1d, psid, ud, udd, rd, rdd = (
                ref[k, 0], ref[k, 1], ref[k, 2], ref[k, 3], ref[k, 4], ref[k, 5], ref[k, 6], ref[k, 7], ref[k, 8],
            )  # fmt: skip
        else:
            xd, yd, x1d, y1d, psid, ud, udd, rd, rdd = _reference(t, cyc, held)
        held = psid
        # errors (17)-(21), virtual velocities (24)-(25) and their rates
        cp, sp = math.cos(psi), math.sin(psi)
        xE, yE = x - xd, y - yd
        w = (psi - psid + math.pi) % TWO_PI
        pe = (w + TWO_PI if w <= 0.0 else w) - math.pi
        xe, ye = cp * xE + sp * yE, -sp * xE + cp * yE
        ce, se = math.cos(pe), math.sin(pe)
        xed, yed, ped = u - ud * ce + r * ye, v + ud * se - r * xe, r - rd
        z1d, z3d = ud * ce - kx * xe, rd - ud * ye - kpsi * se
        z1dd = udd * ce - ud * se * ped - kx * xed
        z3dd = rdd - udd * ye - ud * yed - kpsi * ce * ped
        z1e, z3e = u - z1d, r - z3d
        if k == 0:  # the integrals start at -zeta_e(0)/lambda: S(0) = 0
            s0, s1 = -z1e / l1, -z3e / l2
        # the states first (update, then act), the law (42)/(51) from the new ones
        S1, S2 = z1e + l1 * s0, z3e + l2 * s1
        s0, s1, s2, s3 = s0 + dt * z1e, s1 + dt * z3e, s2 + dt * (S1 / be1), s3 + dt * (S2 / be2)
        S1, S2 = z1e + l1 * s0, z3e + l2 * s1
        au, av, ar = abs(u), abs(v), abs(r)
        q11 = Q[4] + Q[5] * au
        q22, q23 = Q[6] + Q[7] * av + Q[8] * ar, Q[9] + Q[10] * av + Q[11] * ar
        q32, q33 = Q[12] + Q[13] * av + Q[14] * ar, Q[15] + Q[16] * av + Q[17] * ar
        mom = Q[1] * v + Q[2] * r
        F1 = mom * r - q11 * u
        F3 = -mom * u + Q[0] * u * v - Y23 * Q[0] * u * r - (Y23 * q22 + q32) * v - (Y23 * q23 + q33) * r
        tu = -F1 + N1 * z1dd - N1 * l1 * z1e - s2 - G1 * math.tanh(gam * S1)
        tr = -F3 + N3 * z3dd - N3 * l2 * z3e - s3 - G2 * math.tanh(gam * S2)
        # the metrics' integrands (68) and their trapezoids over t_k = k dt
        ke = 0.5 * (P[0] * u * u + P[1] * v * v + 2.0 * P[2] * v * r + P[3] * r * r)
        cur[0], cur[1], cur[2], cur[3], cur[4] = abs(xE), abs(yE), abs(pe), abs(xe), abs(ye)
        cur[5], cur[6], cur[7], cur[8], cur[9], cur[10] = (
            abs(u - z1d),
            abs(r - z3d),
            abs(tu),
            abs(tr),
            xE * xE + yE * yE,
            ke,
        )
        if k > 0:
            for j in range(11):
                sums[j] += 0.5 * (cur[j] + prev[j]) * dt
            for j in range(4):
                sums[11 + j] += dt * over[j]
        for j in range(11):
            prev[j] = cur[j]
        over[0] = 1.0 if au > limits[0] else 0.0
        over[1] = 1.0 if av > limits[1] else 0.0
        over[2] = 1.0 if abs(tu) > limits[2] else 0.0
        over[3] = 1.0 if abs(tr) > limits[3] else 0.0
        pk_u, pk_v = max(pk_u, au), max(pk_v, av)
        pk_tu, pk_tr = max(pk_tu, abs(tu)), max(pk_tr, abs(tr))
        if k == n:
            break
        # one Bogacki-Shampine step with the wrench held
        if shared:
            fa0, fa1, fa2, fb0, fb1, fb2, fc0, fc1, fc2 = (
                dist[k, 0], dist[k, 1], dist[k, 2], dist[k, 3], dist[k, 4], dist[k, 5], dist[k, 6], dist[k, 7],
                dist[k, 8],
            )  # fmt: skip
        else:
            fa0, fa1, fa2 = _disturbance(t, bias, amp, om, ph, sin_)
            fb0, fb1, fb2 = _disturbance(t + h2, bias, amp, om, ph, sin_)
            fc0, fc1, fc2 = _disturbance(t + h3, bias, amp, om, ph, sin_)
        a = _hull(P, cp, sp, u, v, r, tu + fa0, fa1, tr + fa2)
        pb = psi + h2 * a[2]
        b = _hull(P, math.cos(pb), math.sin(pb), u + h2 * a[3], v + h2 * a[4], r + h2 * a[5], tu + fb0, fb1, tr + fb2)
        pc = psi + h3 * b[2]
        c = _hull(P, math.cos(pc), math.sin(pc), u + h3 * b[3], v + h3 * b[4], r + h3 * b[5], tu + fc0, fc1, tr + fc2)
        x += dt * (2.0 / 9.0 * a[0] + 1.0 / 3.0 * b[0] + 4.0 / 9.0 * c[0])
        y += dt * (2.0 / 9.0 * a[1] + 1.0 / 3.0 * b[1] + 4.0 / 9.0 * c[1])
        psi += dt * (2.0 / 9.0 * a[2] + 1.0 / 3.0 * b[2] + 4.0 / 9.0 * c[2])
        u += dt * (2.0 / 9.0 * a[3] + 1.0 / 3.0 * b[3] + 4.0 / 9.0 * c[3])
        v += dt * (2.0 / 9.0 * a[4] + 1.0 / 3.0 * b[4] + 4.0 / 9.0 * c[4])
        r += dt * (2.0 / 9.0 * a[5] + 1.0 / 3.0 * b[5] + 4.0 / 9.0 * c[5])
        if not (abs(x) < LIMIT and abs(y) < LIMIT and abs(psi) < LIMIT and abs(u) < LIMIT and abs(v) < LIMIT):
            out[:] = math.nan
            out[19] = (k + 1) * dt
            return
        if not abs(r) < LIMIT:
            out[:] = math.nan
            out[19] = (k + 1) * dt
            return
    span = n * dt
    for j in range(11):
        out[j] = sums[j] / span
    out[9] = math.sqrt(out[9])
    out[11], out[13], out[15], out[17] = pk_u, pk_v, pk_tu, pk_tr
    for j in range(4):
        out[12 + 2 * j] = sums[11 + j]
    out[19] = math.nan


@njit(parallel=True, error_model="numpy", cache=True)
def _run_all(P, Q, G, start, limits, n, dt, shared, ref, dist, cyc, bias, amp, om, ph, sin_, out):
    for i in prange(P.shape[0]):
        _run(P[i], Q[i], G, start[i], limits, n, dt, shared, ref, dist, cyc, bias, amp, om, ph, sin_, out[i])


class Batch:
    """The inputs of a batch: per run the hull (n, 18), the nominal model (n, 18) and the start (n, 6); shared
    the gains (9), the limits (u_max, v_max, tau_u_max, tau_r_max), the cycloid (speed, radius, omega, x0, y0),
    the disturbance (bias (3,), per axis and term amplitude, omega, phase, sin or cos), dt and the steps."""

    def __init__(self, hull, nominal, start, gains, limits, cycloid, bias, terms, dt, steps) -> None:
        self.hull = np.ascontiguousarray(hull, dtype=np.float64)
        self.nominal = np.ascontiguousarray(nominal, dtype=np.float64)
        self.start = np.ascontiguousarray(start, dtype=np.float64)
        self.gains = np.asarray(gains, dtype=np.float64)
        self.limits = np.asarray(limits, dtype=np.float64)
        self.cycloid = np.asarray(cycloid, dtype=np.float64)
        self.bias = np.asarray(bias, dtype=np.float64)
        width = max(len(axis) for axis in terms)
        self.amp, self.om, self.ph = (np.zeros((3, width)) for _ in range(3))
        self.sin = np.zeros((3, width), dtype=np.bool_)
        for a, axis in enumerate(terms):
            for j, (amplitude, omega, phase, is_sin) in enumerate(axis):
                self.amp[a, j], self.om[a, j], self.ph[a, j], self.sin[a, j] = amplitude, omega, phase, is_sin
        self.dt, self.steps = float(dt), int(steps)


def run(batch: Batch, shared: bool = True) -> np.ndarray:
    """One row of OUTPUT per run; ``shared``: the time-only signals from one table per batch (built here,
    inside the timed call), or computed by each run."""
    b = batch
    if shared:
        ref, dist = _tables(b.steps, b.dt, b.cycloid, b.start[0, 2], b.bias, b.amp, b.om, b.ph, b.sin)
    else:
        ref, dist = np.empty((0, 9)), np.empty((0, 9))
    out = np.empty((b.hull.shape[0], len(OUTPUT)))
    _run_all(
        b.hull, b.nominal, b.gains, b.start, b.limits, b.steps, b.dt, shared, ref, dist, b.cycloid, b.bias, b.amp,
        b.om, b.ph, b.sin, out,
    )  # fmt: skip
    return out


def from_scenarios(scenarios) -> Batch:
    """The batch of the project's scenarios (``iqv_metrics.scenario.Scenario``), read as data: the plant's and
    the controller's nominal model's parameters, the gains, the cycloid, the disturbance, the grid. ValueError
    for a scenario outside what this loop covers, or when the runs differ in what it shares."""
    hull, nominal, start = [], [], []
    first = scenarios[0]
    for sc in scenarios:
        ctrl = sc.make_controller()
        args = ctrl.kernel_arguments()
        plain = (
            type(ctrl).__name__ == "IqvController" and args["mode"] == 0 and not args["has_limits"]
            and not args["act_first"] and not args["zero_init"] and not args["degrees"]
            and ctrl.measured_velocity == "ground"
        )  # fmt: skip
        loop = (
            sc.coupling == "sampled" and sc.integrator == "rk3" and sc.control_steps == 1 and sc.sensors is None
            and not sc.plant_saturation and sc.plant_thrusters is None and sc.deadband == (0.0, 0.0)
            and sc.current.V_x == 0.0 and sc.current.V_y == 0.0 and sc.metrics_after == 0.0
            and type(sc.trajectory).__name__ == "Cycloid"
        )  # fmt: skip
        if not (plain and loop):
            raise ValueError(f"kernel reference: scenario {sc.name} is outside the loop it covers")
        if (sc.dt, sc.steps, sc.trajectory, sc.disturbance) != (
            first.dt,
            first.steps,
            first.trajectory,
            first.disturbance,
        ):
            raise ValueError(f"kernel reference: scenario {sc.name} does not share the first one's signals")
        hull.append([float(getattr(sc.vessel, key)) for key in HULL_KEYS])
        nominal.append(list(args["P"]))
        start.append(list(sc.start_pose) + list(sc.start_velocity))
    ctrl = first.make_controller()
    tr, d, lim = first.trajectory, first.disturbance, first.vessel.limits
    terms = [
        [(term.amplitude, term.omega, term.phase, term.function == "sin") for term in axis.terms]
        for axis in (d.f_u, d.f_v, d.f_r)
    ]
    return Batch(
        hull,
        nominal,
        start,
        list(ctrl.kernel_arguments()["G"])[: len(GAIN_KEYS)],
        (lim.u_max, lim.v_max, lim.tau_u_max, lim.tau_r_max),
        (tr.speed, tr.radius, tr.omega, tr.center[0], tr.center[1]),
        (d.f_u.bias, d.f_v.bias, d.f_r.bias),
        terms,
        first.dt,
        first.steps,
    )


# --- the bench: the project's kernel beside this one -------------------------------------------
#: the largest relative difference allowed between this loop's columns and the project kernel's (the
#: offline engine's own tolerance against its oracle); the two differ by rounding only
AGREEMENT = 1e-9
#: alternating rounds of (this loop, the project's kernel) timed in one process, the order swapped
#: every round (the machine's speed moves within seconds: the second of a pair is not always the slower)
ROUNDS = 5


def _agreement(ours: np.ndarray, theirs: np.ndarray) -> tuple[bool, int, float]:
    """(the same runs diverged at the same times, how many diverged, the largest relative difference of a
    column of the runs that did not)."""
    gone = ~np.isnan(ours[:, -1])
    same = bool(np.array_equal(gone, ~np.isnan(theirs[:, -1])) and np.array_equal(ours[gone, -1], theirs[gone, -1]))
    a, b = ours[~gone, :-1], theirs[~gone, :-1]
    rel = np.abs(a - b) / np.maximum(np.abs(b), 1e-300)
    return same, int(gone.sum()), float(rel.max()) if rel.size else 0.0


def figures(scenarios, load) -> None:
    """Print the project's batch kernel beside this loop on the same runs, 2 threads, alternating.

    scenarios: the runs (the project's Scenario objects); load: a function giving the load average to print."""
    import time

    import numba

    from iqv_metrics.offline import batch
    from iqv_metrics.offline import layout as L

    steps, dt = scenarios[0].steps, scenarios[0].dt
    packed = batch.pack(scenarios)
    ours = from_scenarios(scenarios)
    t0 = time.perf_counter()
    run(from_scenarios(scenarios[:2]))  # compiled (or loaded from tools/__pycache__) on two runs
    print(f"  reference compiled or loaded in {time.perf_counter() - t0:.1f} s ({load()})")
    batch.warm_up()
    columns = [list(L.OUTPUT_COLUMNS).index(name) for name in OUTPUT]
    previous = numba.get_num_threads()
    numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))  # type: ignore[attr-defined]
    try:
        reference = run(ours)
        kernel = batch.run_packed(packed, threads=2)[:, columns]
        same, gone, worst = _agreement(reference, kernel)
        verdict = "agree" if same and worst <= AGREEMENT else "DISAGREE"
        print(
            f"  {len(scenarios):,} runs: {verdict}: {'the same' if same else 'NOT the same'} {gone} runs diverged "
            f"at the same step; the largest relative difference of a metric or limit column {worst:.1e} "
            f"(tolerance {AGREEMENT:.0e}; the sums' order differs, not the loop)"
        )
        done = int(np.sum(np.where(np.isnan(kernel[:, -1]), steps, np.round(np.nan_to_num(kernel[:, -1]) / dt))))
        for shared in (True, False):
            limits = batch.FORCE_TABLES_MAX_BYTES, batch.REFERENCE_TABLES_MAX_BYTES
            if not shared:  # no table fits: every run of the project's kernel evaluates its own signals too
                batch.FORCE_TABLES_MAX_BYTES = batch.REFERENCE_TABLES_MAX_BYTES = 0
            rates: dict[str, list[tuple[float, float]]] = {"reference": [], "kernel": []}
            try:
                calls = (
                    ("reference", lambda shared=shared: run(ours, shared)),
                    ("kernel", lambda: batch.run_packed(packed, threads=2)),
                )
                for round_ in range(ROUNDS):
                    for name, call in calls if round_ % 2 == 0 else calls[::-1]:
                        c0, t0 = time.process_time(), time.perf_counter()
                        call()
                        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
                        rates[name].append((done / wall / 1e6, done / cpu / 1e6))
            finally:
                batch.FORCE_TABLES_MAX_BYTES, batch.REFERENCE_TABLES_MAX_BYTES = limits
            ref_best = max(w for w, _ in rates["reference"])
            ker_best = max(w for w, _ in rates["kernel"])
            pairs = sorted(k[0] / r[0] for r, k in zip(rates["reference"], rates["kernel"], strict=True))
            cpu_pairs = sorted(k[1] / r[1] for r, k in zip(rates["reference"], rates["kernel"], strict=True))
            what = "the time-only signals shared (one table per batch)" if shared else "each run its own signals"
            print(
                f"  {what}: reference {', '.join(f'{w:.2f}' for w, _ in rates['reference'])}; kernel "
                f"{', '.join(f'{w:.2f}' for w, _ in rates['kernel'])} M vessel-steps/s ({load()})"
            )
            line = (
                f"    kernel / reference: best {ker_best / ref_best:.2f}, pairs {', '.join(f'{p:.2f}' for p in pairs)} "
                f"(by CPU time {', '.join(f'{p:.2f}' for p in cpu_pairs)})"
            )
            if shared:
                met = ker_best >= 0.9 * ref_best
                line += f"; target >= 0.9 of the reference: {'met' if met else 'not met'}"
            print(line)
    finally:
        numba.set_num_threads(previous)
