"""iqv-metrics: evaluate recordings offline (eq. (68) metrics, limit report, energy split, plots).

    iqv-metrics RUN.mcap [MORE.mcap ...] [--json] [--csv FILE] [--plot DIR [--no-title] [--equal-aspect]]
                [--after SECONDS]
                [--vessel FILE | --scenario FILE [--set KEY=VALUE ...]] [--allow-partial]
                [--odom-topic TOPIC]

For each recording: read it (also a truncated one, or one without summary),
rebuild the time series from the recorded ``odom``, ``controller/internals``
and ``wrench_applied`` topics (``iqv_metrics.evaluation.series``), take the vessel
parameters from the manifest in the file (or from --vessel / --scenario),
and print the metrics in the layout of the paper's Table 2, the limit report
and the kinetic-energy split along the quasi-velocities. For a vessel with a
thruster layout the limit report adds each thruster's time at its forward and
reverse limits, from the allocator's recorded ``thrusters/<name>/cmd`` topics
or, for a simulator run with ``plant_thrusters``, from the recorded command
allocated again (``iqv_metrics.evaluation.thrusters``). Several recordings
give one side-by-side table and overlaid plots.

``--json`` prints, for one recording, one object with the metric keys of
tests/data/reference_values.json (MIA_xE ... Km) plus scenario, coupling,
reference_key, file, samples, t0, tf, limits, energy, recording; for several,
an object mapping each run's label to such an object.

Wall-clock recordings (stamps of the system clock, e.g. a real vessel) are
evaluated on the time since the trajectory's start (the first sample of the
recorded ``reference`` windows; without them, the first sample), with the
sample period and its jitter measured from the stamps. ``--odom-topic``
scores another odometry topic than the controller's ``odom`` (a ground truth,
a post-processed track): its states are interpolated at the controller's
sample stamps and the tracking errors recomputed from them and the desired
pose the controller logged. A recording of a simulator with a sensor model
holds ``odom_true`` (the plant's state; odom is then the noisy, late
measurement): it is scored by default, so the metrics are the vessel's.

A run is *complete* when the file is intact (finished by its writer, no
truncated or skipped bytes, CRCs matching) and its series has every sample of
the scenario (t = 0 .. n dt, no gap). Otherwise the metrics are still
computed, over what the file holds, and the result says ``complete: false``
with the covered interval and the gaps (``coverage``).

Exit status: 0 on success; 2 on bad arguments or an unusable recording (not
MCAP, no odometry, vessel unknown, a damaged manifest); 3 when a run diverged
(reported with its time, no metrics); 4 when a run is incomplete (metrics over
the part recorded) and ``--allow-partial`` was not given. Warnings go to stderr.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from iqv_metrics.bag.reader import Recording, RecordingReadError, read_recording, reference_key
from iqv_metrics.evaluation.cli_options import add_set_option
from iqv_metrics.evaluation.energy import EnergySplit, energy_split, format_energy_table
from iqv_metrics.evaluation.metrics import (
    METRIC_MEANS,
    LimitEntry,
    ThrusterLimitEntry,
    compute_metrics,
    format_metrics_table,
    format_thruster_report,
    limit_report,
)
from iqv_metrics.evaluation.series import (
    Coverage,
    SeriesResult,
    align_series,
    build_series,
    decode_states,
    find_coverage,
    internals_stamps,
    interpolate_states,
)
from iqv_metrics.evaluation.thrusters import recorded_thruster_use
from iqv_vessel_sim.current import OceanCurrent, current_from_config
from iqv_vessel_sim.model import DIVERGENCE_LIMIT, VesselParams, vessel_from_dict

FloatArray = NDArray[np.float64]

#: Exit status of a run that is not complete (without --allow-partial).
EXIT_PARTIAL = 4
#: Stamps beyond this (s, about three years) are taken as wall-clock time, not sim time.
WALL_CLOCK_AFTER_S = 1e8


class EvaluationError(RuntimeError):
    """The recording cannot be evaluated (message says why)."""


@dataclass
class Evaluation:
    label: str
    path: Path
    recording: Recording
    manifest: dict[str, Any] | None
    vessel: VesselParams
    current: OceanCurrent | None
    series: dict[str, FloatArray]
    series_info: SeriesResult
    metrics: dict[str, float] = field(default_factory=dict)
    limits: list[LimitEntry] = field(default_factory=list)
    #: per thruster, against the vessel's real envelope (empty without a source, see evaluation.thrusters)
    thruster_limits: list[ThrusterLimitEntry] = field(default_factory=list)
    thruster_source: str | None = None  # "topics" (the allocator's commands) or "reallocated" (plant_thrusters)
    energy: EnergySplit | None = None
    diverged_at: float | None = None
    warnings: list[str] = field(default_factory=list)
    coverage: Coverage | None = None
    time_origin_ns: int | None = None  # wall clock: the stamp taken as t = 0 (the trajectory's start)
    odom_topic: str = "odom"

    @property
    def ok(self) -> bool:
        return self.diverged_at is None

    @property
    def complete(self) -> bool:
        """The file is intact and the series covers the whole run without a gap."""
        return self.recording.intact and self.coverage is not None and self.coverage.complete

    def summary_json(self) -> dict[str, Any]:
        man = self.manifest or {}
        t = self.series.get("t", np.zeros(0))
        out: dict[str, Any] = {
            "scenario": man.get("scenario", ""),
            "coupling": man.get("coupling", ""),
            "reference_key": reference_key(man) if man else None,
            "file": str(self.path),
        }
        if self.diverged_at is not None:
            out["diverged_at"] = self.diverged_at
        out["complete"] = self.complete
        out["coverage"] = self.coverage.as_dict() if self.coverage is not None else None
        out["time_origin"] = self.time_origin_ns * 1e-9 if self.time_origin_ns is not None else None
        out["odom_topic"] = self.odom_topic
        out.update(self.metrics)
        out["samples"] = int(len(t))
        out["t0"] = float(t[0]) if len(t) else None
        out["tf"] = float(t[-1]) if len(t) else None
        out["limits"] = [
            {"signal": e.signal, "unit": e.unit, "limit": e.limit, "peak": e.peak, "time_above": e.time_above}
            for e in self.limits
        ]
        if self.thruster_limits:
            out["thrusters"] = {
                "source": self.thruster_source,
                "entries": [
                    {
                        "name": e.name,
                        "max_forward": e.max_forward,
                        "max_reverse": e.max_reverse,
                        "peak_forward": e.peak_forward,
                        "peak_reverse": e.peak_reverse,
                        "time_forward": e.time_forward,
                        "time_reverse": e.time_reverse,
                        "duration": e.duration,
                    }
                    for e in self.thruster_limits
                ],
            }
        if self.energy is not None:
            out["energy"] = self.energy.as_dict()
        rec = self.recording
        out["recording"] = {
            "messages": len(rec.messages),
            "bytes": rec.size_bytes,
            "complete": rec.intact,
            "truncated": rec.truncated,
            "skipped": [
                {
                    "start": r.start,
                    "end": r.end,
                    "reason": r.reason,
                    "log_start_ns": r.log_start_ns,
                    "log_end_ns": r.log_end_ns,
                }
                for r in rec.skipped
            ],
            "data_crc_ok": rec.data_crc_ok,
            "problems": list(rec.problems),
            "warnings": list(self.warnings),
        }
        return out


# ---------------------------------------------------------------------------
# Evaluation
# ---------------------------------------------------------------------------
def _vessel_from(rec: Recording, manifest: Mapping[str, Any] | None, override: VesselParams | None) -> VesselParams:
    if override is not None:
        return override
    if manifest and isinstance(manifest.get("vessel"), Mapping):
        try:
            return vessel_from_dict(manifest["vessel"], where=f"{rec.path} manifest.vessel")
        except ValueError as exc:
            raise EvaluationError(str(exc)) from exc
    raise EvaluationError(
        f"{rec.path}: no vessel parameters (the file has no iqv_manifest); pass --vessel FILE or --scenario FILE"
    )


def _current_from(manifest: Mapping[str, Any] | None) -> OceanCurrent | None:
    if not manifest or not isinstance(manifest.get("current"), Mapping):
        return None
    cfg = {k: v for k, v in manifest["current"].items() if k in ("V_x", "V_y")}
    try:
        return current_from_config(cfg)
    except ValueError:
        return None


def _mean_from(manifest: Mapping[str, Any] | None) -> str:
    """The recorded scenario's ``metrics.mean`` (the manifest's scenario_config; trapezoid when absent)."""
    config = manifest.get("scenario_config") if manifest else None
    block = config.get("metrics") if isinstance(config, Mapping) else None
    mean = block.get("mean") if isinstance(block, Mapping) else None
    return mean if mean in METRIC_MEANS else "trapezoid"


def _after_from(manifest: Mapping[str, Any] | None) -> float:
    """The recorded scenario's ``metrics.after`` (s; 0 when absent)."""
    config = manifest.get("scenario_config") if manifest else None
    block = config.get("metrics") if isinstance(config, Mapping) else None
    after = block.get("after") if isinstance(block, Mapping) else None
    return float(after) if isinstance(after, (int, float)) and not isinstance(after, bool) and after >= 0 else 0.0


