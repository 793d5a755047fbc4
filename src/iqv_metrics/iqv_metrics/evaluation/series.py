"""The metric time series from recorded messages (live subscriber or MCAP recording).

``build_series`` aligns, by header stamp, sequences of
- ``odom`` (nav_msgs/Odometry): t, x, y, psi, u, v, r (converted to NED/FRD by
  the frame ids; psi unwrapped along the run like the offline state),
- ``controller/internals`` (sensor_msgs/JointState): every named internal
  (x_E, y_E, psi_e, ..., tau_u, tau_r, x_d, y_d, psi_d, u_d, r_d),
- ``wrench_applied`` (geometry_msgs/WrenchStamped, optional): tau_u_applied,
  tau_r_applied (without it, the commanded tau_u, tau_r are used, which is
  exact when the plant does not saturate),
into arrays named as the common signals where available (plus any other
internal). It reads message attributes only (``header.stamp.sec``,
``pose.pose.position.x``, ``name``, ``position``, ...), so it works on rclpy
messages and on mcap-ros2-support's decoded messages alike.

Samples are the stamps present in both odometry and internals; a stamp
received twice (a re-published t_0) is kept once (the first). Gaps are
reported, never filled.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from itertools import pairwise
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from iqv_controller.errors import REFERENCE_SIGNALS, TRACKING_SIGNALS
from iqv_vessel_sim.ros.conversions import NS_PER_S, decode_odometry, decode_wrench

V = TypeVar("V")

#: Signals every run logs per sample, in this order (units in docs/nodes.md): t, the state, the reference's
#: and the tracking's signals (iqv_controller.errors), the applied wrench; the controller's own signals
#: (``controller.internal_names``) follow them.
COMMON_SIGNALS = (
    ("t", "x", "y", "psi", "u", "v", "r") + REFERENCE_SIGNALS + TRACKING_SIGNALS + ("tau_u_applied", "tau_r_applied")
)

#: The common signal names come first, in this order; the controller's own follow.
SIGNAL_ORDER: tuple[str, ...] = COMMON_SIGNALS


def _stamp(msg: Any) -> int:
    s = msg.header.stamp
    return int(s.sec) * NS_PER_S + int(s.nanosec)


def by_stamp(messages: Iterable[Any], decode: Callable[[Any], tuple[int, V]]) -> tuple[dict[int, V], int, int]:
    """({stamp ns: value}, duplicates, rejected) of messages that ``decode`` reads as (stamp ns, value): a
    stamp received twice is kept once (the first), a message decode refuses (ValueError) is counted."""
    out: dict[int, V] = {}
    dup = rejected = 0
    for msg in messages:
        try:
            ns, value = decode(msg)
        except ValueError:
            rejected += 1
            continue
        if ns in out:
            dup += 1
            continue
        out[ns] = value
    return out, dup, rejected


def _state(msg: Any) -> tuple[int, tuple[float, ...]]:
    o = decode_odometry(msg)
    return o.stamp_ns, (o.x, o.y, o.psi, o.u, o.v, o.r)


def _internals(msg: Any) -> tuple[int, dict[str, float]]:
    # a malformed message's name and position lists may differ in length: pair what is there
    return _stamp(msg), {str(n): float(v) for n, v in zip(msg.name, msg.position, strict=False)}


def _applied(msg: Any) -> tuple[int, tuple[float, float]]:
    w = decode_wrench(msg)
    return w.stamp_ns, (w.tau_u, w.tau_r)


@dataclass
class SeriesResult:
    series: dict[str, NDArray[np.float64]]
    stamps_ns: list[int]
    #: stamps (ns) present in one stream but missing from another: {"internals": [...], ...}
    missing: dict[str, list[int]] = field(default_factory=dict)
    duplicates: int = 0
    rejected: int = 0  # messages that could not be decoded (non-finite, bad frames)

    @property
    def complete(self) -> bool:
        return not any(self.missing.values())

    def check_grid(self, dt: float, n: int) -> list[int]:
        """The sample indices k = 0..n (t_k = k dt) that are absent."""
        dt_ns = int(round(dt * NS_PER_S))
        have = set(self.stamps_ns)
        return [k for k in range(n + 1) if k * dt_ns not in have]


@dataclass(frozen=True)
class Coverage:
    """Which part of the run a series covers (times in s, on the series' own time axis)."""

    t0: float | None  # first sample
    tf: float | None  # last sample
    expected: tuple[float, float] | None  # the scenario's [0, n dt] when known
    #: spans without samples inside [t0, tf]: (last sample before, first sample after)
    gaps: list[tuple[float, float]]
    missing_samples: int  # grid samples absent (inside and outside [t0, tf]); 0 without a grid
    period: float | None  # the scenario's dt, else the median sample spacing (s)
    jitter_rms: float | None = None  # rms deviation of the sample spacing from the period (s)
    jitter_max: float | None = None  # largest such deviation (s), gaps left out

    @property
    def complete(self) -> bool:
        """No gap, and (when the scenario is known) every sample from 0 to n dt present."""
        if self.t0 is None or self.gaps:
            return False
        if self.expected is not None:
            return self.missing_samples == 0
        return True

    def as_dict(self) -> dict[str, object]:
        return {
            "t0": self.t0,
            "tf": self.tf,
            "expected": list(self.expected) if self.expected is not None else None,
            "gaps": [list(g) for g in self.gaps],
            "missing_samples": self.missing_samples,
            "period": self.period,
            "jitter_rms": self.jitter_rms,
            "jitter_max": self.jitter_max,
        }


#: Without a scenario grid, a spacing above this many median periods is a gap.
GAP_FACTOR = 3.0


def find_coverage(
    t: NDArray[np.float64], grid: tuple[float, int] | None = None, stamps_ns: list[int] | None = None
) -> Coverage:
    """Covered interval and gaps of the sample times ``t`` (s).

    With ``grid = (dt, n)`` (the scenario's), the samples are t_k = k dt, k = 0..n,
    matched by their nanosecond stamps (``stamps_ns``); every absent k counts, and a
    run of absent k between two present samples is a gap. Without a grid, a spacing
    larger than GAP_FACTOR times the median spacing is a gap.
    """
    t = np.asarray(t, dtype=float)
    if len(t) == 0:
        exp = (0.0, grid[1] * grid[0]) if grid is not None else None
        return Coverage(None, None, exp, [], grid[1] + 1 if grid is not None else 0, grid[0] if grid else None)
    t0, tf = float(t[0]), float(t[-1])
    if grid is not None:
        dt, n = grid
        dt_ns = int(round(dt * NS_PER_S))
        have = sorted(stamps_ns if stamps_ns is not None else (int(round(x * NS_PER_S)) for x in t))
        present = sorted({ns // dt_ns for ns in have if ns % dt_ns == 0 and 0 <= ns // dt_ns <= n})
        gaps = [(a * dt, b * dt) for a, b in pairwise(present) if b - a > 1]
        return Coverage(t0, tf, (0.0, n * dt), gaps, (n + 1) - len(present), dt)
    if len(t) < 2:
        return Coverage(t0, tf, None, [], 0, None)
    d = np.diff(t)
    period = float(np.median(d))
    gap = d > GAP_FACTOR * period if period > 0 else np.zeros(len(d), dtype=bool)
    dev = np.abs(d[~gap] - period)
    jitter_rms = float(np.sqrt(np.mean(dev**2))) if len(dev) else None
    jitter_max = float(np.max(dev)) if len(dev) else None
    return Coverage(
        t0, tf, None, [(float(t[i]), float(t[i + 1])) for i in np.flatnonzero(gap)], 0, period, jitter_rms, jitter_max
    )


def decode_states(odometry: Iterable[Any]) -> tuple[dict[int, tuple[float, ...]], int, int]:
    """{stamp ns: (x, y, psi, u, v, r)} (NED/FRD) of odometry messages, duplicates, rejected."""
    return by_stamp(odometry, _state)


def internals_stamps(internals: Iterable[Any]) -> list[int]:
    """The header stamps (ns) of controller/internals messages."""
    return [_stamp(m) for m in internals]


def interpolate_states(
    odo: dict[int, tuple[float, ...]], at_ns: Iterable[int], gap_factor: float = GAP_FACTOR
) -> dict[int, tuple[float, ...]]:
    """States linearly interpolated at the stamps ``at_ns`` (heading unwrapped first).

    A stamp outside the odometry's span, or between two odometry samples further
    apart than ``gap_factor`` times their median spacing, gets no state (a gap,
    never filled).
    """
    if len(odo) < 2:
        return {ns: odo[ns] for ns in at_ns if ns in odo}
    stamps = np.array(sorted(odo), dtype=np.int64)
    vals = np.array([odo[int(k)] for k in stamps], dtype=float)
    vals[:, 2] = np.unwrap(vals[:, 2])
    spacing = np.diff(stamps)
    limit = gap_factor * float(np.median(spacing))
    out: dict[int, tuple[float, ...]] = {}
    for ns in at_ns:
        i = int(np.searchsorted(stamps, ns, side="right"))
        if i == 0 or (i == len(stamps) and ns != stamps[-1]):
            continue
        if i == len(stamps) or stamps[i - 1] == ns:
            out[ns] = tuple(vals[i - 1])
            continue
        a, b = int(stamps[i - 1]), int(stamps[i])
        if b - a > limit:
            continue
        w = (ns - a) / (b - a)
        out[ns] = tuple((1.0 - w) * vals[i - 1] + w * vals[i])
    return out


def build_series(
    odometry: Iterable[Any], internals: Iterable[Any], applied: Iterable[Any] | None = None
) -> SeriesResult:
    """Align the three streams by stamp and return the named arrays (see module doc)."""
    odo, dup, rejected = decode_states(odometry)
    return align_series(odo, internals, applied, dup, rejected)


def align_series(
    odo: dict[int, tuple[float, ...]],
    internals: Iterable[Any],
    applied: Iterable[Any] | None = None,
    dup: int = 0,
    rejected: int = 0,
) -> SeriesResult:
    """Align states {stamp: (x, y, psi, u, v, r)} with the internals (and applied wrench) by stamp."""
    ints, dup_i, rejected_i = by_stamp(internals, _internals)
    dup, rejected = dup + dup_i, rejected + rejected_i
    app: dict[int, tuple[float, float]] | None = None
    if applied is not None:
        app, dup_a, rejected_a = by_stamp(applied, _applied)
        dup, rejected = dup + dup_a, rejected + rejected_a
        if not app:
            app = None

    stamps = sorted(set(odo) & set(ints))
    missing = {
        "internals": sorted(set(odo) - set(ints)),
        "odometry": sorted(set(ints) - set(odo)),
    }
    if app is not None:
        missing["wrench_applied"] = [s for s in stamps if s not in app]
    names: list[str] = []
    for ns in stamps[:1]:
        names = list(ints[ns])
    cols: dict[str, list[float]] = {k: [] for k in ("t", "x", "y", "psi", "u", "v", "r")}
    for n in names:
        cols.setdefault(n, [])
    cols["tau_u_applied"] = []
    cols["tau_r_applied"] = []
    for ns in stamps:
        x, y, psi, u, v, r = odo[ns]
        cols["t"].append(ns / NS_PER_S)
        cols["x"].append(x)
        cols["y"].append(y)
        cols["psi"].append(psi)
        cols["u"].append(u)
        cols["v"].append(v)
        cols["r"].append(r)
        row = ints[ns]
        for n in names:
            cols[n].append(row.get(n, float("nan")))
        a = app.get(ns) if app is not None else None
        if a is None:
            a = (row.get("tau_u", float("nan")), row.get("tau_r", float("nan")))
        cols["tau_u_applied"].append(a[0])
        cols["tau_r_applied"].append(a[1])
    series = {k: np.asarray(v, dtype=float) for k, v in cols.items()}
    if len(series["psi"]):
        series["psi"] = np.unwrap(series["psi"])
    # common signals first, then any extra internals
    ordered = {k: series[k] for k in SIGNAL_ORDER if k in series}
    ordered.update({k: v for k, v in series.items() if k not in ordered})
    return SeriesResult(ordered, stamps, missing, dup, rejected)
