"""The linearisation over one or two parameters, and where a mode crosses into instability (docs/analysis.md).

A sweep names dotted scenario keys (what ``--set`` takes: controller.W,
controller.gains.beta_2, vessel.plant_scale.N_r, ...) and their values, as
``KEY=START:STOP:COUNT`` (COUNT values, both ends included) or ``KEY=V1,V2,...``.
Each point is a fresh scenario analysed by ``linearize.analyze``. Along the
first parameter, between two neighbouring points where the largest growth rate
changes sign, the crossing is refined by bisection (to SWEEP_TOL of the
interval) and reported with the mode that crosses.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from iqv_metrics.analysis.linearize import Analysis, Mode, analyze
from iqv_metrics.analysis.step_map import AnalysisError
from iqv_metrics.scenario import load_scenario_dict, scenario_from_dict, set_dotted

#: Bisection of a crossing stops when the bracket is below this share of the grid interval.
SWEEP_TOL = 1e-4
MAX_SWEEP_POINTS = 400


@dataclass(frozen=True)
class SweepAxis:
    key: str
    values: tuple[float, ...]


@dataclass(frozen=True)
class SweepPoint:
    values: tuple[float, ...]  # one per axis
    analysis: Analysis | None
    error: str | None = None  # why this point has no operating point

    @property
    def slowest(self) -> Mode | None:
        return self.analysis.slowest if self.analysis is not None else None


@dataclass(frozen=True)
class Crossing:
    """The first parameter's value where the largest growth rate changes sign (others fixed)."""

    key: str
    value: float
    fixed: dict[str, float]  # the other axis' value, if any
    becomes: str  # "unstable" (growth rises through 0 with the value) or "stable"
    mode: Mode  # the crossing mode, at the crossing

    def to_json(self) -> dict[str, Any]:
        return {
            "key": self.key,
            "value": self.value,
            "fixed": self.fixed,
            "becomes": self.becomes,
            "frequency_hz": self.mode.frequency,
            "period_s": None if self.mode.omega == 0.0 else self.mode.period,
            "label": self.mode.label,
            "states": self.mode.states,
        }


@dataclass(frozen=True)
class Sweep:
    axes: tuple[SweepAxis, ...]
    points: list[SweepPoint]
    crossings: list[Crossing] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        rows = []
        for p in self.points:
            row: dict[str, Any] = dict(zip((a.key for a in self.axes), p.values, strict=True))
            if p.analysis is None:
                row["error"] = p.error
            else:
                m = p.analysis.slowest
                row.update(growth_per_s=m.growth, frequency_hz=m.frequency, label=m.label, states=m.states)
                row["modes"] = [md.to_json() for md in p.analysis.modes]
            rows.append(row)
        return {
            "axes": [{"key": a.key, "values": list(a.values)} for a in self.axes],
            "points": rows,
            "crossings": [c.to_json() for c in self.crossings],
        }


def parse_sweep(spec: str) -> SweepAxis:
    """'KEY=START:STOP:COUNT' or 'KEY=V1,V2,...' -> SweepAxis."""
    where = f"--sweep {spec}"
    if "=" not in spec:
        raise ValueError(f"{where}: expected KEY=START:STOP:COUNT or KEY=V1,V2,... (e.g. controller.W=0.05:0.4:8)")
    key, text = (part.strip() for part in spec.split("=", 1))
    if not key or not all(key.split(".")):
        raise ValueError(f"{where}: expected a dotted scenario key such as controller.W")
    try:
        if ":" in text:
            start, stop, count = text.split(":")
            n = int(count)
            if n < 2:
                raise ValueError
            values = tuple(float(v) for v in np.linspace(float(start), float(stop), n))
        else:
            values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise ValueError(
            f"{where}: expected START:STOP:COUNT (numbers, COUNT >= 2 an integer) or a comma-separated list of "
            f"numbers, got {text!r}"
        ) from None
    if len(set(values)) != len(values):
        raise ValueError(f"{where}: the values repeat")
    return SweepAxis(key, values)