def _first_bad(series: Mapping[str, FloatArray], limit: float = DIVERGENCE_LIMIT) -> int | None:
    """Index of the first sample with a non-finite or absurd state (a diverged run), else None."""
    bad = np.zeros(len(series["t"]), dtype=bool)
    for k in ("x", "y", "psi", "u", "v", "r", "tau_u_applied", "tau_r_applied"):
        if k in series:
            a = np.asarray(series[k], dtype=float)
            lim = limit * 1e3 if k.startswith("tau") else limit
            bad |= ~(np.abs(a) < lim)
    idx = np.flatnonzero(bad)
    return int(idx[0]) if len(idx) else None


def _first_nonfinite_odometry(odom: Sequence[Any]) -> float | None:
    """Stamp (s) of the first odometry message with a non-finite pose or twist (a diverged plant)."""
    for m in odom:
        p, tw = m.pose.pose, m.twist.twist
        vals = (p.position.x, p.position.y, p.orientation.z, p.orientation.w, tw.linear.x, tw.linear.y, tw.angular.z)
        if not all(math.isfinite(x) for x in vals):
            return int(m.header.stamp.sec) + int(m.header.stamp.nanosec) * 1e-9
    return None


def _diverged_per_diagnostics(rec: Recording) -> float | None:
    """The simulator's own verdict: a /diagnostics status carrying diverged_at."""
    topic = rec.find_topic("/diagnostics")
    if topic is None:
        return None
    from iqv_vessel_sim.ros.conversions import decode_diagnostics

    try:
        msgs = rec.decoded(topic)
    except Exception:  # diagnostics are advisory: never fail the evaluation on them
        return None
    for _, m in msgs:
        for values in decode_diagnostics(m).values():
            if "diverged_at" in values:
                try:
                    return float(values["diverged_at"])
                except ValueError:
                    continue
    return None


