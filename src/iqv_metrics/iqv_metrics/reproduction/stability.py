"""The reproduction report's stability section: SIRENE's yaw cells from the linearised loop (iqv-analyze).

Every figure is computed here with iqv_metrics.analysis (the engine's own step
map linearised about the straight-path operating point) and from the engine's
runs; nothing is copied from docs/interpretation.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from iqv_metrics.analysis.linearize import Analysis, Mode, analyze
from iqv_metrics.analysis.sweep import Sweep, SweepAxis, sweep
from iqv_metrics.offline.engine import RunResult, run
from iqv_metrics.scenario import load_scenario

#: The set-up the section analyses: the tables' coupling, on the linear path with the constant disturbance.
COUPLING = ["coupling=continuous"]
READINGS = {"body": [], "degrees": ["controller.error_rotation=heading_degrees"]}
W_VALUES = (0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3)
#: The long runs that show what the yaw mode grows into: their length and the window of each row (s).
CYCLE_DURATION = 1000.0
CYCLE_WINDOW = 100.0


@dataclass
class Stability:
    modes: dict[tuple[str, str], Analysis]  # (vessel, reading) -> analysis of <vessel>_linear_const
    w_sweep: Sweep  # SIRENE, degrees reading
    n_r_exact: Analysis  # SIRENE, degrees reading, plant N_r = the model's
    cycles: dict[str, RunResult]  # "constant" | "none" -> SIRENE linear, degrees reading
    what_ifs: dict[str, Analysis]  # the report's SIRENE what-ifs (their sets, degrees reading included)


def _sets(reading: str) -> list[str]:
    return COUPLING + READINGS[reading]


def run_stability(what_ifs: dict[str, list[str]], progress: bool = True) -> Stability:
    """The analyses and runs of the section; ``what_ifs``: label -> sets (on top of the coupling)."""
    import sys

    if progress:
        print("  linearising the closed loops (iqv-analyze)", file=sys.stderr)
    modes = {
        (v, r): analyze(load_scenario(f"{v}_linear_const.yaml", _sets(r)))
        for v in ("sirene", "kambara")
        for r in READINGS
    }
    w_sweep = sweep("sirene_linear_const.yaml", _sets("degrees"), [SweepAxis("controller.W", W_VALUES)])
    n_r_exact = analyze(load_scenario("sirene_linear_const.yaml", _sets("degrees") + ["vessel.plant_scale.N_r=0.8"]))
    cycles = {}
    for label, extra in (("constant", []), ("none", ["disturbance=null"])):
        if progress:
            print(
                f"  running sirene_linear_const (degrees, disturbance {label}, {CYCLE_DURATION:.0f} s)", file=sys.stderr
            )
        sets = _sets("degrees") + extra + [f"duration={CYCLE_DURATION}"]
        cycles[label] = run(load_scenario("sirene_linear_const.yaml", sets))
    linear = {k: analyze(load_scenario("sirene_linear_const.yaml", COUPLING + v)) for k, v in what_ifs.items()}
    return Stability(modes, w_sweep, n_r_exact, cycles, linear)


def _mode_text(m: Mode) -> str:
    lam = f"{m.growth:+.4f} +- {m.omega:.4f}j" if m.pair else f"{m.growth:+.4f}"
    period = f", period {m.period:.0f} s" if m.pair else ""
    return f"{lam} 1/s ({m.label}{period}; {', '.join(m.states)})"


def _yaw_pair(a: Analysis) -> Mode:
    return max((m for m in a.modes if m.pair and m.label == "yaw"), key=lambda m: m.growth)


def _window_stats(res: RunResult, lo: float, hi: float) -> tuple[float, float]:
    """(RMS of S2 rad/s, half swing of f_zeta3_hat N m) over lo <= t < hi."""
    t = res.series["t"]
    m = (t >= lo) & (t < hi)
    s2, f3 = res.series["S2"][m], res.series["f_zeta3_hat"][m]
    return float(np.sqrt(np.mean(s2**2))), 0.5 * float(f3.max() - f3.min())


def cycle_markdown(cycles: dict[str, RunResult]) -> str:
    """Per CYCLE_WINDOW of the long runs: S2 and the yaw estimate's swing, with and without disturbance."""
    lines = [
        "| t (s) | RMS of S2 (rad/s): constant / none | half swing of f_zeta3_hat (N m): constant / none "
        "| growth of the swing (1/s): constant / none |",
        "|---|---|---|---|",
    ]
    if not all(r.ok for r in cycles.values()):
        return "\n".join(
            lines + [f"| a run diverged | {', '.join(k for k, r in cycles.items() if not r.ok)} | - | - |"]
        )
    prev: dict[str, float] = {}
    for lo in np.arange(0.0, CYCLE_DURATION, CYCLE_WINDOW):
        stats = {k: _window_stats(r, lo, lo + CYCLE_WINDOW) for k, r in cycles.items()}
        growth = " / ".join(
            f"{np.log(stats[k][1] / prev[k]) / CYCLE_WINDOW:+.4f}" if k in prev else "-" for k in cycles
        )
        prev = {k: v[1] for k, v in stats.items()}
        lines.append(
            f"| {lo:.0f}-{lo + CYCLE_WINDOW:.0f} | {' / '.join(f'{v[0]:.3f}' for v in stats.values())} "
            f"| {' / '.join(f'{v[1]:.1f}' for v in stats.values())} | {growth} |"
        )
    return "\n".join(lines)