def _analyze_at(
    base: Mapping[str, Any], base_dir: Path, axes: Sequence[SweepAxis], values: Sequence[float]
) -> SweepPoint:
    data = copy.deepcopy(dict(base))
    for axis, v in zip(axes, values, strict=True):
        set_dotted(data, axis.key, v)
    where = ", ".join(f"{a.key}={v:g}" for a, v in zip(axes, values, strict=True))
    try:
        scenario = scenario_from_dict(data, base_dir, where=f"sweep point {where}", owned=True)
    except ValueError as exc:
        raise ValueError(str(exc)) from None  # a bad key or value: the whole sweep is wrong
    try:
        return SweepPoint(tuple(values), analyze(scenario))
    except AnalysisError as exc:
        return SweepPoint(tuple(values), None, str(exc))


def _growth(p: SweepPoint) -> float | None:
    return p.slowest.growth if p.slowest is not None else None


def _refine(
    base: Mapping[str, Any], base_dir: Path, axes: Sequence[SweepAxis], lo: SweepPoint, hi: SweepPoint
) -> Crossing | None:
    """Bisect the first axis between two points whose largest growth rates have opposite signs."""
    a, b = lo, hi
    width = abs(hi.values[0] - lo.values[0])
    while abs(b.values[0] - a.values[0]) > SWEEP_TOL * width:
        mid_v = 0.5 * (a.values[0] + b.values[0])
        mid = _analyze_at(base, base_dir, axes, (mid_v, *lo.values[1:]))
        g_mid, g_a = _growth(mid), _growth(a)
        if g_mid is None or g_a is None:
            return None
        if (g_mid > 0.0) == (g_a > 0.0):
            a = mid
        else:
            b = mid
    end = b if (_growth(b) or 0.0) > 0.0 else a  # the unstable side: its slowest mode is the one that crossed
    assert end.slowest is not None
    g_lo = _growth(lo) or 0.0
    rising = (g_lo < 0.0) == (hi.values[0] > lo.values[0])
    fixed = {ax.key: v for ax, v in zip(axes[1:], lo.values[1:], strict=True)}
    value = 0.5 * (a.values[0] + b.values[0])
    return Crossing(axes[0].key, value, fixed, "unstable" if rising else "stable", end.slowest)


def sweep(path: str | Path, sets: Sequence[str] | None, axes: Sequence[SweepAxis]) -> Sweep:
    """Analyse the scenario at every point of the grid of axes (one or two) and find the crossings."""
    if not 1 <= len(axes) <= 2:
        raise ValueError("--sweep: expected one or two parameters")
    if len(axes) == 2 and axes[0].key == axes[1].key:
        raise ValueError(f"--sweep {axes[1].key}: the same key twice")
    count = int(np.prod([len(a.values) for a in axes]))
    if count > MAX_SWEEP_POINTS:
        raise ValueError(f"--sweep: {count} points, more than {MAX_SWEEP_POINTS}; use fewer values")
    base, base_dir = load_scenario_dict(path, list(sets or []))
    seconds = axes[1].values if len(axes) == 2 else (None,)
    points: list[SweepPoint] = []
    crossings: list[Crossing] = []
    for v2 in seconds:
        row = [_analyze_at(base, base_dir, axes, (v1,) if v2 is None else (v1, v2)) for v1 in axes[0].values]
        points.extend(row)
        for lo, hi in zip(row, row[1:], strict=False):
            g_lo, g_hi = _growth(lo), _growth(hi)
            if g_lo is not None and g_hi is not None and (g_lo > 0.0) != (g_hi > 0.0):
                found = _refine(base, base_dir, axes, lo, hi)
                if found is not None:
                    crossings.append(found)
    return Sweep(tuple(axes), points, crossings)