def evaluate_recording(
    path: str | Path,
    *,
    label: str | None = None,
    vessel: VesselParams | None = None,
    current: OceanCurrent | None = None,
    manifest_override: Mapping[str, Any] | None = None,
    odom_topic: str | None = None,
    after: float | None = None,
) -> Evaluation:
    """Read one recording, rebuild its series and compute everything (raises EvaluationError).

    ``odom_topic``: the odometry scored (None: odom_true when recorded, the simulator's true state
    beside a sensor model's measurement, else odom).

    ``after`` (s): the indices from the first sample + after on (None: the recorded ``metrics.after``)."""
    try:
        rec = read_recording(path)
    except RecordingReadError as exc:
        raise EvaluationError(str(exc)) from exc
    warnings: list[str] = []
    if manifest_override is not None:
        manifest: dict[str, Any] | None = dict(manifest_override)
    else:
        try:
            manifest = rec.manifest()
        except RecordingReadError as exc:
            if vessel is None:
                raise EvaluationError(f"{exc}; pass --scenario FILE or --vessel FILE to evaluate it") from exc
            warnings.append(f"{exc}; evaluated with the vessel given instead")
            manifest = None
    if rec.skipped:
        warnings.append(
            f"{len(rec.skipped)} damaged region(s) skipped ({'; '.join(r.reason for r in rec.skipped)}): "
            f"evaluated over the {len(rec.messages)} messages the rest holds"
        )
    if rec.truncated or not rec.has_summary:
        warnings.append(
            f"recording is incomplete ({'; '.join(rec.problems) or 'no summary'}): evaluated over the "
            f"{len(rec.messages)} messages it holds"
        )
    elif rec.problems and not rec.skipped:
        warnings.extend(rec.problems)

    if odom_topic is None:
        odom_topic = "odom_true" if rec.find_topic("odom_true") is not None else "odom"
    topics = {}
    for name in (odom_topic, "controller/internals", "wrench_applied"):
        topics[name] = rec.find_topic(name)
    odom_name, internals_name = topics[odom_topic], topics["controller/internals"]
    if odom_name is None:
        raise EvaluationError(
            f"{rec.path}: no odometry topic ({odom_topic}) recorded; topics: {sorted(rec.topic_types())}"
        )
    if internals_name is None:
        raise EvaluationError(
            f"{rec.path}: no controller/internals topic recorded; topics: {sorted(rec.topic_types())}"
        )
    try:
        odom = [m for _, m in rec.decoded(odom_name)]
        internals = [m for _, m in rec.decoded(internals_name)]
        applied = [m for _, m in rec.decoded(topics["wrench_applied"])] if topics["wrench_applied"] else None
    except (RecordingReadError, Exception) as exc:  # a schema mcap-ros2 cannot parse, corrupt CDR
        raise EvaluationError(f"{rec.path}: cannot decode messages: {type(exc).__name__}: {exc}") from exc
    if odom_topic == "odom":
        info = build_series(odom, internals, applied)
    else:  # another track: its states at the controller's sample stamps, the errors recomputed from them
        states, dup, rejected = decode_states(odom)
        info = align_series(interpolate_states(states, internals_stamps(internals)), internals, applied, dup, rejected)
        recompute_pose_errors(info.series, _error_rotation_from(manifest))
    series = info.series
    time_origin = None
    if len(series["t"]) and float(series["t"][0]) > WALL_CLOCK_AFTER_S:
        time_origin = _trajectory_start_ns(rec) or info.stamps_ns[0]
        series["t"] = np.asarray((np.asarray(info.stamps_ns, dtype=np.int64) - time_origin) * 1e-9, dtype=np.float64)
        warnings.append(
            f"wall-clock stamps: t is the time since the trajectory's start "
            f"({time_origin * 1e-9:.3f} s since the epoch)"
        )
    if applied is None:
        warnings.append("no wrench_applied recorded: MIAC uses the commanded wrench (exact without saturation)")
    for stream, stamps in info.missing.items():
        if stamps:
            warnings.append(
                f"{len(stamps)} odometry/internals stamps have no {stream} message (dropped from the series)"
            )
    if info.rejected:
        warnings.append(f"{info.rejected} messages rejected by the decoder (non-finite values or unknown frames)")
    n = len(series.get("t", ()))
    if n < 2:
        raise EvaluationError(f"{rec.path}: only {n} aligned odometry+internals samples; need at least 2 to evaluate")
    grid = _grid(manifest) if time_origin is None else None  # a wall clock is not on the scenario's grid
    cov = find_coverage(series["t"], grid, info.stamps_ns)
    if not cov.complete:
        msg = f"the series covers t = {cov.t0:.6g} .. {cov.tf:.6g} s"
        if cov.expected is not None:
            msg += f" of the scenario's {cov.expected[0]:.6g} .. {cov.expected[1]:.6g} s"
            msg += f" ({cov.missing_samples} of {grid[1] + 1} samples missing)" if grid else ""
        if cov.gaps:
            msg += f"; {len(cov.gaps)} gap(s), the first from t = {cov.gaps[0][0]:.6g} to {cov.gaps[0][1]:.6g} s"
        warnings.append(msg)

    v = _vessel_from(rec, manifest, vessel)
    cur = current if current is not None else _current_from(manifest)
    lab = label or rec.path.stem
    ev = Evaluation(
        lab,
        rec.path,
        rec,
        manifest,
        v,
        cur,
        series,
        info,
        warnings=warnings,
        coverage=cov,
        time_origin_ns=time_origin,
        odom_topic=topics[odom_topic] or odom_topic,
    )
    candidates = [float(series["t"][i]) for i in [_first_bad(series)] if i is not None]
    candidates += [t for t in [_first_nonfinite_odometry(odom), _diverged_per_diagnostics(rec)] if t is not None]
    if candidates:
        ev.diverged_at = min(candidates)
        return ev
    try:
        after_s = _after_from(manifest) if after is None else after
        ev.metrics = compute_metrics(series, v, cur, _mean_from(manifest), after_s)
    except ValueError as exc:
        raise EvaluationError(f"{rec.path}: {exc}") from exc
    if "tau_u" in series and "tau_r" in series:
        ev.limits = limit_report(series, v.limits)
    try:
        use = recorded_thruster_use(rec, series, manifest, v)
    except (ValueError, RecordingReadError) as exc:
        warnings.append(f"no per-thruster report: {exc}")
        use = None
    if use is not None:
        ev.thruster_limits, ev.thruster_source = use.entries, use.source
        warnings.extend(use.warnings)
    ev.energy = energy_split(series, v, cur)
    return ev


