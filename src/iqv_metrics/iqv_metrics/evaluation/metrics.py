"""Performance indices of eq. (68) and the limit report, on recorded time stamps.

All integrals are trapezoids over the given (possibly uneven) stamps t_0..t_f:
    MIA(e)  = int |e| dt / (t_f - t_0)
    MIAC(tau) = int |tau| dt / (t_f - t_0)     (applied torque)
    RMS     = sqrt(int (x_E^2 + y_E^2) dt / (t_f - t_0))
    K_m     = int KE dt / (t_f - t_0),  KE = 1/2 nu^T M nu with the true M
with u_e = u - zeta_1d and r_e = r - zeta_3d (docs/interpretation.md).
``mean="sample"`` (the scenario's ``metrics.mean``, a paper-compatibility option)
takes each mean as the plain sample mean over the logged samples instead, as the
paper's "K_m = mean(KE)" (MATLAB's mean) suggests; RMS = sqrt(mean(x_E^2 + y_E^2)).

The integrands are one ``@scalar`` function (iqv_vessel_sim.scalar),
``metric_integrands``, applied here to whole arrays and by the campaigns' batch
kernel sample by sample (with running trapezoid sums, ``trapezoid_increment``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from iqv_vessel_sim.current import OceanCurrent, water_relative_velocity
from iqv_vessel_sim.model import FloatOrArray, Thruster, VesselLimits, VesselParams, kinetic_energy
from iqv_vessel_sim.scalar import scalar
from iqv_vessel_sim.thrusters import saturated_mask

FloatArray = NDArray[np.float64]

#: Metric keys, in the row order of the paper's Tables 2 and 3.
METRIC_KEYS = (
    "MIA_xE",
    "MIA_yE",
    "MIA_psie",
    "MIA_xe",
    "MIA_ye",
    "MIA_ue",
    "MIA_re",
    "MIAC_tu",
    "MIAC_tr",
    "RMS_e",
    "Km",
)
METRIC_LABELS = {
    "MIA_xE": ("MIA", "x_e^E", "m"),
    "MIA_yE": ("MIA", "y_e^E", "m"),
    "MIA_psie": ("MIA", "psi_e", "rad"),
    "MIA_xe": ("MIA", "x_e", "m"),
    "MIA_ye": ("MIA", "y_e", "m"),
    "MIA_ue": ("MIA", "u_e", "m/s"),
    "MIA_re": ("MIA", "r_e", "rad/s"),
    "MIAC_tu": ("MIAC", "tau_u", "N"),
    "MIAC_tr": ("MIAC", "tau_r", "N m"),
    "RMS_e": ("RMS", "||e||", "m"),
    "Km": ("KE", "K_m", "J"),
    "MIAC_tu_norm": ("MIAC", "tau_u/m11", "m/s^2"),
    "MIAC_tr_norm": ("MIAC", "tau_r/N3", "rad/s^2"),
}

#: Each index's position in METRIC_LABELS: the order of metric_integrands and of the batch kernel's
#: output columns (offline.layout.METRIC_COLUMNS).
METRIC_INDEX = {key: i for i, key in enumerate(METRIC_LABELS)}
N_METRICS = len(METRIC_LABELS)
RMS_E, MIA_UE, MIA_RE, MIAC_TU_NORM, MIAC_TR_NORM = (
    METRIC_INDEX[k] for k in ("RMS_e", "MIA_ue", "MIA_re", "MIAC_tu_norm", "MIAC_tr_norm")
)

#: The signals the metrics need (names used by the engine, the recorder and the evaluator).
REQUIRED_SIGNALS = (
    "t",
    "u",
    "v",
    "r",
    "x_E",
    "y_E",
    "psi_e",
    "x_e",
    "y_e",
    "tau_u_applied",
    "tau_r_applied",
)
#: Optional signals: the IQV virtual velocities give MIA(u_e), MIA(r_e); the CL
#: controller's normalised command gives Table 4's MIAC in m/s^2 and rad/s^2.
VELOCITY_ERROR_SIGNALS = ("zeta_1d", "zeta_3d")
NORMALISED_COMMAND_SIGNALS = ("tau_u_norm", "tau_r_norm")


@scalar
def metric_integrands(
    x_E: FloatOrArray,
    y_E: FloatOrArray,
    psi_e: FloatOrArray,
    x_e: FloatOrArray,
    y_e: FloatOrArray,
    u: FloatOrArray,
    zeta_1d: FloatOrArray,
    r: FloatOrArray,
    zeta_3d: FloatOrArray,
    tau_u: FloatOrArray,
    tau_r: FloatOrArray,
    ke: FloatOrArray,
    tau_u_norm: FloatOrArray,
    tau_r_norm: FloatOrArray,
) -> tuple[FloatOrArray, ...]:  # 13 integrands
    """The integrands of eq. (68) in METRIC_LABELS order (RMS_e: x_E^2 + y_E^2, its time mean's root), with
    u_e = u - zeta_1d and r_e = r - zeta_3d (zeta_1d = zeta_3d = 0 for a controller without them).

    Floats or numpy arrays alike (abs of an array is np.abs)."""
    return (
        abs(x_E),
        abs(y_E),
        abs(psi_e),
        abs(x_e),
        abs(y_e),
        abs(u - zeta_1d),
        abs(r - zeta_3d),
        abs(tau_u),
        abs(tau_r),
        x_E * x_E + y_E * y_E,
        ke,
        abs(tau_u_norm),
        abs(tau_r_norm),
    )


@scalar
def finish_metrics(means: FloatArray, has_ue: bool, has_norm: bool) -> None:
    """Eq. (68)'s indices from the time means of metric_integrands, in place (METRIC_LABELS order):
    RMS_e is the root of its mean; MIA_ue and MIA_re are NaN without the desired velocities (CL), the
    normalised MIAC NaN without the normalised commands (IQV). NaN: the index does not apply."""
    means[RMS_E] = math.sqrt(means[RMS_E])
    if not has_ue:
        means[MIA_UE] = math.nan
        means[MIA_RE] = math.nan
    if not has_norm:
        means[MIAC_TU_NORM] = math.nan
        means[MIAC_TR_NORM] = math.nan


@scalar
def trapezoid_increment(y0: FloatOrArray, y1: FloatOrArray, t0: FloatOrArray, t1: FloatOrArray) -> FloatOrArray:
    """One trapezoid of ``trapezoid``: 1/2 (y1 + y0) (t1 - t0); floats or numpy arrays alike."""
    return 0.5 * (y1 + y0) * (t1 - t0)


#: numpy's pairwise summation: blocks of up to PAIRWISE_BLOCK, 8 partial sums (numpy/_core/src/umath/loops_utils.h.src)
PAIRWISE_BLOCK = 128


@scalar
def _block_sum(a: FloatArray, lo: int, n: int) -> float:
    """numpy's sum of one block (n <= PAIRWISE_BLOCK): 8 interleaved partial sums, then the rest."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[lo + i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    while i < n - n % 8:
        j = lo + i
        r0 += a[j]
        r1 += a[j + 1]
        r2 += a[j + 2]
        r3 += a[j + 3]
        r4 += a[j + 4]
        r5 += a[j + 5]
        r6 += a[j + 6]
        r7 += a[j + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@scalar
def pairwise_sum(a: FloatArray, n: int) -> float:
    """sum(a[:n]) in numpy's pairwise order, so that a running kernel's sums equal np.sum bit for bit.

    numpy halves a span longer than PAIRWISE_BLOCK at n/2 rounded down to a multiple of 8 and adds
    the halves' sums; this walks the same tree with an explicit stack (no recursion)."""
    lo_stack = np.zeros(64, dtype=np.int64)
    n_stack = np.zeros(64, dtype=np.int64)
    left = np.zeros(64)
    phase = np.zeros(64, dtype=np.int64)  # 0: left half pending, 1: right half pending
    top = 0
    lo_stack[0], n_stack[0], phase[0] = 0, n, 0
    while True:
        m = n_stack[top]
        if m > PAIRWISE_BLOCK:
            half = m // 2
            half -= half % 8
            # descend into the left half
            lo_stack[top + 1], n_stack[top + 1], phase[top + 1] = lo_stack[top], half, 0
            top += 1
            continue
        value = _block_sum(a, lo_stack[top], m)
        # hand the value up until a parent still needs its right half
        while True:
            top -= 1
            if top < 0:
                return 0.0 + value  # numpy starts the reduction at the identity 0
            if phase[top] == 0:
                left[top] = value
                phase[top] = 1
                half = n_stack[top] // 2
                half -= half % 8
                lo_stack[top + 1], n_stack[top + 1], phase[top + 1] = lo_stack[top] + half, n_stack[top] - half, 0
                top += 1
                break
            value = left[top] + value


@scalar
def block_sum(a: FloatArray, n: int) -> float:
    """numpy's sum of one leaf of the pairwise tree, a[:n] (n <= PAIRWISE_BLOCK)."""
    return _block_sum(a, 0, n)


@scalar
def pairwise_plan(n: int, leaves: NDArray[np.int64], merges: NDArray[np.int64]) -> int:
    """pairwise_sum's tree over n values, leaf by leaf, for a sum taken while the values arrive.

    leaves[i]: the length of the i-th leaf (a block summed by ``_block_sum``); merges[i]: how many
    pair sums (left + right, the two partial sums on top of a stack) complete after that leaf.
    Returns the number of leaves (the arrays need n // 32 + 2 entries). Summing leaf by leaf in
    this plan gives pairwise_sum's value bit for bit (then 0.0 + the last partial sum)."""
    span = np.zeros(128, dtype=np.int64)
    right = np.zeros(128, dtype=np.int64)  # right links at the end of the path to this span
    top = 0
    span[0], right[0] = n, 0
    count = 0
    while top >= 0:
        m, r = span[top], right[top]
        top -= 1
        if m > PAIRWISE_BLOCK:
            half = m // 2
            half -= half % 8
            span[top + 1], right[top + 1] = m - half, r + 1  # the right half, after the left
            span[top + 2], right[top + 2] = half, 0
            top += 2
        else:
            leaves[count], merges[count] = m, r
            count += 1
    return count


def trapezoid(y: FloatArray, t: FloatArray) -> float:
    y = np.asarray(y, dtype=float)
    t = np.asarray(t, dtype=float)
    if y.shape != t.shape or y.ndim != 1:
        raise ValueError(f"trapezoid: samples and stamps must be 1-D of equal length, got {y.shape} and {t.shape}")
    if len(t) < 2:
        return 0.0
    return float(np.sum(trapezoid_increment(y[:-1], y[1:], t[:-1], t[1:])))


def time_mean(y: FloatArray, t: FloatArray) -> float:
    """int y dt / (t_f - t_0)."""
    t = np.asarray(t, dtype=float)
    if len(t) < 2 or not t[-1] > t[0]:
        raise ValueError("metrics: need at least two samples spanning a positive time")
    return trapezoid(y, t) / float(t[-1] - t[0])


#: How compute_metrics averages over time: trapezoid over the stamps (the default), or the plain
#: sample mean (scenario ``metrics.mean``; docs/interpretation.md, addendum of 2026-12-20).
METRIC_MEANS = ("trapezoid", "sample")


def sample_mean(y: FloatArray, t: FloatArray) -> float:
    """sum(y_k) / (n + 1) over the samples (the stamps only checked: at least two, spanning time)."""
    t = np.asarray(t, dtype=float)
    if len(t) < 2 or not t[-1] > t[0]:
        raise ValueError("metrics: need at least two samples spanning a positive time")
    return float(np.mean(np.asarray(y, dtype=float)))


def mia(e: FloatArray, t: FloatArray) -> float:
    return time_mean(np.abs(e), t)


def kinetic_energy_series(p: VesselParams, u: FloatArray, v: FloatArray, r: FloatArray) -> FloatArray:
    """KE(t) = 1/2 nu^T M nu (J), the model's formula applied elementwise."""
    return np.asarray(kinetic_energy(p, u, v, r), dtype=np.float64)


def water_relative(series: Mapping[str, FloatArray], current: OceanCurrent | None) -> tuple[FloatArray, FloatArray]:
    """(u_r, v_r) = (u, v) - R(psi)^T [V_x, V_y]: the velocity relative to the water (m/s)."""
    u = np.asarray(series["u"], dtype=float)
    v = np.asarray(series["v"], dtype=float)
    if current is None or current.is_zero:
        return u, v
    if "psi" not in series:
        raise ValueError("metrics: with a current, the time series needs psi (for the relative velocity)")
    psi = np.asarray(series["psi"], dtype=float)
    return water_relative_velocity(np.cos(psi), np.sin(psi), u, v, current.V_x, current.V_y)


#: The order of compute_metrics' keys.
_RESULT_ORDER = METRIC_KEYS[:9] + ("MIAC_tu_norm", "MIAC_tr_norm") + METRIC_KEYS[9:]


def compute_metrics(
    series: Mapping[str, FloatArray],
    vessel: VesselParams,
    current: OceanCurrent | None = None,
    mean: str = "trapezoid",
    after: float = 0.0,
) -> dict[str, float]:
    """The indices of eq. (68) from a time series holding REQUIRED_SIGNALS (``mean``: METRIC_MEANS).

    ``after`` (s): only the samples from t_0 + after on count (t_0 the first sample's time: the start
    from rest skipped; the scenario's ``metrics.after``, ``--after`` of iqv-metrics and iqv-offline);
    0: the whole run.

    K_m uses the velocity relative to the water (nu - R^T V; the ground velocity
    when there is no current). MIA_ue/MIA_re need zeta_1d/zeta_3d (IQV);
    MIAC_tu_norm/MIAC_tr_norm need tau_u_norm/tau_r_norm (CL).
    """
    if mean not in METRIC_MEANS:
        raise ValueError(f"metrics.mean: expected one of {', '.join(METRIC_MEANS)}, got {mean!r}")
    missing = [k for k in REQUIRED_SIGNALS if k not in series]
    if missing:
        raise ValueError(f"metrics: the time series lacks {', '.join(missing)}")
    t = np.asarray(series["t"], dtype=float)
    if np.any(np.diff(t) < 0):
        raise ValueError("metrics: time stamps must be non-decreasing")
    if not (math.isfinite(after) and after >= 0.0):
        raise ValueError(f"metrics.after: expected a time >= 0 s, got {after!r}")
    if after > 0.0:
        keep = t >= t[0] + after if t.size else np.zeros(0, dtype=bool)
        if np.count_nonzero(keep) < 2:
            end = float(t[-1]) if t.size else 0.0
            raise ValueError(f"metrics.after: {after:g} s leaves fewer than two samples (the series ends at {end:g} s)")
        series = {k: (np.asarray(v)[keep] if np.shape(v) == t.shape else v) for k, v in series.items()}
        t = t[keep]
    u, r = np.asarray(series["u"], dtype=float), np.asarray(series["r"], dtype=float)
    x_E, y_E = np.asarray(series["x_E"], dtype=float), np.asarray(series["y_E"], dtype=float)
    u_r, v_r = water_relative(series, current)
    has_ue = all(k in series for k in VELOCITY_ERROR_SIGNALS)
    has_norm = all(k in series for k in NORMALISED_COMMAND_SIGNALS)
    zero = np.zeros_like(t)

    def signal(name: str, present: bool = True) -> FloatArray:
        return np.asarray(series[name], dtype=float) if present else zero

    integrands = metric_integrands(
        x_E,
        y_E,
        signal("psi_e"),
        signal("x_e"),
        signal("y_e"),
        u,
        signal("zeta_1d", has_ue),
        r,
        signal("zeta_3d", has_ue),
        signal("tau_u_applied"),
        signal("tau_r_applied"),
        kinetic_energy_series(vessel, u_r, v_r, r),
        signal("tau_u_norm", has_norm),
        signal("tau_r_norm", has_norm),
    )
    average = time_mean if mean == "trapezoid" else sample_mean
    means = np.array([average(y, t) for y in integrands], dtype=float)
    finish_metrics(means, has_ue, has_norm)
    absent = (() if has_ue else ("MIA_ue", "MIA_re")) + (() if has_norm else ("MIAC_tu_norm", "MIAC_tr_norm"))
    return {k: float(means[METRIC_INDEX[k]]) for k in _RESULT_ORDER if k not in absent}


@dataclass(frozen=True)
class LimitEntry:
    signal: str
    unit: str
    limit: float
    peak: float  # max |signal|
    time_above: float  # s with |signal| > limit (piecewise-constant on the stamps)


#: The limit report's signals (the velocities and the commanded wrench), in its order (and the batch
#: kernel's limit columns'), with their units and the VesselLimits field of each one's limit.
LIMIT_SIGNALS = ("u", "v", "tau_u", "tau_r")
LIMIT_UNITS = {"u": "m/s", "v": "m/s", "tau_u": "N", "tau_r": "N m"}
LIMIT_OF = {"u": "u_max", "v": "v_max", "tau_u": "tau_u_max", "tau_r": "tau_r_max"}


@scalar
def time_above_increment(t0: FloatOrArray, t1: FloatOrArray, s0: FloatOrArray, limit: float) -> FloatOrArray:
    """The time (s) of [t0, t1) above the limit: t1 - t0 when |s0| > limit (the sample holding until
    the next stamp), else 0; floats or numpy arrays alike (the bool counts as 1 or 0)."""
    return (t1 - t0) * (abs(s0) > limit)


def time_above(signal: FloatArray, t: FloatArray, limit: float) -> float:
    """Total time (s) during which |signal| > limit, each sample holding until the next stamp."""
    s = np.asarray(signal, dtype=float)
    t = np.asarray(t, dtype=float)
    if len(t) < 2:
        return 0.0
    return float(np.sum(time_above_increment(t[:-1], t[1:], s[:-1], limit)))


def limit_report(series: Mapping[str, FloatArray], limits: VesselLimits) -> list[LimitEntry]:
    """Peak |u|, |v|, |tau_u|, |tau_r| (commanded) and time above each limit (LIMIT_SIGNALS)."""
    t = np.asarray(series["t"], dtype=float)
    entries = []
    for name in LIMIT_SIGNALS:
        sig, lim = series[name], getattr(limits, LIMIT_OF[name])
        peak = float(np.max(np.abs(sig))) if len(sig) else 0.0
        entries.append(LimitEntry(name, LIMIT_UNITS[name], lim, peak, time_above(sig, t, lim)))
    return entries


@dataclass(frozen=True)
class ThrusterLimitEntry:
    """One thruster's use of its envelope over a run (the real vessel's limits, not the box)."""

    name: str
    max_forward: float  # N
    max_reverse: float  # N (magnitude)
    peak_forward: float  # N, largest commanded force ahead (0 if never ahead)
    peak_reverse: float  # N, largest commanded force astern, as a magnitude (0 if never astern)
    time_forward: float  # s at the forward limit (each sample holding until the next one)
    time_reverse: float  # s at the reverse limit
    duration: float  # s, the span the forces cover


def thruster_report(
    t: FloatArray, forces: Mapping[str, FloatArray], thrusters: tuple[Thruster, ...] | list[Thruster]
) -> list[ThrusterLimitEntry]:
    """Per thruster: peaks and the time at its forward and reverse limits.

    ``forces[name]``: the thruster's commanded force (N) at the times ``t`` (s),
    each sample holding until the next (a zero-order hold, as the commands are
    applied); "at a limit" is ``iqv_vessel_sim.thrusters.saturated_mask``.
    """
    t = np.asarray(t, dtype=float)
    out = []
    for th in thrusters:
        if th.name not in forces:
            continue
        f = np.asarray(forces[th.name], dtype=float)
        if f.shape != t.shape:
            raise ValueError(f"thruster {th.name}: {len(f)} forces for {len(t)} times")
        fwd, rev = saturated_mask(f, np.float64(-th.max_reverse), np.float64(th.max_forward))
        hold = np.diff(t) if len(t) > 1 else np.zeros(0)
        out.append(
            ThrusterLimitEntry(
                th.name,
                th.max_forward,
                th.max_reverse,
                float(max(np.max(f), 0.0)) if len(f) else 0.0,
                float(max(-np.min(f), 0.0)) if len(f) else 0.0,
                float(np.sum(hold * fwd[:-1])),
                float(np.sum(hold * rev[:-1])),
                float(t[-1] - t[0]) if len(t) > 1 else 0.0,
            )
        )
    return out


def format_thruster_report(entries: list[ThrusterLimitEntry]) -> str:
    lines = [
        f"{'thruster':<10} {'limits ahead/astern (N)':>24} {'peak ahead/astern (N)':>22} "
        f"{'at limit ahead (s)':>19} {'at limit astern (s)':>20}"
    ]
    for e in entries:
        ahead, astern = (
            f" ({100.0 * x / e.duration:4.1f} %)" if e.duration > 0 else "" for x in (e.time_forward, e.time_reverse)
        )
        lines.append(
            f"{e.name:<10} {e.max_forward:>11.4g} / {e.max_reverse:<10.4g} "
            f"{e.peak_forward:>10.4g} / {e.peak_reverse:<9.4g} "
            f"{e.time_forward:>10.3f}{ahead} {e.time_reverse:>11.3f}{astern}"
        )
    return "\n".join(lines)


def format_metrics_table(columns: Mapping[str, Mapping[str, float]]) -> str:
    """A Table-2-style text table: one row per index, one column per run."""
    names = list(columns)
    width = max([12] + [len(n) for n in names])
    lines = [f"{'Index':<6} {'':<8} {'unit':<6} " + " ".join(f"{n:>{width}}" for n in names)]
    extra = [k for k in METRIC_LABELS if k not in METRIC_KEYS and any(k in c for c in columns.values())]
    for key in list(METRIC_KEYS) + extra:
        group, label, unit = METRIC_LABELS[key]
        cells = []
        for n in names:
            value = columns[n].get(key)
            cells.append(f"{value:>{width}.6g}" if value is not None else f"{'-':>{width}}")
        lines.append(f"{group:<6} {label:<8} {unit:<6} " + " ".join(cells))
    return "\n".join(lines)


def format_limit_report(entries: list[LimitEntry]) -> str:
    lines = [f"{'signal':<7} {'limit':>10} {'peak':>12} {'time above (s)':>15}"]
    for e in entries:
        lines.append(f"{e.signal:<7} {e.limit:>6.4g} {e.unit:<3} {e.peak:>12.5g} {e.time_above:>15.3f}")
    return "\n".join(lines)
