"""Does the tuning's ranking of gain sets hold on the node set on the wall clock?

    iqv-tune TUNING.yaml --check-wall-clock GAINS [GAINS ...] [--check-runs N] [--check-duration S] [--out DIR]

For each gain set (a gains file: a plain mapping or an iqv-tune gains.yaml, resolved
like a scenario's ``controller.gains``, config/gains included):

- **the tools' score**: the tuning objective of the held-out campaign, exactly as
  iqv-tune's held-out check computes it (``objective.evaluate_runs`` on the held-out
  runs with the tuning's ``conditions``: its sensors' noise and latency, control
  period, thrusters), and the same objective on the runs that go through the node set;
- **the late loop's score**: the boat's loop with one more control period of latency, what a
  controller that missed every deadline would get (a held command answers an older measurement);
- **the ideal loop's score**: the same runs without the sensor model and the thrusters
  (the true state at once, the box-clipped plant), what a search that ignores the
  boat's loop would predict;
- **the water**: N of those held-out runs (spread evenly over the campaign) through
  ``iqv-experiment --pacing realtime --real-time-deadline hold``: separate node
  processes paced by the wall clock, a late command replaced by the last one (a real
  vessel's timing), the simulator drawing the same noise and latency and running the
  same thrusters; each run recorded to MCAP and scored from the file with the same
  cost (``objective.run_cost``: the true error against odom_true, from
  ``objective.after`` on), the runs of a gain set aggregated as the objective does.

Then Spearman's rho and Kendall's tau between the tools' and the water's scores
(tuning/ranking.py), and the ideal loop's for contrast; each run's deadline misses and
the machine's load average are kept, because on a loaded machine the wall-clock loop
misses deadlines the tools do not model. Writes DIR/report.md, DIR/wall_clock.json and
DIR/plots/ranking.png; the runs themselves go to DIR_RUNS (default
out/wall_clock/<tuning name>). See docs/tuning-command.md.
"""

from __future__ import annotations

import copy
import json
import math
import os
import shutil
import subprocess
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import yaml

from iqv_controller.factory import gains_from_file
from iqv_metrics.scenario import scenario_from_dict
from iqv_metrics.tuning.objective import evaluate_runs, run_cost
from iqv_metrics.tuning.ranking import RankAgreement, rank_agreement, ranks
from iqv_metrics.tuning.spec import RunSet, TuningSpec

#: scenario keys of the boat's loop that the ideal loop leaves out (plant_saturation: the box instead)
IMPERFECTIONS = ("sensors", "plant_thrusters", "actuators")
#: the simulator's and the controller's run statistics kept per wall-clock run
SIM_STATS = ("steps", "deadline_misses", "late_commands", "overruns", "slipped_s", "real_time_factor", "timeouts")
CTRL_STATS = ("samples", "latency_p50_us", "latency_p99_us", "latency_max_us", "zero_wrenches")


@dataclass(frozen=True)
class GainSet:
    label: str
    source: str
    gains: dict[str, float]


@dataclass
class WaterRun:
    """One held-out run through the node set on the wall clock."""

    index: int
    cost: float | None  # None: the run failed (no recording to score)
    diverged: bool = False
    metrics: dict[str, float] = field(default_factory=dict)
    stats: dict[str, float] = field(default_factory=dict)
    load: tuple[float, float] = (math.nan, math.nan)  # 1-min load average before and after the run
    wall_s: float = math.nan
    error: str | None = None

    def as_dict(self) -> dict[str, Any]:
        return {
            "index": self.index,
            "cost": self.cost,
            "diverged": self.diverged,
            "metrics": self.metrics,
            "stats": self.stats,
            "load": list(self.load),
            "wall_s": self.wall_s,
            "error": self.error,
        }


def load_gain_sets(spec: TuningSpec, names: Sequence[str]) -> list[GainSet]:
    """Each named gains file (cwd, the tuning's directory or config/gains), labelled by its stem."""
    out: list[GainSet] = []
    for name in names:
        where = f"--check-wall-clock {name}"
        base = spec.path.parent if not Path(name).is_file() else None
        gains = {str(k): float(v) for k, v in gains_from_file(name, spec.controller_type, base, where).items()}
        spec.controller_block(gains)  # the tuning's options with these gains
        path = Path(name)
        label = path.parent.name if path.stem == "gains" and path.parent.name else path.stem
        if any(g.label == label for g in out):
            raise ValueError(f"{where}: a second gain set labelled {label!r}; give each file its own name")
        out.append(GainSet(label, name, gains))
    if len(out) < 3:
        raise ValueError(f"--check-wall-clock: expected at least 3 gain sets to rank, got {len(out)}")
    return out