def _error_rotation_from(manifest: Mapping[str, Any] | None) -> str:
    """The recorded controller's error_rotation (heading when absent)."""
    config = manifest.get("scenario_config") if manifest else None
    block = config.get("controller") if isinstance(config, Mapping) else None
    rotation = block.get("error_rotation") if isinstance(block, Mapping) else None
    return rotation if rotation in ("heading", "heading_degrees") else "heading"


def recompute_pose_errors(series: dict[str, FloatArray], error_rotation: str = "heading") -> None:
    """x_E, y_E, psi_e, x_e, y_e from the series' pose and the desired pose (the controllers' formula,
    rotated as ``error_rotation`` says)."""
    from iqv_controller.errors import pose_errors

    missing = [k for k in ("x_d", "y_d", "psi_d") if k not in series]
    if missing:
        raise EvaluationError(f"--odom-topic: the controller's internals lack {', '.join(missing)}")
    n = len(series["t"])
    rows = [
        pose_errors(
            float(series["x"][i]),
            float(series["y"][i]),
            float(series["psi"][i]),
            _DesiredPose(
                float(series["x_d"][i]),
                float(series["y_d"][i]),  # type: ignore[arg-type]
                float(series["psi_d"][i]),
            ),
            error_rotation,
        )
        for i in range(n)
    ]
    for j, name in enumerate(("x_E", "y_E", "psi_e", "x_e", "y_e")):
        series[name] = np.array([r[j] for r in rows], dtype=float)


