"""The 3-DOF model's inertia and damping from recorded velocities and applied wrench.

The model, eqs. (2)-(3), M nu' + C(nu) nu + D(nu) nu = tau with tau = (tau_u, 0, tau_r),
is linear in the 18 parameters theta (``PACKED_KEYS``: m11, m22, m23, m33 and the 14
damping terms) once nu, nu' and tau are known:

    surge  m11 u' - m22 v r - m23 r^2 + (X_u + X_|u|u |u|) u                      = tau_u
    sway   m22 v' + m23 r' + m11 u r + (Y_v + Y_|v|v |v| + Y_|r|v |r|) v
                                     + (Y_r + Y_|v|r |v| + Y_|r|r |r|) r          = 0
    yaw    m23 v' + m33 r' + (m22 - m11) u v + m23 u r
                  + (N_v + N_|v|v |v| + N_|r|v |r|) v + (N_r + N_|v|r |v| + N_|r|r |r|) r = tau_r

Two stages (docs/identification.md):

1. Equation error: nu and nu' from the recorded velocities by a Savitzky-Golay filter
   (a cubic over ``window`` s, scipy.signal.savgol_filter: a smoothing differentiator whose
   delay is zero and whose gain is flat up to about 1/window Hz), the three rows stacked and
   solved by bounded linear least squares (scipy.optimize.lsq_linear; masses > 0, damping
   >= 0), each row weighted by the inverse RMS of its own residual (two passes). Noise on
   nu' enters the regressors, so this estimate is biased: it is only the start.
2. Simulation (output) error: the model integrated (classical RK4, the wrench held over each
   step) from the start of each ``horizon`` s window of the record, against the measured
   velocities of that window; scipy.optimize.least_squares (trf, bounded) over the free
   parameters and each window's start velocity (estimated too: a noisy measured start would
   bias the parameters), each velocity weighted by the inverse RMS of its residual
   (re-weighted once, after a first solve). Short windows keep an unstable or drifting fit
   from running away while long enough windows see the steady speeds that separate linear
   from quadratic damping. All windows, and the finite-difference Jacobian's perturbed
   parameter sets, are integrated at once as numpy arrays.

Confidence intervals: cov = s^2 (J^T J)^-1 at the optimum (the start velocities marginalised
out), s^2 = |r|^2 / (m - n), 95 % half-widths 1.96 sqrt(diag cov). They assume independent
residuals; the residuals of a recording are correlated in time, so the intervals are
optimistic (docs/identification.md). A parameter the records do not excite at all (inverse
information ``BLIND`` times the best-determined one's) gets an infinite interval. A parameter
whose half-width exceeds ``max_relative_ci`` of its magnitude is not identifiable from these
records: it is fixed (at the prior's value when a prior is given, else at its estimate) and
the rest refitted (the unexcited at once, else the worst half first) until every free
parameter is identifiable.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares, lsq_linear
from scipy.signal import savgol_coeffs, savgol_filter

from iqv_metrics.identification.data import Record, acting_wrench
from iqv_vessel_sim.model import INERTIA_KEYS, PACKED_KEYS, HullValues, body_acceleration_of

FloatArray = NDArray[np.float64]
N_PARAMS = len(PACKED_KEYS)
MASS_INDICES = (0, 1, 3)  # m11, m22, m33: > 0
M23_INDEX = 2  # free sign
#: 95 % two-sided normal quantile
Z95 = 1.959963984540054
#: clip of simulated velocities (m/s, rad/s): a diverging trial gives large, finite residuals
CLIP = 1e3
#: s, the one-sided Savitzky-Golay window of the windows' start velocities (``start_velocity``)
START_WINDOW = 1.0
#: inverse information of a parameter, relative to the best-determined one's, beyond which the records hold none
BLIND = 1e8
#: m/s, m/s, rad/s: the unit of the estimated start-velocity offsets (``_Problem``)
START_UNIT = np.array([0.01, 0.01, 0.01])


@dataclass(frozen=True)
class FitOptions:
    window: float = 2.0  # s, Savitzky-Golay window of the equation-error start
    horizon: float = 8.0  # s, simulation-error window
    max_relative_ci: float = 0.5  # half-width / |value| above which a parameter is not identifiable
    input_lag: float = 0.0  # s, first-order thruster lag applied to a recorded wrench (not to a delivered one)
    max_nfev: int = 60


@dataclass
class FitResult:
    theta: dict[str, float]  # every parameter, SI (PARAMETER_UNITS)
    ci95: dict[str, float]  # 95 % half-width of the free parameters (nan for the fixed)
    identifiable: dict[str, bool]
    fixed_from: dict[str, str]  # parameter -> "prior" | "estimate" for those kept fixed
    initial: dict[str, float]  # the equation-error estimate
    rms: dict[str, float]  # simulation-error RMS of u, v (m/s) and r (rad/s) over the fit windows
    nfev: int
    windows: int
    horizon: float
    messages: list[str] = field(default_factory=list)


# ---------------------------------------------------------------------------
# Equation error
# ---------------------------------------------------------------------------
def smooth(rec: Record, window: float) -> tuple[FloatArray, FloatArray]:
    """(nu, nu') from a Savitzky-Golay cubic over ``window`` s (at least 5 samples)."""
    n = max(5, int(round(window / rec.dt)) | 1)  # odd
    n = min(n, len(rec) if len(rec) % 2 else len(rec) - 1)
    nu_s = savgol_filter(rec.nu, n, 3, axis=0, mode="interp")
    nu_dot = savgol_filter(rec.nu, n, 3, deriv=1, delta=rec.dt, axis=0, mode="interp")
    return nu_s, nu_dot


def start_velocity(rec: Record, k: int, window: float = START_WINDOW) -> FloatArray:
    """nu at sample k from a quadratic fitted to the samples k .. k + window/dt (one-sided Savitzky-Golay).

    Looking forward only: a manoeuvre's level changes where a window starts are kinks of nu, which a
    centred filter rounds off; the samples after the kink lie on one smooth arc."""
    n = max(5, min(int(round(window / rec.dt)) + 1, len(rec) - k))
    if n < 3:
        return np.asarray(rec.nu[k], dtype=float)
    c = savgol_coeffs(n, min(2, n - 1), pos=0, use="dot")
    return np.asarray(c @ rec.nu[k : k + n], dtype=float)


def regressors(nu: FloatArray, nu_dot: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(A_surge, A_sway, A_yaw), each (N, 18): row k times theta is that equation's left side (module doc)."""
    u, v, r = nu[:, 0], nu[:, 1], nu[:, 2]
    ud, vd, rd = nu_dot[:, 0], nu_dot[:, 1], nu_dot[:, 2]
    au, av, ar = np.abs(u), np.abs(v), np.abs(r)
    z = np.zeros_like(u)
    surge = np.column_stack([ud, -v * r, -r * r, z, u, au * u] + [z] * 12)
    sway = np.column_stack([u * r, vd, rd, z, z, z, v, av * v, ar * v, r, av * r, ar * r] + [z] * 6)
    yaw = np.column_stack([-u * v, u * v, vd + u * r, rd, z, z] + [z] * 6 + [v, av * v, ar * v, r, av * r, ar * r])
    return surge, sway, yaw


def _bounds(free: Sequence[int]) -> tuple[FloatArray, FloatArray]:
    lo = np.array([-np.inf if i == M23_INDEX else (1e-9 if i in MASS_INDICES else 0.0) for i in free])
    return lo, np.full(len(free), np.inf)


def equation_error(records: Sequence[Record], free: Sequence[int], fixed: FloatArray, opts: FitOptions) -> FloatArray:
    """The bounded equation-error estimate of theta (fixed entries of ``fixed`` kept)."""
    blocks = []
    for rec in records:
        nu, nu_dot = smooth(rec, opts.window)
        tau = acting_wrench(rec, opts.input_lag)
        a_s, a_w, a_y = regressors(nu, nu_dot)
        blocks.append(((a_s, tau[:, 0]), (a_w, np.zeros(len(rec))), (a_y, tau[:, 1])))
    rows = [np.vstack([b[j][0] for b in blocks]) for j in range(3)]
    rhs = [np.concatenate([b[j][1] for b in blocks]) for j in range(3)]
    fixed_idx = [i for i in range(N_PARAMS) if i not in free]
    rhs = [y - a[:, fixed_idx] @ fixed[fixed_idx] for a, y in zip(rows, rhs, strict=True)]
    force = max(float(np.sqrt(np.mean(rhs[0] ** 2))), 1e-9)
    weights = [1.0 / force, 1.0 / force, 1.0 / max(float(np.sqrt(np.mean(rhs[2] ** 2))), 1e-9)]
    theta = fixed.copy()
    lo, hi = _bounds(free)
    for _ in range(2):
        a = np.vstack([w * r[:, free] for w, r in zip(weights, rows, strict=True)])
        b = np.concatenate([w * y for w, y in zip(weights, rhs, strict=True)])
        scale = np.maximum(np.sqrt(np.mean(a * a, axis=0)), 1e-12)
        sol = lsq_linear(a / scale, b, bounds=(lo * scale, hi * scale), method="bvls")
        theta[list(free)] = sol.x / scale
        res = [r[:, free] @ theta[list(free)] - y for r, y in zip(rows, rhs, strict=True)]
        weights = [1.0 / max(float(np.sqrt(np.mean(e * e))), 1e-9) for e in res]
    return theta


# ---------------------------------------------------------------------------
# Simulation error
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class Windows:
    """The fit's simulation windows: start velocities (K, 3), held inputs (K, L, 2), measured (K, L, 3)."""

    nu0: FloatArray
    tau: FloatArray
    measured: FloatArray
    dt: float


def make_windows(records: Sequence[Record], opts: FitOptions) -> Windows:
    dt = records[0].dt
    for rec in records:
        if abs(rec.dt - dt) > 1e-6 * dt:
            raise ValueError(f"{rec.name}: sample period {rec.dt:g} s differs from {records[0].name}'s {dt:g} s")
    length = max(2, int(round(opts.horizon / dt)))
    nu0, tau, meas = [], [], []
    for rec in records:
        lagged = acting_wrench(rec, opts.input_lag)
        for s in range(0, len(rec) - length, length):
            nu0.append(start_velocity(rec, s))
            tau.append(lagged[s : s + length])
            meas.append(rec.nu[s + 1 : s + length + 1])
    if not nu0:
        raise ValueError(f"records: shorter than one {opts.horizon:g} s simulation window")
    return Windows(np.array(nu0), np.array(tau), np.array(meas), dt)


def simulate_windows(theta: FloatArray, w: Windows, nu0: FloatArray | None = None) -> FloatArray:
    """nu over every window for each parameter set: theta (B, 18) -> (B, K, L, 3), RK4, wrench held.

    ``nu0`` (B, K, 3): each set's start velocities (default: the windows' own, for every set)."""
    # the model's parameter record (VesselParams.packed's type), each entry (B, 1): broadcast over the K windows
    P = HullValues(*(theta[:, i : i + 1] for i in range(N_PARAMS)))  # type: ignore[arg-type]
    B, (K, L, _) = theta.shape[0], w.tau.shape
    start = np.broadcast_to(w.nu0, (B, K, 3)) if nu0 is None else nu0
    u, v, r = (start[:, :, j].copy() for j in range(3))
    out = np.empty((B, K, L, 3))
    h = w.dt

    def acc(u: FloatArray, v: FloatArray, r: FloatArray, f1: FloatArray, f3: FloatArray) -> tuple[FloatArray, ...]:
        return body_acceleration_of(P, u, v, r, f1, 0.0, f3)  # type: ignore[arg-type,return-value]

    with np.errstate(all="ignore"):
        for k in range(L):
            f1, f3 = w.tau[:, k, 0], w.tau[:, k, 1]
            a1 = acc(u, v, r, f1, f3)
            a2 = acc(u + 0.5 * h * a1[0], v + 0.5 * h * a1[1], r + 0.5 * h * a1[2], f1, f3)
            a3 = acc(u + 0.5 * h * a2[0], v + 0.5 * h * a2[1], r + 0.5 * h * a2[2], f1, f3)
            a4 = acc(u + h * a3[0], v + h * a3[1], r + h * a3[2], f1, f3)
            u = np.clip(u + h / 6.0 * (a1[0] + 2.0 * a2[0] + 2.0 * a3[0] + a4[0]), -CLIP, CLIP)
            v = np.clip(v + h / 6.0 * (a1[1] + 2.0 * a2[1] + 2.0 * a3[1] + a4[1]), -CLIP, CLIP)
            r = np.clip(r + h / 6.0 * (a1[2] + 2.0 * a2[2] + 2.0 * a3[2] + a4[2]), -CLIP, CLIP)
            out[:, :, k, 0], out[:, :, k, 1], out[:, :, k, 2] = u, v, r
    return np.nan_to_num(out, nan=CLIP, posinf=CLIP, neginf=-CLIP)


class _Problem:
    """The weighted simulation-error residuals over z = (theta_free / scale, start-velocity offsets).

    Each window's start velocity is estimated with the parameters (nu0 = the smoothed measurement
    + an offset in units of ``START_UNIT``): a noisy start otherwise biases the parameters, which
    then bend the window's first seconds towards it. The windows are independent, so one
    perturbation of a start component in every window at once gives that block of the Jacobian."""

    def __init__(self, w: Windows, free: Sequence[int], base: FloatArray, scale: FloatArray) -> None:
        self.w, self.free, self.base, self.scale = w, list(free), base, scale
        scale = np.sqrt(np.mean(w.measured**2, axis=(0, 1)))
        #: no DOF's weight beyond 1000 x the best excited one's (an unexcited sway or yaw: v = r = 0)
        self.floor = 1e-3 * float(np.max(scale)) + 1e-12
        self.sigma = np.maximum(scale, self.floor)
        self.p, self.K = len(self.free), len(w.nu0)
        self.nfev = 0

    def split(self, zs: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(theta (B, 18), nu0 (B, K, 3)) of parameter vectors zs (B, p + 3K)."""
        th = np.repeat(self.base[None, :], len(zs), axis=0)
        th[:, self.free] = zs[:, : self.p] * self.scale
        nu0 = self.w.nu0[None] + zs[:, self.p :].reshape(len(zs), self.K, 3) * START_UNIT
        return th, nu0

    def residual_sets(self, zs: FloatArray) -> FloatArray:
        self.nfev += len(zs)
        th, nu0 = self.split(zs)
        sim = simulate_windows(th, self.w, nu0)
        return ((sim - self.w.measured[None]) / self.sigma).reshape(len(zs), -1)

    def fun(self, z: FloatArray) -> FloatArray:
        return self.residual_sets(z[None, :])[0]

    def jac(self, z: FloatArray) -> FloatArray:
        p, K = self.p, self.K
        h = 1e-6 * np.maximum(np.abs(z[:p]), 1.0)
        hs = 1e-6
        sets = [z] + [z + np.eye(len(z))[i] * h[i] for i in range(p)]
        for j in range(3):  # start component j of every window at once
            dz = np.zeros(len(z))
            dz[p + j :: 3] = hs
            sets.append(z + dz)
        rs = self.residual_sets(np.array(sets))
        J = np.zeros((len(rs[0]), p + 3 * K))
        J[:, :p] = ((rs[1 : p + 1] - rs[0]) / h[:, None]).T
        rows = len(rs[0]) // K  # each window's residuals are one contiguous block
        for j in range(3):
            d = (rs[p + 1 + j] - rs[0]) / hs
            for k in range(K):
                J[k * rows : (k + 1) * rows, p + 3 * k + j] = d[k * rows : (k + 1) * rows]
        return J

    def rms(self, z: FloatArray) -> FloatArray:
        th, nu0 = self.split(z[None, :])
        sim = simulate_windows(th, self.w, nu0)[0]
        return np.sqrt(np.mean((sim - self.w.measured) ** 2, axis=(0, 1)))


def _scale(theta: FloatArray, prior: FloatArray | None) -> FloatArray:
    ref = np.abs(theta) if prior is None else np.maximum(np.abs(theta), np.abs(prior))
    floor = 1e-3 * max(float(np.max(ref[: len(INERTIA_KEYS)])), 1.0)
    return np.maximum(ref, floor)


def _solve(problem: _Problem, theta0: FloatArray, opts: FitOptions) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(theta at the optimum, 95 % half-widths of the free parameters, residual RMS per DOF)."""
    free, n0 = problem.free, 3 * problem.K
    lo, hi = _bounds(free)
    lo_z = np.concatenate([lo / problem.scale, np.full(n0, -np.inf)])
    hi_z = np.concatenate([hi / problem.scale, np.full(n0, np.inf)])
    z0 = np.clip(np.concatenate([theta0[free] / problem.scale, np.zeros(n0)]), lo_z + 1e-12, hi_z)
    tol = {"ftol": 1e-7, "xtol": 1e-7, "gtol": 1e-8}
    sol = least_squares(problem.fun, z0, problem.jac, (lo_z, hi_z), "trf", max_nfev=opts.max_nfev, **tol)
    problem.sigma = np.maximum(problem.rms(sol.x), problem.floor)  # re-weight each by its own residual's RMS
    sol = least_squares(problem.fun, sol.x, problem.jac, (lo_z, hi_z), "trf", max_nfev=opts.max_nfev, **tol)
    J, r = problem.jac(sol.x), problem.fun(sol.x)
    dof = max(len(r) - len(sol.x), 1)
    s2 = float(r @ r) / dof
    jtj = J.T @ J
    # a direction the data do not see (a zero column: no excitation) gets a huge variance, not pinv's zero
    ridge = 1e-12 * max(float(np.max(np.diag(jtj)[: len(free)])), 1e-300)
    inv = np.linalg.inv(jtj + ridge * np.eye(len(sol.x)))  # the start offsets marginalised out
    half = Z95 * np.sqrt(np.maximum(s2 * np.diag(inv)[: len(free)], 0.0)) * problem.scale
    # no information at all (a parameter the records never excite), whatever the noise: an infinite interval
    blind = np.diag(inv)[: len(free)] * float(np.max(np.diag(jtj)[: len(free)])) > BLIND
    half[blind] = np.inf
    theta = problem.split(sol.x[None, :])[0][0]
    return theta, half, problem.rms(sol.x)


def identify(
    records: Sequence[Record],
    prior: Mapping[str, float] | None = None,
    opts: FitOptions | None = None,
    fixed: Mapping[str, float] | None = None,
) -> FitResult:
    """Fit every parameter (module doc); ``prior``: a vessel's values for those the data cannot identify,
    ``fixed``: parameters held at given values from the start."""
    opts = opts or FitOptions()
    p_vec = None if prior is None else np.array([float(prior[k]) for k in PACKED_KEYS])
    held = dict(fixed or {})
    for k in held:
        if k not in PACKED_KEYS:
            raise ValueError(f"fixed.{k}: unknown parameter; expected one of {', '.join(PACKED_KEYS)}")
    base = np.zeros(N_PARAMS) if p_vec is None else p_vec.copy()
    for k, val in held.items():
        base[PACKED_KEYS.index(k)] = float(val)
    free = [i for i in range(N_PARAMS) if PACKED_KEYS[i] not in held]
    theta_ee = equation_error(records, free, base, opts)
    windows = make_windows(records, opts)
    fixed_from: dict[str, str] = {k: "given" for k in held}
    theta, messages = theta_ee.copy(), []
    if p_vec is not None:  # start from the prior where it simulates the records better than the estimate
        start = _Problem(windows, free, base, _scale(base, p_vec)[free])
        zero = np.zeros(3 * start.K)
        costs = [
            float(np.sum(start.fun(np.concatenate([th[free] / start.scale, zero])) ** 2)) for th in (theta_ee, base)
        ]
        if costs[1] < costs[0]:
            theta = base.copy()
            messages.append("the simulation error starts from the prior (it fits better than the equation error)")
    nfev = 0
    while True:
        problem = _Problem(windows, free, theta, _scale(theta, p_vec)[free])
        theta, half, rms = _solve(problem, theta, opts)
        nfev += problem.nfev
        rel = half / np.maximum(np.abs(theta[free]), 1e-12)
        bad = [free[j] for j in np.argsort(-rel) if rel[j] > opts.max_relative_ci]
        if not bad:
            break
        # the unseen at once, else the worst half first: a correlated partner may recover
        drop = [i for i in bad if not math.isfinite(half[free.index(i)])] or bad[: max(1, len(bad) // 2)]
        for i in drop:
            key, estimate = PACKED_KEYS[i], theta[i]
            if p_vec is not None:
                theta[i] = p_vec[i]
                fixed_from[key] = "prior"
            else:
                fixed_from[key] = "estimate"
            messages.append(
                f"{key}: not identifiable from these records (95 % CI +-{half[free.index(i)]:.3g} around "
                f"{estimate:.4g}); kept at the "
                f"{'prior' if p_vec is not None else 'estimate'} {theta[i]:.4g}"
            )
        free = [i for i in free if i not in drop]
        if not free:
            break
    ci = {k: math.nan for k in PACKED_KEYS}
    for j, i in enumerate(free):
        ci[PACKED_KEYS[i]] = float(half[j])
    return FitResult(
        theta={k: float(theta[i]) for i, k in enumerate(PACKED_KEYS)},
        ci95=ci,
        identifiable={k: k not in fixed_from for k in PACKED_KEYS},
        fixed_from=fixed_from,
        initial={k: float(theta_ee[i]) for i, k in enumerate(PACKED_KEYS)},
        rms={"u": float(rms[0]), "v": float(rms[1]), "r": float(rms[2])},
        nfev=nfev,
        windows=len(windows.nu0),
        horizon=opts.horizon,
        messages=messages,
    )