def heldout_data(spec: TuningSpec, duration: float | None) -> list[tuple[dict[str, Any], Path]]:
    """Every held-out run as a scenario mapping (the tuning's conditions in it), scored from objective.after."""
    if duration is not None and not (math.isfinite(duration) and duration > spec.objective.after):
        raise ValueError(
            f"--check-duration: expected a run length (s) longer than objective.after = {spec.objective.after:g} s,"
            f" got {duration}"
        )
    out = []
    for i in range(spec.heldout.total):
        data = yaml.safe_load(spec.heldout.scenario_yaml(i))  # as `iqv-campaign expand` writes the run
        if duration is not None:
            data["duration"] = float(duration)
        data["metrics"] = {**(data.get("metrics") or {}), "after": spec.objective.after}
        out.append((data, spec.heldout.base_of(i)[1]))
    return out


def ideal_loop(data: Mapping[str, Any]) -> dict[str, Any]:
    """The run without the boat's imperfections: the true state at once, no thrusters, the box-clipped plant."""
    out = {k: copy.deepcopy(v) for k, v in data.items() if k not in IMPERFECTIONS}
    out["plant_saturation"] = True
    return out


def late_loop(data: Mapping[str, Any]) -> dict[str, Any]:
    """The boat's loop with every deadline missed: one more control period of latency (a held command
    answers the measurement a period older), the bound of what a loaded machine adds."""
    out = copy.deepcopy(dict(data))
    period = float(out.get("control_period") or out["dt"])
    sensors = out.get("sensors") or {}
    out["sensors"] = {**sensors, "latency": float(sensors.get("latency", 0.0)) + period}
    return out


def run_set(name: str, runs: Sequence[tuple[Mapping[str, Any], Path]]) -> RunSet:
    return RunSet(
        name,
        tuple(
            scenario_from_dict(copy.deepcopy(dict(d)), b, where=f"{name} run {i}", owned=True)
            for i, (d, b) in enumerate(runs)
        ),
    )