class _DesiredPose(NamedTuple):
    """The desired pose of one sample: what pose_errors reads of a Reference."""

    x_d: float  # m, NED
    y_d: float  # m
    psi_d: float  # rad


def _trajectory_start_ns(rec: Recording) -> int | None:
    """The earliest sample stamp of the recorded reference windows (the trajectory's t = 0), or None."""
    topic = rec.find_topic("reference")
    if topic is None:
        return None
    try:
        msgs = rec.decoded(topic)
    except Exception:  # the origin is a convenience: fall back to the first sample
        return None
    firsts = []
    for _, m in msgs:
        if m.points:
            d = m.points[0].time_from_start
            firsts.append(
                int(m.header.stamp.sec) * 1_000_000_000
                + int(m.header.stamp.nanosec)
                + int(d.sec) * 1_000_000_000
                + int(d.nanosec)
            )
    return min(firsts) if firsts else None


def _grid(manifest: Mapping[str, Any] | None) -> tuple[float, int] | None:
    """(dt, n) of the scenario the manifest describes, or None."""
    if not manifest:
        return None
    try:
        dt, duration = float(manifest["dt"]), float(manifest["duration"])
    except (KeyError, TypeError, ValueError):
        return None
    if not (math.isfinite(dt) and dt > 0 and math.isfinite(duration) and duration > 0):
        return None
    return dt, int(round(duration / dt))