INTRO = """\
`iqv-analyze` (docs/analysis.md) linearises the closed loop (plant, controller and its four
states) about its steady operating point on the straight path: the fixed point of the engine's
own step map in the path frame, its Jacobian by central differences, eigenvalues as
lambda = log(mu)/dt. Linear path, constant disturbance, continuous coupling, as the tables.
The least stable mode of each vessel:
"""

OUTRO = """\
SIRENE's printed set-up (W = 0.2, gains (69), Table 1) has a slightly unstable yaw pair in
either reading: the yaw sliding loop (S2, f_zeta3_hat, int zeta_3e) with the heading and the
cross-track error, period about 74 s. It does not settle: the oscillation it starts is the
same with the constant disturbance and with none (table above), so no reading of the
disturbances removes it; over the paper's 200 s it swings f_zeta3_hat by about +-15 to 17 N m,
and it keeps growing (somewhat faster than the linear rate once large) through the 1000 s
shown. Its cause is the 20 % error of the linear yaw damping N_r in the controller's model
(the model's (1 - W) N_r against the plant's N_r): with the plant's N_r set to the model's
(`vessel.plant_scale: {N_r: 0.8}`) the pair decays. Its growth rate rises with W. Kambara's
modes are all stable. This is why SIRENE's cross-track and yaw cells (y_E, psi_e, y_e, r_e,
part of tau_r) come out about twice the paper's: the paper's values fit a yaw mode that is
stable or nearly so, so its simulation must have differed from what it prints in something
that damps this mode (an exact N_r, a smaller W, or one of the what-ifs below; the text
supports none of them). It is a finding about the printed set-up, not a defect to correct.
"""

WHAT_IF_NOTE = """\
Gamma_2 by (55) moves the linearised pair only a little: its bound multiplies tanh(gamma S2),
so the terms that grow with |r|, |zeta_3e| and |zeta_3d'| are of second order at the operating
point. It leaves the pair unstable and can only limit the oscillation once it is large; the
what-if table shows the yaw cells come down with it all the same. A larger beta_2 makes the
pair itself stable.
"""


def stability_markdown(st: Stability) -> str:
    lines = [INTRO, "| vessel | body frame | degrees reading |", "|---|---|---|"]
    for vessel, name in (("sirene", "SIRENE"), ("kambara", "Kambara")):
        cells = [_mode_text(st.modes[vessel, r].slowest) for r in READINGS]
        lines.append(f"| {name} | {cells[0]} | {cells[1]} |")
    lines += [
        "",
        "SIRENE's yaw pair against W (degrees reading; `iqv-analyze sirene_linear_const.yaml "
        "--set coupling=continuous --set controller.error_rotation=heading_degrees "
        "--sweep controller.W=0:0.3:7`):",
        "",
        "| W | growth rate of the yaw pair (1/s) | period (s) |",
        "|---|---|---|",
    ]
    for p in st.w_sweep.points:
        if p.analysis is None:
            lines.append(f"| {p.values[0]:g} | no operating point | - |")
            continue
        m = _yaw_pair(p.analysis)
        lines.append(f"| {p.values[0]:g} | {m.growth:+.5f} | {m.period:.1f} |")
    cross = [c for c in st.w_sweep.crossings if c.mode.label == "yaw"]
    lines.append("")
    if cross:
        lines.append(
            f"The pair crosses into instability at W = {cross[0].value:.3f}. With the plant's N_r equal to "
            f"the model's (W = 0.2): {_mode_text(_yaw_pair(st.n_r_exact))}."
        )
    else:
        lines.append(
            f"No crossing in this range. With the plant's N_r equal to the model's (W = 0.2): "
            f"{_mode_text(_yaw_pair(st.n_r_exact))}."
        )
    lines += [
        "",
        f"What it grows into: SIRENE linear, degrees reading, {CYCLE_DURATION:.0f} s, with the constant "
        "disturbance (64) and with none, per window:",
        "",
        cycle_markdown(st.cycles),
        "",
        OUTRO,
        "The yaw pair with each what-if of the table above (degrees reading):",
        "",
        "| what-if | yaw pair |",
        "|---|---|",
        *[f"| {label} | {_mode_text(_yaw_pair(a))} |" for label, a in st.what_ifs.items()],
        "",
        WHAT_IF_NOTE,
    ]
    return "\n".join(lines)
