"""The report of ``iqv-tune --check-wall-clock`` (tuning/wall_clock.py): a table, the rank correlations, a plot."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

AGREEMENT_LABELS = {
    "tools": "the tools (held-out objective, the boat's loop)",
    "tools_same_runs": "the tools on the same runs as the wall clock",
    "late": "the tools with one more control period of latency",
    "ideal": "the ideal loop (no sensor model, no thrusters)",
}


def _num(x: Any, digits: int = 4) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return f"{x:.{digits}g}" if isinstance(x, float) else str(x)


def _mean(values: Sequence[float]) -> float:
    vals = [v for v in values if math.isfinite(v)]
    return sum(vals) / len(vals) if vals else math.nan


def run_statistics(rows: Sequence[Mapping[str, Any]]) -> dict[str, float]:
    """Deadline misses per controller sample, the achieved factor and the load over every wall-clock run."""
    runs = [w for r in rows for w in r["water_runs"]]
    misses = [w["stats"].get("sim_deadline_misses", math.nan) for w in runs]
    samples = [w["stats"].get("ctrl_samples", math.nan) for w in runs]
    frac = [m / s for m, s in zip(misses, samples, strict=True) if math.isfinite(m) and s and math.isfinite(s)]
    loads = [x for w in runs for x in w["load"] if math.isfinite(x)]
    return {
        "runs": float(len(runs)),
        "failed": float(sum(w["cost"] is None for w in runs)),
        "miss_fraction_mean": _mean(frac),
        "miss_fraction_max": max(frac) if frac else math.nan,
        "real_time_factor_min": min((w["stats"].get("sim_real_time_factor", math.nan) for w in runs), default=math.nan),
        "latency_p99_us_max": max((w["stats"].get("ctrl_latency_p99_us", math.nan) for w in runs), default=math.nan),
        "load_mean": _mean(loads),
        "load_max": max(loads) if loads else math.nan,
    }


def _control_lines(control: Mapping[str, Any] | None) -> list[str]:
    """The lockstep control run: the node set waiting for every command gives the tools' cost."""
    if not control:
        return []
    if control["cost"] is None:
        return [f"Lockstep control ({control['label']}, run {control['index']}): failed, {control['error']}.", ""]
    rel = abs(control["cost"] - control["tools"]) / abs(control["tools"])
    return [
        f"Lockstep control: {control['label']}'s run {control['index']} through the same node set in lockstep",
        f"(each step waits for its command) costs {control['cost']:.6g} from its recording, the tools",
        f"{control['tools']:.6g} (relative difference {rel:.1e}): the loop is modelled exactly, and what the",
        "wall clock changes beyond that is timing.",
        "",
    ]