def assign_labels(evals: Sequence[Evaluation]) -> None:
    """Label runs by their reference key (coupling/vehicle/trajectory/disturbance) when unique, else by file stem."""
    keys = [reference_key(e.manifest) if e.manifest else None for e in evals]
    for e, k in zip(evals, keys, strict=True):
        e.label = k if k is not None and keys.count(k) == 1 else e.path.stem
    seen: dict[str, int] = {}
    for e in evals:
        if e.label in seen:
            seen[e.label] += 1
            e.label = f"{e.label}#{seen[e.label]}"
        else:
            seen[e.label] = 1


# ---------------------------------------------------------------------------
# Text output
# ---------------------------------------------------------------------------
def format_limits_side_by_side(evals: Sequence[Evaluation]) -> str:
    names = [e.label for e in evals]
    width = max([24] + [len(n) for n in names])
    lines = [f"{'signal':<7} {'limit':>12} " + " ".join(f"{n:>{width}}" for n in names)]
    lines.append(f"{'':<7} {'':>12} " + " ".join(f"{'peak | time above':>{width}}" for _ in names))
    signals = [x.signal for x in next((e.limits for e in evals if e.limits), [])]
    for sig in signals:
        row = None
        cells = []
        for e in evals:
            entry = next((x for x in e.limits if x.signal == sig), None)
            if entry is None:
                cells.append(f"{'-':>{width}}")
                continue
            row = row or entry
            cells.append(f"{entry.peak:>10.4g} | {entry.time_above:>8.2f} s".rjust(width))
        assert row is not None
        lines.append(f"{sig:<7} {row.limit:>7.4g} {row.unit:<4} " + " ".join(cells))
    return "\n".join(lines)


def describe(e: Evaluation) -> str:
    rec = e.recording
    man = e.manifest or {}
    t = e.series["t"]
    state = "complete" if e.complete else "INCOMPLETE"
    parts = [
        f"{e.label}: {rec.path} ({rec.size_bytes / 1e6:.2f} MB, {len(rec.messages)} messages, {state})",
    ]
    cov = e.coverage
    measured = ""
    if cov is not None and cov.expected is None and cov.period is not None:
        measured = f"sample period {cov.period * 1e3:.4g} ms measured"
        if cov.jitter_rms is not None and cov.jitter_max is not None:
            measured += f" (jitter {cov.jitter_rms * 1e3:.3g} ms rms, {cov.jitter_max * 1e3:.3g} ms max)"
    if man:
        dt_text = f"dt = {man['dt']} s" if "dt" in man and not measured else (measured or "dt unknown")
        parts.append(
            f"  scenario {man.get('scenario', '?')}: {e.vessel.name}, {man.get('coupling', '?')} coupling, "
            f"{dt_text}, T = {man.get('duration', '?')} s"
        )
    elif measured:
        parts.append(f"  {e.vessel.name}: {measured}")
    clock = ""
    if e.time_origin_ns is not None:
        start = time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime(e.time_origin_ns * 1e-9))
        clock = f" after the trajectory's start ({start} UTC)"
    scored = f", odometry from {e.odom_topic}" if e.odom_topic.lstrip("/") != "odom" else ""
    parts.append(f"  series: {len(t)} samples, t = {t[0]:.6g} .. {t[-1]:.6g} s{clock}{scored}")
    if cov is not None and not e.complete:
        line = f"  PARTIAL: covers t = {cov.t0:.6g} .. {cov.tf:.6g} s"
        if cov.expected is not None:
            line += f" of {cov.expected[0]:.6g} .. {cov.expected[1]:.6g} s, {cov.missing_samples} samples missing"
        if cov.gaps:
            line += "; gaps " + ", ".join(f"{a:.6g}..{b:.6g} s" for a, b in cov.gaps[:5])
            line += " ..." if len(cov.gaps) > 5 else ""
        if not rec.intact:
            state = "cut short" if rec.truncated and rec.has_summary else "unfinished"  # summary read, end missing
            line += "; file " + ("damaged" if rec.skipped or rec.data_crc_ok is False else state)
        parts.append(line)
    return "\n".join(parts)


