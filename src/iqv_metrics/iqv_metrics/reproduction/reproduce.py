"""iqv-reproduce: the paper's Tables 2, 3 and 4, paper / ours / ratio, IQV vs CL, and docs/reproduction.md.

    iqv-reproduce [--out docs/reproduction.md] [--no-write] [--plots DIR]

Runs the 8 paper scenarios in the continuous coupling (the paper's Simulink
semantics) with (17)-(18) in the body frame (the default) and with the heading
read in degrees (controller.error_rotation: heading_degrees), scores each
vessel's cells by the mean |ln(ours/paper)|, adds the SIRENE yaw-loop what-ifs
of docs/interpretation.md (addendum); then the sampled coupling (the node
set's), the real thrust limits applied by the plant without and with the
controller's anti-windup, Table 4 (the CL controller) and IQV vs CL.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from iqv_metrics.evaluation.metrics import METRIC_KEYS, METRIC_LABELS
from iqv_metrics.offline.engine import RunResult, run
from iqv_metrics.reproduction.comparison import (
    Comparison,
    comparison_markdown,
    plot_comparison,
    run_comparison,
    table4_markdown,
    winners,
)
from iqv_metrics.reproduction.paper_tables import IQV_TABLES
from iqv_metrics.reproduction.stability import Stability, run_stability, stability_markdown
from iqv_metrics.scenario import load_scenario

VEHICLES = ("sirene", "kambara")
COLUMNS = ("linear_const", "linear_var", "cycloid_const", "cycloid_var")
COLUMN_TITLES = {
    "linear_const": "linear, C. dist.",
    "linear_var": "linear, V. dist.",
    "cycloid_const": "cycloid, C. dist.",
    "cycloid_var": "cycloid, V. dist.",
}
#: A cell is called reproduced when ours/paper lies within this band.
RATIO_BAND = (0.8, 1.25)
VEHICLE_NAMES = {"sirene": "SIRENE", "kambara": "Kambara"}

#: The paper-compatibility reading of (17)-(18): the heading in degrees (docs/interpretation.md, addendum).
DEGREES = ["controller.error_rotation=heading_degrees"]
#: The paper-compatibility reading of the indices: the plain sample mean (docs/interpretation.md, addendum
#: of 2026-12-20), on top of the degrees reading.
SAMPLE_MEAN = ["metrics.mean=sample"]
#: SIRENE yaw-loop sensitivity on top of the degrees reading: what-ifs, never the default.
WHAT_IFS: dict[str, list[str]] = {
    "Gamma_2 by (55), Gamma_1 = 0.1": DEGREES + ["controller.gains.gamma_mode=bounds_yaw"],
    "beta_2 = 0.5": DEGREES + ["controller.gains.beta_2=0.5"],
}
WHAT_IF_VEHICLE = "sirene"
#: Cells the score leaves out: (scenario, index) -> why.
SCORE_LEFT_OUT = {
    ("sirene_linear_var", "MIA_ue"): "it breaks the pattern of the other seven columns (5.39, 1.35, 1.36, ...); "
    "probably a typo",
}
#: The independent implementation's scores in docs/interpretation.md (addendum): SIRENE, Kambara, both.
ADDENDUM_SCORES = {
    "body": (0.389, 0.126, 0.256),
    "degrees": (0.351, 0.113, 0.231),
    "degrees + sample mean": (0.341, 0.113, 0.226),
    "Gamma_2 by (55), Gamma_1 = 0.1": (0.210, 0.113, 0.161),
    "beta_2 = 0.5": (0.200, 0.113, 0.156),
}


@dataclass
class Runs:
    continuous: dict[str, RunResult]  # body frame (the default), the paper's coupling
    sampled: dict[str, RunResult]
    saturated: dict[str, RunResult]
    anti_windup: dict[str, RunResult]
    degrees: dict[str, RunResult] = field(default_factory=dict)  # continuous, heading in degrees
    what_if: dict[str, dict[str, RunResult]] = field(default_factory=dict)  # WHAT_IFS label -> SIRENE runs
    sample: dict[str, RunResult] = field(default_factory=dict)  # degrees reading + metrics.mean: sample
    stability: Stability | None = None  # the linearised loops (reproduction.stability)


def run_all(progress: bool = True) -> Runs:
    runs = Runs({}, {}, {}, {})
    variants = {
        "continuous": ["coupling=continuous"],
        "degrees": ["coupling=continuous"] + DEGREES,
        "sample": ["coupling=continuous"] + DEGREES + SAMPLE_MEAN,
        "sampled": ["coupling=sampled"],
        "saturated": ["coupling=continuous", "plant_saturation=true"],
        "anti_windup": ["coupling=continuous", "plant_saturation=true", "controller.anti_windup=true"],
    }
    for vehicle in VEHICLES:
        for col in COLUMNS:
            name = f"{vehicle}_{col}"
            for attr, sets in variants.items():
                if progress:
                    print(f"  running {name} ({attr})", file=sys.stderr)
                getattr(runs, attr)[name] = run(load_scenario(f"{name}.yaml", sets))
    for label, sets in WHAT_IFS.items():
        runs.what_if[label] = {}
        for col in COLUMNS:
            name = f"{WHAT_IF_VEHICLE}_{col}"
            if progress:
                print(f"  running {name} (what-if: degrees + {label})", file=sys.stderr)
            runs.what_if[label][name] = run(load_scenario(f"{name}.yaml", ["coupling=continuous"] + sets))
    runs.stability = run_stability(WHAT_IFS, progress)
    return runs


def score_cells(vehicle: str, runs: dict[str, RunResult]) -> list[float] | None:
    """|ln(ours/paper)| of each Table 2/3 cell of a vessel, SCORE_LEFT_OUT excluded; None if a run diverged."""
    cells = []
    for col in COLUMNS:
        name = f"{vehicle}_{col}"
        res = runs[name]
        if not res.ok:
            return None
        for key in METRIC_KEYS:
            if (name, key) not in SCORE_LEFT_OUT:
                cells.append(abs(math.log(res.metrics[key] / IQV_TABLES[name][key])))
    return cells


def score(vehicles: tuple[str, ...], runs: dict[str, RunResult]) -> float | None:
    """The mean |ln(ours/paper)| over the cells of the given vessels (pooled), None if a run diverged."""
    cells: list[float] = []
    for vehicle in vehicles:
        found = score_cells(vehicle, runs)
        if found is None:
            return None
        cells += found
    return sum(cells) / len(cells)


def _score_text(x: float | None) -> str:
    return "diverged" if x is None else f"{x:.3f}"


def left_out_text(vehicle: str) -> str:
    out = [
        f"{COLUMN_TITLES[name.removeprefix(vehicle + '_')]} {METRIC_LABELS[key][0]} {METRIC_LABELS[key][1]} = "
        f"{IQV_TABLES[name][key]:g} ({why})"
        for (name, key), why in SCORE_LEFT_OUT.items()
        if name.startswith(vehicle + "_")
    ]
    return "; ".join(out) if out else "none"


def score_line(vehicle: str, runs: Runs) -> str:
    n = len(COLUMNS) * len(METRIC_KEYS) - sum(1 for name, _ in SCORE_LEFT_OUT if name.startswith(vehicle + "_"))
    return (
        f"Score (mean |ln(ours/paper)| over {n} cells; left out: {left_out_text(vehicle)}): "
        f"body frame **{_score_text(score((vehicle,), runs.continuous))}**, "
        f"degrees reading **{_score_text(score((vehicle,), runs.degrees))}**, "
        f"degrees + sample mean **{_score_text(score((vehicle,), runs.sample))}**."
    )


def _md(text: str) -> str:
    """Escape table-breaking pipes (the label ||e||)."""
    return text.replace("|", "\\|")


def _fmt(x: float | None) -> str:
    if x is None:
        return "-"
    return f"{x:.4g}" if abs(x) < 1e4 else f"{x:.4e}"


def _ratio_cell(ours: float, paper: float) -> str:
    ratio = ours / paper
    mark = "" if RATIO_BAND[0] <= ratio <= RATIO_BAND[1] else " *"
    return f"{ratio:.2f}{mark}"


def _ours_cell(res: RunResult, key: str, paper: float) -> str:
    if not res.ok:
        return f"diverged at {res.diverged_at:.1f} s"
    ours = res.metrics[key]
    return f"{_fmt(ours)} ({_ratio_cell(ours, paper)})"


def _rows_against_paper(vehicle: str, ours: Callable[[str, str, float], str]) -> list[str]:
    """One row per index of Tables 2/3; per column the paper's value (marked when not scored), then
    ``ours(run name, index, paper's value)``."""
    lines = []
    for key in METRIC_KEYS:
        group, label, unit = METRIC_LABELS[key]
        cells = []
        for col in COLUMNS:
            name = f"{vehicle}_{col}"
            paper = IQV_TABLES[name][key]
            mark = " (not scored)" if (name, key) in SCORE_LEFT_OUT else ""
            cells.append(f"{_fmt(paper)}{mark} / {ours(name, key, paper)}")
        lines.append(f"| {group} {_md(label)} ({unit}) | " + " | ".join(cells) + " |")
    return lines


def table_markdown(vehicle: str, runs: Runs) -> str:
    """Table 2 or 3: paper / ours: body frame (ratio) / degrees reading (ratio) / degrees + sample mean (ratio)."""
    head = (
        "| index | "
        + " | ".join(f"{COLUMN_TITLES[c]}: paper / body (ratio) / degrees (ratio) / sample (ratio)" for c in COLUMNS)
        + " |"
    )
    sep = "|---|" + "---|" * len(COLUMNS)

    def ours(name: str, key: str, paper: float) -> str:
        return " / ".join(_ours_cell(r[name], key, paper) for r in (runs.continuous, runs.degrees, runs.sample))

    return "\n".join([head, sep, *_rows_against_paper(vehicle, ours)])


def what_if_markdown(runs: Runs) -> str:
    """SIRENE with the degrees reading and each WHAT_IFS setting: ours (ratio), per column."""
    vehicle = WHAT_IF_VEHICLE
    labels = list(WHAT_IFS)
    head = "| index | " + " | ".join(f"{COLUMN_TITLES[c]}: paper / " + " / ".join(labels) for c in COLUMNS) + " |"

    def ours(name: str, key: str, paper: float) -> str:
        return " / ".join(_ours_cell(runs.what_if[w][name], key, paper) for w in labels)

    return "\n".join([head, "|---|" + "---|" * len(COLUMNS), *_rows_against_paper(vehicle, ours)])


def consistency_markdown(runs: Runs) -> str:
    """MIA(x_e)/MIA(x_E) - 1 and MIA(y_e)/MIA(y_E) - 1: paper / body frame / degrees reading, per scenario."""
    lines = [
        "| scenario | " + " | ".join(f"MIA({c}_e)/MIA({c}_E) - 1: paper / body / degrees" for c in ("x", "y")) + " |",
        "|---|---|---|",
    ]

    def rel(m: dict[str, float], a: str, b: str) -> str:
        return f"{m[a] / m[b] - 1.0:+.1%}"

    for vehicle in VEHICLES:
        for col in COLUMNS:
            name = f"{vehicle}_{col}"
            paper, body, deg = IQV_TABLES[name], runs.continuous[name], runs.degrees[name]
            if not (body.ok and deg.ok):
                lines.append(f"| {name} | a run diverged | - |")
                continue
            cells = [
                " / ".join(rel(m, f"MIA_{c}e", f"MIA_{c}E") for m in (paper, body.metrics, deg.metrics))
                for c in ("x", "y")
            ]
            lines.append(f"| {name} | {cells[0]} | {cells[1]} |")
    return "\n".join(lines)


def scores_markdown(runs: Runs) -> str:
    """Score per reading and vessel (both = pooled cells), beside the addendum's independent figures."""
    both = tuple(VEHICLES)
    rows = [
        ("body frame (the default)", "body", runs.continuous),
        ("degrees in (17)-(18) (`error_rotation: heading_degrees`)", "degrees", runs.degrees),
        ("degrees + sample mean of the indices (`metrics.mean: sample`)", "degrees + sample mean", runs.sample),
    ]
    for label in WHAT_IFS:
        rows.append(
            (
                f"what-if: degrees + {VEHICLE_NAMES[WHAT_IF_VEHICLE]} {label}",
                label,
                {**runs.degrees, **runs.what_if[label]},
            )
        )
    lines = [
        "| reading | SIRENE | Kambara | both | docs/interpretation.md (SIRENE / Kambara / both) |",
        "|---|---|---|---|---|",
    ]
    for label, key, res in rows:
        ref = " / ".join(f"{x:.3f}" for x in ADDENDUM_SCORES[key])
        lines.append(
            f"| {label} | {_score_text(score(('sirene',), res))} | {_score_text(score(('kambara',), res))} "
            f"| {_score_text(score(both, res))} | {ref} |"
        )
    return "\n".join(lines)


def limits_markdown(runs: Runs) -> str:
    keys = ("MIA_xE", "MIA_yE", "MIA_psie", "MIAC_tu", "MIAC_tr", "RMS_e")
    head = (
        "| scenario | variant | "
        + " | ".join(f"{METRIC_LABELS[k][0]} {_md(METRIC_LABELS[k][1])}" for k in keys)
        + " | peak command tau_u / tau_r |"
    )
    lines = [head, "|---|---|" + "---|" * (len(keys) + 1)]
    for vehicle in VEHICLES:
        for col in COLUMNS:
            name = f"{vehicle}_{col}"
            for label, res in (
                ("no limits (paper)", runs.continuous[name]),
                ("plant saturation", runs.saturated[name]),
                ("saturation + anti-windup", runs.anti_windup[name]),
            ):
                if not res.ok:
                    lines.append(f"| {name} | {label} | diverged at t = {res.diverged_at:.1f} s |" + " |" * len(keys))
                    continue
                peaks = {e.signal: e.peak for e in res.limits}
                cells = " | ".join(_fmt(res.metrics[k]) for k in keys)
                lines.append(f"| {name} | {label} | {cells} | {_fmt(peaks['tau_u'])} / {_fmt(peaks['tau_r'])} |")
    return "\n".join(lines)


def coupling_markdown(runs: Runs) -> str:
    lines = ["| scenario | largest relative difference sampled vs continuous | index |", "|---|---|---|"]
    for vehicle in VEHICLES:
        for col in COLUMNS:
            name = f"{vehicle}_{col}"
            a, b = runs.sampled[name], runs.continuous[name]
            if not (a.ok and b.ok):
                lines.append(f"| {name} | one coupling diverged | - |")
                continue
            diffs = {k: abs(a.metrics[k] / b.metrics[k] - 1.0) for k in METRIC_KEYS}
            worst = max(diffs, key=diffs.__getitem__)
            lines.append(f"| {name} | {diffs[worst]:.1%} | {METRIC_LABELS[worst][0]} {_md(METRIC_LABELS[worst][1])} |")
    return "\n".join(lines)


def outliers(runs: dict[str, RunResult]) -> list[str]:
    found = []
    for name, res in runs.items():
        if not res.ok:
            found.append(f"{name}: diverged at t = {res.diverged_at:.1f} s")
            continue
        for key in METRIC_KEYS:
            ratio = res.metrics[key] / IQV_TABLES[name][key]
            if not RATIO_BAND[0] <= ratio <= RATIO_BAND[1]:
                group, label, _ = METRIC_LABELS[key]
                found.append(f"{name} {group} {label}: ours/paper = {ratio:.2f}")
    return found


SCORE_INTRO = """\
Score = the mean |ln(ours/paper)| over a vessel's cells of Tables 2-3 (11 indices x 4
columns, continuous coupling): 0 is a perfect match, 0.1 a typical factor of about 1.1 either
way. Both = the mean over the cells of the two vessels pooled. Left out: SIRENE linear, V. dist.
MIA(u_e) = 9.4245, probably a typo (below), so SIRENE scores 43 cells and Kambara 44. The last
column holds the independent implementation's figures quoted in docs/interpretation.md (addendum).
The what-if rows change SIRENE only; their Kambara cells are the degrees reading's.
"""


def sample_moves(runs: Runs, threshold: float = 0.01) -> str:
    """The cells the sample mean moves by more than ``threshold`` (relative) against the trapezoid."""
    moved = []
    for name, res in runs.degrees.items():
        other = runs.sample.get(name)
        if not (res.ok and other is not None and other.ok):
            continue
        for key in METRIC_KEYS:
            a, b = res.metrics[key], other.metrics[key]
            if abs(b / a - 1.0) > threshold:
                group, label, _ = METRIC_LABELS[key]
                moved.append(
                    f"{name} {group} {label} {_fmt(a)} -> {_fmt(b)} ({b / IQV_TABLES[name][key]:.2f}x the paper's)"
                )
    return ("only " + ", ".join(moved)) if moved else "no cell by more than 1 %"


def score_notes(runs: Runs) -> str:
    """The notes under the score table (the what-if figure computed, not copied)."""
    gamma_55_runs = {**runs.degrees, **runs.what_if["Gamma_2 by (55), Gamma_1 = 0.1"]}
    gamma_55 = _score_text(score(("sirene",), gamma_55_runs))
    return f"""\
- The degrees reading evaluates (17)-(18) with theta = psi pi/180 where the model has radians
  (psi wrapped to (-pi, pi] first), feeding both the kinematic laws (24)-(25) and the metrics,
  with the derivatives of that rotation (theta' = r pi/180) in zeta_1d', zeta_3d'. It is a
  likely defect of the paper's model, not a better controller: the body frame stays the default
  and the physically correct reading. It only holds up while psi stays small (the paper's
  paths keep |psi| < 0.5 rad): theta is then tiny, x_e ~ x_E and y_e ~ y_E, which (24)-(25)
  tolerate there; on a circle the laws act on the wrong components, and the Kambara closed
  loop on a 5 m circle diverges within 3 s with it (tests/unit/test_controller.py).
- Both readings give the addendum's scores to the 3 decimals shown.
- The sample mean (`metrics.mean: sample`, MATLAB's mean as in the paper's K_m = mean(KE))
  weights the first and the last sample fully where the trapezoid halves them. It moves
  {sample_moves(runs)}; every other cell by under 1 %.
- The what-if "Gamma_2 by (55)" gives {gamma_55} for SIRENE here against the addendum's 0.210.
  The bounds in (55) are not printed: this project's `bounds` modes take the parameter errors
  as W/(1-W) x the nominal parameters, i.e. W x the true ones, the exact errors of the (1 - W)
  model. With W x the nominal parameters (bounds 20 % smaller) the SIRENE score is 0.210, the
  addendum's figure (tests/unit/test_cli.py checks this). The beta_2 = 0.5 row agrees with the addendum.
"""


CONSISTENCY_INTRO = """\
The paper's MIA(x_e) differs from its MIA(x_E) by 0.0-0.3 % and MIA(y_e) from MIA(y_E) by
0.2-0.9 % in every column, even on the linear path where psi ~ 0.46 rad and the body-frame
rotation (17) must mix x_E and y_E. The body frame gives several per cent to tens of per cent;
the degrees reading gives the paper's sizes, mostly with the paper's sign.
"""

WHAT_IF_INTRO = """\
SIRENE's cross-track and yaw cells (y_E, psi_e, y_e, r_e) come out about 2x the paper's with
either reading. Each sliding loop N S' = f_tilde - Gamma tanh(gamma S), f_hat' = S/beta is a
lightly damped oscillator, and those cells come down only with more damping of the yaw loop,
settings the paper does not print. Both columns use the degrees reading and change SIRENE only:
Gamma_2 by (55) with Gamma_1 = 0.1 constant (`controller.gains.gamma_mode: bounds_yaw`,
delta_2 = 0.1 N m), and beta_2 = 0.5 instead of the 0.1 of (69). What-ifs, not defaults.
Each cell: paper / ours (ratio) per what-if.
"""

NOTES = """\
## Interpretation choices (docs/interpretation.md)

- True parameters: Table 1 plus m23 = -700 kg m (SIRENE) / -35 kg m (Kambara),
  Y_r = N_v = 10 and the six cross-drag coefficients = 10; damping multiplies
  absolute velocities.
- The controller's nominal model is (1 - W) times every inertia and damping
  parameter, W = 0.2, so Y23_hat equals the true Y23 and the IQV decoupling is exact.
- psi_d = atan2(y_d', x_d'); r_d and its derivative analytic (third derivative of
  the trajectory); zeta_1d_dot, zeta_3d_dot analytic from (19)-(21).
- x_e, y_e by (17)-(18) rotated by psi (the body frame, `body`); the heading read in
  degrees (`degrees`, `controller.error_rotation: heading_degrees`) is reported beside it.
- sgn(S) replaced by tanh(10 S); Gamma_1 = Gamma_2 = 0.1 constant as in (69)/(70);
  adaptive laws f_hat' = S/beta.
- **Departure from the text:** the integral states start at
  int(zeta_e)(0) = -zeta_e(0)/lambda so that S(0) = 0. With the literal
  int(0) = 0, S1(0) = -k_x x_e(0) (-100 SIRENE, -125 Kambara), the adaptive
  estimates wind up to ~1e4 N and every Kambara run diverges.
- Thrust and velocity limits are reported, not applied, in the reproduction
  (the paper's figures show forces far beyond them at t = 0). The last table
  applies them in the plant, without and with the controller's anti-windup.
- Continuous coupling: plant and controller states integrated together by
  Bogacki-Shampine RK3 (ode3), dt = 0.03 s, the controller evaluated at every
  stage. Sampled coupling: a digital controller that updates its states by one
  Euler step and then acts, tau held over each RK3 step.
- Metrics: samples k = 0..n, n = round(T/dt), trapezoidal means, u_e = u - zeta_1d,
  r_e = r - zeta_3d, RMS with the squares, K_m with the true M.

## What does not reproduce, and what is known about it

- Kambara reproduces within ~25% on positions and within 1% on MIAC and K_m,
  except MIA(r_e) on the linear path (about 0.35x the paper's).
- SIRENE: MIA(x_E) on the linear path, RMS, MIAC tau_u and K_m are within ~25%;
  the cross-track and yaw indices (y_E, psi_e, y_e, r_e) come out about 2x the
  paper's, and MIA(x_E) on the cycloid about 0.4x. No reading tried explains
  this. One structural reason: with Gamma = 0.1 each sliding loop
  N S' = f_tilde - Gamma tanh(gamma S), f_hat' = S/beta is an almost undamped
  oscillator (periods ~84 s and ~75 s for SIRENE), so long-run averages are
  sensitive to details the paper does not give.
- The paper's SIRENE linear / variable MIA(u_e) = 9.4245 breaks the pattern of
  the other seven columns (5.39, 1.35, 1.36 ...) and is probably a typo.
- The paper has MIA(x_E) = MIA(x_e) to within 1% in every column, even where
  psi reaches ~0.46 rad and (17) must mix x_E and y_E; the body frame cannot give
  that, the heading read in degrees in (17)-(18) does (above). With it, still off:
  SIRENE cycloid MIA(x_E), x_e, u_e (about 0.6x), SIRENE linear MIAC tau_u (about
  0.8x), SIRENE's cross-track and yaw cells (1.3x to 2.3x), Kambara linear MIA(r_e)
  (0.35x).
- Applying the real thrust limits in the plant without anti-windup lets the
  integral and adaptive states wind up while the command saturates; on the
  Kambara cycloid that ruins tracking or diverges (table above). The
  controller-side anti-windup (conditional integration) keeps every run bounded.
- These numbers are not tuned towards the paper: an independent implementation
  of the same reading gives the same values to 1e-6 (tests/unit/test_engine.py).
"""


COMPARISON_NOTES = """\
Table 4's settings (docs/cl_controller.md): exact model (W = 0), linear damping
only, velocity measured through the water (the design of ref. [42]), vessel at
rest in the water at t = 0, V = (0.1, -0.1) m/s, continuous coupling. MIAC is
in the normalised units tau_u/m11 (m/s^2) and tau_r/N3 (rad/s^2) the paper's
values imply; the value in N or N m is in brackets.

- Kambara reproduces within ~3% on MIA x, y, psi, MIAC tau_u and RMS.
- SIRENE does not reproduce as well (MIA psi 0.85x, RMS 0.82x), and the paper
  says CL failed on the SIRENE cycloid while it tracks here
  (`config/scenarios/cl_sirene_cycloid_current.yaml`). These remain open.
- MIAC tau_r comes out 0.4x to 0.6x the paper's in every column; the paper's
  normalisation of the torque is not known.
"""

COMPARISON_INTRO = """\
Both controllers on the same plant (the paper's full damping model), the same
nominal-model error W = 0.2, start at rest, continuous coupling; each is given
the velocity its design assumes (IQV: over ground, from odometry; CL: through
the water). "Thrust limits" applies the vessel's limits in the plant, with
anti-windup on for both controllers.
"""


def comparison_summary(c: Comparison) -> str:
    score = winners(c)
    n = sum(score.values())
    text = f"Lower RMS position error: CL in {score['CL']} of {n} (case, condition) pairs, IQV in {score['IQV']}."
    if score["CL"] > score["IQV"]:
        text += (
            " The paper's claim that IQV tracks better than CL compares IQV under body-frame"
            " disturbances (Tables 2-3) with CL under a current (Table 4); on identical conditions,"
            " as here, it does not hold for the position errors."
        )
    psi = [r.metrics["MIA_psie"] for (_, cond, _), r in c.runs.items() if r.ok and cond.startswith("current")]
    if psi:
        text += (
            f" With a current, MIA(psi_e) is {min(psi):.2g} to {max(psi):.2g} rad for both controllers:"
            " psi_d is the path tangent, and a vessel crabbing against a cross current cannot point"
            " along the path and stay on it."
        )
    return text


def report_markdown(runs: Runs, comparison: Comparison | None = None) -> str:
    parts = [
        "# Reproduction of the paper's Tables 2, 3 and 4",
        "",
        "Generated by `iqv-reproduce` (`tools/ros-env iqv-reproduce`); do not edit by hand.",
        "Ours = the continuous coupling (the paper's Simulink semantics), with (17)-(18) in the body",
        "frame (`body`, the default) and with the heading read in degrees (`degrees`,",
        "`controller.error_rotation: heading_degrees`, a paper-compatibility option), and with the degrees",
        "reading and every index as the plain sample mean over the logged samples (`sample`,",
        "`metrics.mean: sample`, as the paper's K_m = mean(KE) suggests; the default is the trapezoid).",
        "Ratio = ours / paper;",
        f"`*` marks a ratio outside [{RATIO_BAND[0]}, {RATIO_BAND[1]}].",
        "",
        "## Table 2: SIRENE",
        "",
        table_markdown("sirene", runs),
        "",
        score_line("sirene", runs),
        "",
        "## Table 3: Kambara",
        "",
        table_markdown("kambara", runs),
        "",
        score_line("kambara", runs),
        "",
        "## Scores",
        "",
        SCORE_INTRO,
        scores_markdown(runs),
        "",
        score_notes(runs),
        "## x_e against x_E: why the degrees reading",
        "",
        CONSISTENCY_INTRO,
        consistency_markdown(runs),
        "",
        "## What-if: the SIRENE yaw loop (not the default)",
        "",
        WHAT_IF_INTRO,
        what_if_markdown(runs),
        "",
        "## Why SIRENE's cross-track and yaw cells: the linearised loop",
        "",
        stability_markdown(runs.stability) if runs.stability is not None else "(not computed)",
        "## Sampled coupling (the ROS node set) against the continuous one",
        "",
        coupling_markdown(runs),
        "",
        "## With the real thrust limits",
        "",
        "SIRENE |tau_u| <= 500 N, |tau_r| <= 500 N m; Kambara 140 N / 8 N m, applied by the plant",
        "(`plant_saturation: true`); anti-windup = the controller knows the limits and freezes",
        "int(zeta_e) and f_hat while a command saturates (`controller.anti_windup: true`).",
        "",
        limits_markdown(runs),
        "",
        "## Cells outside the band (body frame)",
        "",
        *[f"- {line}" for line in outliers(runs.continuous)],
        "",
        NOTES,
    ]
    if comparison is not None:
        parts += [
            "## Table 4: the CL comparison controller",
            "",
            table4_markdown(comparison),
            "",
            COMPARISON_NOTES,
            "## IQV and CL side by side",
            "",
            COMPARISON_INTRO,
            comparison_markdown(comparison),
            "",
            comparison_summary(comparison),
            "",
        ]
    return "\n".join(parts)


def print_tables(runs: Runs) -> None:
    for vehicle in VEHICLES:
        title = "Table 2: SIRENE" if vehicle == "sirene" else "Table 3: Kambara"
        print(f"\n{title} (continuous coupling): paper / body (ratio) / degrees (ratio)")
        print(table_markdown(vehicle, runs))
        print(score_line(vehicle, runs))
    print("\nScores (mean |ln(ours/paper)|)")
    print(scores_markdown(runs))
    print(f"\nWhat-if, {VEHICLE_NAMES[WHAT_IF_VEHICLE]} with the degrees reading (not the default)")
    print(what_if_markdown(runs))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="iqv-reproduce", description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="docs/reproduction.md", help="report path (default: docs/reproduction.md)")
    parser.add_argument("--no-write", action="store_true", help="print the tables only")
    parser.add_argument("--plots", metavar="DIR", help="also draw IQV/CL overlays (the paper's figure set) into DIR")
    args = parser.parse_args(argv)
    runs = run_all()
    comparison = run_comparison()
    print_tables(runs)
    print("\nTable 4: CL controller (MIAC normalised: tau_u/m11, tau_r/N3)")
    print(table4_markdown(comparison))
    print("\nIQV and CL side by side")
    print(comparison_markdown(comparison))
    print(comparison_summary(comparison))
    if not args.no_write:
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(report_markdown(runs, comparison) + "\n")
        print(f"wrote {out}")
    if args.plots:
        for folder in plot_comparison(comparison, args.plots):
            print(f"wrote {folder}/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