def water_indices(total: int, n: int) -> list[int]:
    """n run indices spread evenly over 0 .. total - 1 (every noise seed of a grid, when n divides it)."""
    if not 1 <= n <= total:
        raise ValueError(f"--check-runs: expected 1 .. {total} (the held-out runs), got {n}")
    return sorted({(k * total) // n for k in range(n)})


def _experiment_command() -> list[str]:
    exe = shutil.which("iqv-experiment")
    return [exe] if exe else [sys.executable, "-m", "iqv_metrics.nodeset.cli"]


def _number(value: Any) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def water_run(
    spec: TuningSpec,
    gains: GainSet,
    index: int,
    data: Mapping[str, Any],
    base_dir: Path,
    run_dir: Path,
    lockstep: bool = False,
) -> WaterRun:
    """Run ``data`` with the gain set through iqv-experiment in real time (``lockstep``: the control run,
    each step waiting for its command), then score its recording."""
    from iqv_metrics.evaluation.evaluate_cli import EvaluationError, evaluate_recording

    run_dir.mkdir(parents=True, exist_ok=True)
    doc = {**copy.deepcopy(dict(data)), "controller": spec.controller_block(gains.gains)}
    scenario_file = run_dir / "scenario.yaml"
    scenario_file.write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
    scenario = scenario_from_dict(copy.deepcopy(doc), base_dir, where=str(scenario_file))
    pacing = ["--pacing", "lockstep"] if lockstep else ["--pacing", "realtime", "--real-time-deadline", "hold"]
    cmd = [*_experiment_command(), str(scenario_file), *pacing, "--domain-id", "auto", "--out", str(run_dir)]
    cmd.append("--overwrite")
    load_before = os.getloadavg()[0]
    started = time.monotonic()
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=3 * scenario.duration + 240)
    except subprocess.TimeoutExpired:
        return WaterRun(index, None, error="iqv-experiment timed out", load=(load_before, os.getloadavg()[0]))
    wall = time.monotonic() - started
    (run_dir / "experiment.log").write_text(proc.stdout + proc.stderr, encoding="utf-8")
    load = (load_before, os.getloadavg()[0])
    try:
        result = json.loads((run_dir / "result.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return WaterRun(index, None, load=load, wall_s=wall, error=f"no result (exit {proc.returncode})")
    stats = {f"sim_{k}": _number(result["simulator"].get(k)) for k in SIM_STATS if k in result["simulator"]}
    stats |= {f"ctrl_{k}": _number(result["controller"].get(k)) for k in CTRL_STATS if k in result["controller"]}
    if result.get("diverged_at") is not None:  # the simulator saw the state leave the model's range
        return WaterRun(index, spec.objective.diverged_penalty, True, {}, stats, load, wall)
    try:
        ev = evaluate_recording(run_dir / "run.mcap")
    except EvaluationError as exc:
        return WaterRun(index, None, stats=stats, load=load, wall_s=wall, error=f"recording: {exc}")
    engine_like = SimpleNamespace(diverged_at=ev.diverged_at, metrics=ev.metrics, scenario=scenario, series=ev.series)
    cost, metrics = run_cost(engine_like, spec.objective)
    error = None if result.get("completed") else f"incomplete run: {result.get('error')}"
    return WaterRun(index, cost, ev.diverged_at is not None, metrics, stats, load, wall, error)


def _agreement(pred: Sequence[float], water: Sequence[float], where: str) -> RankAgreement | None:
    keep = [(p, w) for p, w in zip(pred, water, strict=True) if math.isfinite(p) and math.isfinite(w)]
    try:
        return rank_agreement([p for p, _ in keep], [w for _, w in keep], where)
    except ValueError:
        return None  # fewer than 3 scored sets, or no ranking: reported as missing


def check_wall_clock(
    spec: TuningSpec,
    gain_names: Sequence[str],
    runs: int = 3,
    duration: float | None = None,
    runs_dir: Path | None = None,
    progress: Callable[[str], None] = lambda line: None,
) -> dict[str, Any]:
    """The measurement (module docstring) as one JSON-ready mapping."""
    sets = load_gain_sets(spec, gain_names)
    held = heldout_data(spec, duration)
    chosen = water_indices(len(held), runs)
    boat, ideal = run_set(spec.heldout.name, held), run_set(spec.heldout.name, [(ideal_loop(d), b) for d, b in held])
    late = run_set(spec.heldout.name, [(late_loop(d), b) for d, b in held])
    runs_dir = runs_dir or Path("out") / "wall_clock" / spec.name
    offline = {}
    for g in sets:
        block = spec.controller_block(g.gains)
        offline[g.label] = tuple(
            evaluate_runs(rs, block, range(len(held)), spec.objective) for rs in (boat, ideal, late)
        )
    # the wall-clock runs interleaved (run i of every gain set, then run i + 1): a load that drifts during the
    # measurement then falls on every gain set alike instead of on whichever ran at the time
    water: dict[str, list[WaterRun]] = {g.label: [] for g in sets}
    for i in chosen:
        for g in sets:
            progress(f"{g.label}: held-out run {i} through the node set on the wall clock ...")
            w = water_run(spec, g, i, held[i][0], held[i][1], runs_dir / f"{g.label}_run{i:03d}")
            progress(
                f"  cost {w.cost if w.cost is None else round(w.cost, 4)}, tools {offline[g.label][0][i].cost:.4f};"
                f" deadline misses {w.stats.get('sim_deadline_misses')}, load {w.load[0]:.1f}"
                + (f"; {w.error}" if w.error else "")
            )
            water[g.label].append(w)
    rows: list[dict[str, Any]] = []
    for g in sets:
        tools, ideal_recs, late_recs = offline[g.label]
        scored = [w.cost for w in water[g.label] if w.cost is not None]
        rows.append(
            {
                "label": g.label,
                "source": g.source,
                "gains": g.gains,
                "tools": spec.objective.aggregate([r.cost for r in tools]),
                "tools_same_runs": spec.objective.aggregate([tools[i].cost for i in chosen]),
                "ideal": spec.objective.aggregate([r.cost for r in ideal_recs]),
                "late": spec.objective.aggregate([r.cost for r in late_recs]),
                "water": spec.objective.aggregate(scored) if scored else math.nan,
                "tools_runs": [r.as_dict() for r in tools],
                "ideal_runs": [r.as_dict() for r in ideal_recs],
                "late_runs": [r.as_dict() for r in late_recs],
                "water_runs": [w.as_dict() for w in water[g.label]],
            }
        )
    # the control: the first gain set's first run in lockstep, which must give the tools' cost (the loop
    # modelled exactly); whatever the wall clock changes beyond it is timing
    progress(f"{sets[0].label}: held-out run {chosen[0]} through the node set in lockstep (the control) ...")
    control = water_run(spec, sets[0], chosen[0], *held[chosen[0]], runs_dir / f"{sets[0].label}_lockstep", True)
    control_tools = rows[0]["tools_runs"][chosen[0]]["cost"]
    water_scores = [r["water"] for r in rows]
    for key in ("tools", "water"):
        for r, k in zip(rows, ranks([x[key] if math.isfinite(x[key]) else math.inf for x in rows]), strict=True):
            r[f"rank_{key}"] = k
    agreements = {
        key: _agreement([r[key] for r in rows], water_scores, f"{key} vs water")
        for key in ("tools", "tools_same_runs", "late", "ideal")
    }
    return {
        "tuning": spec.name,
        "tuning_file": spec.path.name,
        "objective_text": spec.objective.describe(),
        "heldout_runs": len(held),
        "water_indices": chosen,
        "duration": float(held[0][0]["duration"]),
        "after": spec.objective.after,
        "cpu_count": os.cpu_count(),
        "rows": rows,
        "lockstep_control": {"label": sets[0].label, "tools": control_tools, **control.as_dict()},
        "agreement": {k: (a.as_dict() if a else None) for k, a in agreements.items()},
    }