def write_csv(e: Evaluation, path: Path) -> None:
    cols = dict(e.series)
    if e.energy is not None:
        for k, v in e.energy.series.items():
            if k not in cols:
                cols[k] = v
    names = list(cols)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(names)
        arrays = [np.asarray(cols[k]) for k in names]
        for i in range(len(arrays[0])):
            w.writerow([repr(float(a[i])) for a in arrays])


def _csv_path(base: Path, e: Evaluation, index: int, many: bool) -> Path:
    if not many:
        return base
    safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in e.label)
    return base.with_name(f"{base.stem}-{index + 1}-{safe}{base.suffix or '.csv'}")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="iqv-metrics",
        description="Evaluate MCAP recordings: eq. (68) metrics (Table 2 layout), limits, energy split, plots.",
    )
    p.add_argument("recordings", nargs="+", help="MCAP files (or rosbag2 directories holding one .mcap)")
    p.add_argument("--json", action="store_true", help="print JSON (keys of tests/data/reference_values.json)")
    p.add_argument(
        "--csv",
        metavar="FILE",
        help="write the time series (one row per sample) to FILE (several recordings: FILE-<n>-<label>.csv)",
    )
    p.add_argument("--plot", metavar="DIR", help="write the figure set (a)-(g) and the energy view as PNG and SVG")
    p.add_argument(
        "--no-title",
        action="store_true",
        help="with --plot: no provenance line above the figures (for a paper whose caption says it)",
    )
    p.add_argument(
        "--equal-aspect",
        action="store_true",
        help="with --plot: the path (a) at true scale even when long and narrow (default: true scale up to 4:1)",
    )
    p.add_argument("--vessel", metavar="FILE", help="vessel YAML to use instead of the manifest's parameters")
    p.add_argument("--scenario", metavar="FILE", help="scenario YAML whose manifest replaces the recorded one")
    add_set_option(p, help="override a key of --scenario (repeatable)")
    p.add_argument(
        "--odom-topic",
        default=None,
        metavar="TOPIC",
        help="odometry topic to score (default: odom_true when recorded, the simulator's true state beside a "
        "sensor model, else the controller's odom), e.g. a ground truth; its states are interpolated at the "
        "controller's sample stamps",
    )
    p.add_argument(
        "--allow-partial",
        action="store_true",
        help=f"exit 0 for an incomplete run too (default: exit {EXIT_PARTIAL}; the metrics cover "
        "the part recorded either way)",
    )
    p.add_argument(
        "--after",
        type=float,
        metavar="SECONDS",
        help="the indices from this many seconds after the first sample on, e.g. 20 for 'RMS after 20 s' "
        "(default: the recorded scenario's metrics.after, else the whole run)",
    )
    p.add_argument("--quiet", action="store_true", help="no warnings on stderr")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    vessel = None
    manifest_override = None
    try:
        if args.vessel:
            from iqv_vessel_sim.vessel_setup import vessel_setup

            vessel = vessel_setup(args.vessel, where="--vessel").design
        if args.scenario:
            from iqv_metrics.bag.reader import build_manifest
            from iqv_metrics.scenario import load_scenario

            manifest_override = build_manifest(load_scenario(args.scenario, args.sets), args.scenario)
        elif args.sets:
            raise ValueError("--set needs --scenario")
        for flag, given in (("--no-title", args.no_title), ("--equal-aspect", args.equal_aspect)):
            if given and not args.plot:
                raise ValueError(f"{flag} shapes the figures: it needs --plot DIR")
    except (ValueError, OSError) as exc:
        print(f"iqv-metrics: error: {exc}", file=sys.stderr)
        return 2

    evals: list[Evaluation] = []
    start = time.perf_counter()
    for path in args.recordings:
        try:
            evals.append(
                evaluate_recording(
                    path,
                    vessel=vessel,
                    manifest_override=manifest_override,
                    odom_topic=args.odom_topic,
                    after=args.after,
                )
            )
        except EvaluationError as exc:
            print(f"iqv-metrics: error: {exc}", file=sys.stderr)
            return 2
    elapsed = time.perf_counter() - start
    assign_labels(evals)
    if not args.quiet:
        for e in evals:
            for w in e.warnings:
                print(f"iqv-metrics: warning: {e.label}: {w}", file=sys.stderr)

    status = 0 if all(e.ok for e in evals) else 3
    if status == 0 and not args.allow_partial and not all(e.complete for e in evals):
        status = EXIT_PARTIAL
    if args.csv:
        for i, e in enumerate(evals):
            write_csv(e, _csv_path(Path(args.csv), e, i, len(evals) > 1))
    plot_files: list[Path] = []
    if args.plot:
        from iqv_metrics.evaluation.plots import PlotRun, plot_runs

        runs = [PlotRun(e.label, e.series, e.vessel.limits, e.energy) for e in evals]
        title = " vs ".join(e.label for e in evals) if len(evals) > 1 else describe(evals[0]).splitlines()[0]
        plot_files = plot_runs(runs, args.plot, title=None if args.no_title else title, equal_aspect=args.equal_aspect)

    if args.json:
        if len(evals) == 1:
            print(json.dumps(_json_clean(evals[0].summary_json())))
        else:
            print(json.dumps({e.label: _json_clean(e.summary_json()) for e in evals}))
        return status

    for e in evals:
        print(describe(e))
    print(f"  (read and evaluated in {elapsed:.2f} s)")
    print()
    ok = [e for e in evals if e.ok]
    for e in evals:
        if not e.ok:
            print(
                f"{e.label}: diverged at t = {e.diverged_at:.6g} s "
                f"(state non-finite or beyond {DIVERGENCE_LIMIT:.0e}): no metrics"
            )
    if ok:
        print("Performance indices, eq. (68) (layout of the paper's Table 2)")
        print(format_metrics_table({e.label: e.metrics for e in ok}))
        print()
        if any(e.limits for e in ok):
            print("Limits (commanded wrench; checked and reported, not applied unless plant_saturation is on)")
            print(format_limits_side_by_side([e for e in ok if e.limits]))
            print()
        for e in ok:
            if e.thruster_limits:
                source = (
                    "the allocator's thrusters/<name>/cmd, on receive time"
                    if e.thruster_source == "topics"
                    else "the recorded command allocated again (plant_thrusters)"
                )
                print(f"Thrusters of {e.label}: the vessel's real envelope ({source})")
                print(format_thruster_report(e.thruster_limits))
                print()
        splits = {e.label: e.energy for e in ok if e.energy is not None}
        if splits:
            print("Kinetic energy along the quasi-velocities (time means, and share of K_m)")
            print(format_energy_table(splits))
    if status == EXIT_PARTIAL:
        print()
        print(
            f"incomplete run(s): {', '.join(e.label for e in evals if not e.complete)} "
            f"(exit {EXIT_PARTIAL}; --allow-partial accepts them)"
        )
    if plot_files:
        print()
        print(f"plots: {len(plot_files)} files in {args.plot} (fig_a..fig_g, fig_energy, overview; PNG and SVG)")
    return status


def _json_clean(obj: Any) -> Any:
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _json_clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_clean(v) for v in obj]
    return obj


if __name__ == "__main__":
    sys.exit(main())