def markdown(result: Mapping[str, Any], command: str) -> str:
    rows = result["rows"]
    st = run_statistics(rows)
    n_water = len(result["water_indices"])
    lines = [
        f"# Wall-clock check of {result['tuning']}: do the tools rank gain sets as the node set does?",
        "",
        f"    {command}",
        "",
        f"Tuning file `{result['tuning_file']}`; objective: {result['objective_text']}. Each gain set scored by",
        f"the tools on the {result['heldout_runs']} held-out runs ({result['duration']:g} s each), and by the",
        f"node set on the wall clock on {n_water} of them (runs {', '.join(map(str, result['water_indices']))}):",
        "`iqv-experiment --pacing realtime --real-time-deadline hold`, recorded to MCAP, scored from the file",
        f"with the same cost (true error against odom_true, from t = {result['after']:g} s on). Lower is better.",
        "",
        "| gain set | tools: held-out objective | tools: same runs | tools: +1 period | ideal loop | wall clock "
        "| rank tools | rank wall clock | RMS after (wall clock, m) | deadline misses per sample |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        ok = [w for w in r["water_runs"] if w["cost"] is not None]
        rms = _mean([w["metrics"].get("RMS_e", math.nan) for w in ok])
        frac = _mean(
            [
                w["stats"].get("sim_deadline_misses", math.nan) / w["stats"]["ctrl_samples"]
                for w in r["water_runs"]
                if w["stats"].get("ctrl_samples")
            ]
        )
        lines.append(
            f"| {r['label']} | {_num(r['tools'])} | {_num(r['tools_same_runs'])} | {_num(r.get('late'))} | "
            f"{_num(r['ideal'])} | "
            f"{_num(r['water'])} | {r['rank_tools']:g} | {r['rank_water']:g} | {_num(rms, 3)} | {_num(frac, 2)} |"
        )
    lines += ["", "Rank correlation with the wall clock (two-sided p-values):", ""]
    lines += ["| predictor | Spearman rho | p | Kendall tau | p | n |", "|---|---:|---:|---:|---:|---:|"]
    for key, label in AGREEMENT_LABELS.items():
        a = result["agreement"].get(key)
        if a is None:
            lines.append(f"| {label} | - | - | - | - | - |")
        else:
            lines.append(
                f"| {label} | {a['rho']:.3f} | {a['rho_p']:.3g} | {a['tau']:.3f} | {a['tau_p']:.3g} | {a['n']} |"
            )
    lines += [
        "",
        f"The wall-clock runs ({st['runs']:.0f}, {st['failed']:.0f} failed): deadline misses (a command later than",
        f"its step, the previous one held) {100 * st['miss_fraction_mean']:.1f} % of the controller's samples on",
        f"average, {100 * st['miss_fraction_max']:.1f} % at most; lowest real-time factor "
        f"{_num(st['real_time_factor_min'], 3)}; the controller's",
        f"p99 latency at most {_num(st['latency_p99_us_max'] / 1000.0, 3)} ms; 1-minute load average "
        f"{_num(st['load_mean'], 3)} on average, {_num(st['load_max'], 3)} at most, on {result['cpu_count']} cores.",
        "",
        *[
            f"- failed: {r['label']} run {w['index']}: {w['error']}"
            for r in rows
            for w in r["water_runs"]
            if w["cost"] is None
        ],
        "",
        *_control_lines(result.get("lockstep_control")),
        "![tools against the wall clock](plots/ranking.png)",
        "",
    ]
    return "\n".join(lines)


def plot(result: Mapping[str, Any], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FormatStrFormatter, NullFormatter

    rows = [r for r in result["rows"] if math.isfinite(r["water"])]
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.8), constrained_layout=True)
    for ax, key in zip(axes, ("tools", "late", "ideal"), strict=True):
        if not rows:  # every wall-clock run failed: the report's table says why
            ax.text(0.5, 0.5, "no wall-clock run scored", ha="center", va="center", transform=ax.transAxes)
            continue
        xs, ys = [r[key] for r in rows], [r["water"] for r in rows]
        for k, (r, x, y) in enumerate(zip(rows, xs, ys, strict=True)):  # one colour and marker per gain set
            ax.scatter([x], [y], color=f"C{k % 10}", marker="osD^vP*X"[k % 8], s=40, zorder=3, label=r["label"])
        lo, hi = min(xs + ys) * 0.8, max(xs + ys) * 1.25
        ax.plot([lo, hi], [lo, hi], color="0.7", lw=1, ls="--", zorder=1)
        ax.set_xscale("log")
        ax.set_yscale("log")
        for axis in (ax.xaxis, ax.yaxis):  # plain numbers on the decades, none on the minor ticks
            axis.set_major_formatter(FormatStrFormatter("%g"))
            axis.set_minor_formatter(NullFormatter())
        a = result["agreement"].get(key)
        stat = f"rho {a['rho']:.2f} (p {a['rho_p']:.2g}), tau {a['tau']:.2f} (p {a['tau_p']:.2g})" if a else "n/a"
        ax.set_title(f"{AGREEMENT_LABELS[key]}\n{stat}", fontsize=9)
        ax.set_xlabel("predicted objective (offline)")
        ax.set_ylabel("objective on the wall clock (node set, MCAP)")
        ax.grid(True, which="both", alpha=0.3)
    if rows:
        axes[0].legend(fontsize=7, loc="lower right")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write(result: Mapping[str, Any], out: Path, command: str) -> Path:
    """DIR/wall_clock.json, DIR/plots/ranking.png and DIR/report.md; returns the report's path."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "wall_clock.json").write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    plot(result, out / "plots" / "ranking.png")
    report = out / "report.md"
    report.write_text(markdown(result, command), encoding="utf-8")
    return report
