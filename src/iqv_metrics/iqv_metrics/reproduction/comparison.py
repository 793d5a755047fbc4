"""Table 4 (the CL controller) and an IQV vs CL comparison on common scenarios.

Table 4 uses the settings that reproduce it (docs/cl_controller.md): exact
model, linear damping, velocity through the water, at rest in the water.
The comparison puts both controllers on the same plant (the paper's full
damping model, W = 0.2 for both), each given the velocity its design assumes
(IQV: over ground from odometry; CL: through the water), under four conditions.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

from iqv_metrics.evaluation.metrics import METRIC_LABELS
from iqv_metrics.offline.engine import RunResult, run
from iqv_metrics.reproduction.paper_tables import CL_TABLE_4
from iqv_metrics.scenario import load_scenario

TABLE_4_SCENARIOS = ("cl_sirene_linear_current", "cl_kambara_linear_current", "cl_kambara_cycloid_current")
TABLE_4_KEYS = ("MIA_xE", "MIA_yE", "MIA_psie", "MIAC_tu", "MIAC_tr", "RMS_e", "Km")
#: Table 4 prints MIAC in normalised units (tau_u/m11, tau_r/N3).
NORMALISED = {"MIAC_tu": "MIAC_tu_norm", "MIAC_tr": "MIAC_tr_norm"}

CONDITIONS: dict[str, list[str]] = {
    "current V = (0.1, -0.1) m/s": ["current={V_x: 0.1, V_y: -0.1}", "disturbance={type: none}"],
    "f_E (64), no current": [
        "current={V_x: 0.0, V_y: 0.0}",
        "disturbance={type: constant, f_u: 12.0, f_v: -1.5, f_r: 2.0}",
    ],
    "current + f_E (64)": [
        "current={V_x: 0.1, V_y: -0.1}",
        "disturbance={type: constant, f_u: 12.0, f_v: -1.5, f_r: 2.0}",
    ],
    "current + thrust limits": [
        "current={V_x: 0.1, V_y: -0.1}",
        "disturbance={type: none}",
        "plant_saturation=true",
        "controller.anti_windup=true",
    ],
}
COMPARISON_KEYS = ("MIA_xE", "MIA_yE", "MIA_psie", "RMS_e", "MIAC_tu", "MIAC_tr", "Km")


@dataclass
class Comparison:
    table4: dict[str, RunResult]
    runs: dict[tuple[str, str, str], RunResult]  # (case, condition, controller)


def comparison_cases() -> list[tuple[str, str, str]]:
    """(case label, IQV scenario, CL scenario) for each vehicle and trajectory."""
    return [
        (f"{v}_{tr}", f"{v}_{tr}_const.yaml", f"cl_{v}_{tr}_current.yaml")
        for v in ("sirene", "kambara")
        for tr in ("linear", "cycloid")
    ]


def run_comparison(progress: bool = True) -> Comparison:
    table4 = {}
    for name in TABLE_4_SCENARIOS:
        if progress:
            print(f"  running {name} (Table 4)", file=sys.stderr)
        table4[name] = run(load_scenario(f"{name}.yaml"))
    runs = {}
    common = ["coupling=continuous", "controller.W=0.2", "vessel.damping_model=full", "start_velocity=[0.0, 0.0, 0.0]"]
    for case, iqv_file, cl_file in comparison_cases():
        for cond, sets in CONDITIONS.items():
            for ctrl, file in (("IQV", iqv_file), ("CL", cl_file)):
                if progress:
                    print(f"  running {case} / {cond} / {ctrl}", file=sys.stderr)
                runs[(case, cond, ctrl)] = run(load_scenario(file, common + sets))
    return Comparison(table4, runs)


def _fmt(x: float) -> str:
    return f"{x:.4g}"


def table4_markdown(c: Comparison) -> str:
    head = "| index | " + " | ".join(f"{n.removeprefix('cl_')}: paper / ours / ratio" for n in TABLE_4_SCENARIOS) + " |"
    lines = [head, "|---|" + "---|" * len(TABLE_4_SCENARIOS)]
    for key in TABLE_4_KEYS:
        group, label, unit = METRIC_LABELS[key]
        if key in NORMALISED:
            unit = METRIC_LABELS[NORMALISED[key]][2] + "; N or N m beside"
        cells = []
        for name in TABLE_4_SCENARIOS:
            res = c.table4[name]
            paper = CL_TABLE_4[name.removeprefix("cl_")][key]
            if not res.ok:
                cells.append(f"{_fmt(paper)} / diverged at {res.diverged_at:.1f} s / -")
                continue
            ours = res.metrics[NORMALISED.get(key, key)]
            cell = f"{_fmt(paper)} / {_fmt(ours)} / {ours / paper:.2f}"
            if key in NORMALISED:
                cell += f" ({_fmt(res.metrics[key])})"
            cells.append(cell)
        lines.append(f"| {group} {label.replace('|', chr(92) + '|')} ({unit}) | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def comparison_markdown(c: Comparison) -> str:
    keys = COMPARISON_KEYS
    head = (
        "| case | condition | controller | "
        + " | ".join(
            f"{METRIC_LABELS[k][0]} {METRIC_LABELS[k][1].replace('|', chr(92) + '|')} ({METRIC_LABELS[k][2]})"
            for k in keys
        )
        + " |"
    )
    lines = [head, "|---|---|---|" + "---|" * len(keys)]
    for (case, cond, ctrl), res in c.runs.items():
        if not res.ok:
            lines.append(
                f"| {case} | {cond} | {ctrl} | diverged at t = {res.diverged_at:.1f} s |" + " |" * (len(keys) - 1)
            )
            continue
        lines.append(f"| {case} | {cond} | {ctrl} | " + " | ".join(_fmt(res.metrics[k]) for k in keys) + " |")
    return "\n".join(lines)


def winners(c: Comparison) -> dict[str, int]:
    """How many (case, condition) pairs each controller wins on RMS (the lower), diverged runs losing."""
    score = {"IQV": 0, "CL": 0, "tie": 0}
    cases = {(case, cond) for case, cond, _ in c.runs}
    for case, cond in sorted(cases):
        a, b = c.runs[(case, cond, "IQV")], c.runs[(case, cond, "CL")]
        ra = a.metrics["RMS_e"] if a.ok else float("inf")
        rb = b.metrics["RMS_e"] if b.ok else float("inf")
        score["IQV" if ra < rb else "CL" if rb < ra else "tie"] += 1
    return score


def plot_comparison(c: Comparison, out_dir: str, conditions: tuple[str, ...] | None = None) -> list[str]:
    """Overlaid IQV/CL figure sets, one folder per (case, condition); returns the folders."""
    from iqv_metrics.evaluation.energy import energy_split
    from iqv_metrics.evaluation.plots import PlotRun, plot_runs

    written = []
    wanted = conditions or tuple(CONDITIONS)
    for case, _, _ in comparison_cases():
        for cond in wanted:
            runs = []
            for ctrl in ("IQV", "CL"):
                res = c.runs.get((case, cond, ctrl))
                if res is None or not res.ok:
                    continue
                sc = res.scenario
                runs.append(
                    PlotRun(ctrl, res.series, sc.vessel.limits, energy_split(res.series, sc.vessel, sc.current))
                )
            if not runs:
                continue
            slug = (
                cond.split(" V =")[0]
                .replace(" + ", "_")
                .replace(" ", "_")
                .replace(",", "")
                .replace("(", "")
                .replace(")", "")
            )
            folder = f"{out_dir}/{case}_{slug}"
            plot_runs(runs, folder, title=f"{case}: {cond}")
            written.append(folder)
    return written
