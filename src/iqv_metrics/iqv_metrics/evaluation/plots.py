"""The paper's figure set (Figs. 2-9, panels a-g) and the quasi-velocity energy view, as PNG and SVG.

One file pair per panel plus an overview with all panels:

    fig_a_path          desired and realised path in the plane
    fig_b_errors_earth  x_e^E, y_e^E (earth-frame position errors)
    fig_c_errors_body   x_e, y_e (body-frame position errors) and psi_e
    fig_d_surge         desired (zeta_1d = v_du) and realised u
    fig_e_yaw_rate      desired (zeta_3d = v_dr) and realised r
    fig_f_velocities    u, v, r with the limits u_max, v_max
    fig_g_wrench        tau_u, tau_r (applied) with the thrust limits
    fig_energy          kinetic energy along the quasi-velocities
    overview            all of the above on one page

Several runs overlay in every panel (one colour per run). Signals whose first
instants dwarf the rest (the virtual velocities and the thrust at t = 0, see
docs/interpretation.md) are drawn at a scale that shows the run, with the
peak written in the panel: the off-scale part is stated, never hidden.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from numpy.typing import NDArray

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from iqv_metrics.evaluation.energy import EnergySplit
from iqv_vessel_sim.model import VesselLimits

FloatArray = NDArray[np.float64]

COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf")
DESIRED_STYLE: dict[str, Any] = dict(color="0.25", linestyle="--", linewidth=1.3)
LIMIT_STYLE: dict[str, Any] = dict(color="#b22222", linestyle=":", linewidth=1.3)


@dataclass(frozen=True)
class PlotRun:
    """One run to draw: its label, time series (engine.SIGNALS names) and extras."""

    label: str
    series: Mapping[str, FloatArray]
    limits: VesselLimits | None = None
    energy: EnergySplit | None = None


def _style() -> None:
    plt.rcParams.update(
        {
            "figure.dpi": 110,
            "savefig.dpi": 130,
            "font.size": 10,
            "axes.titlesize": 11,
            "axes.labelsize": 10,
            "legend.fontsize": 9,
            "axes.grid": True,
            "grid.alpha": 0.35,
            "lines.linewidth": 1.4,
            "svg.fonttype": "none",
        }
    )


def robust_limits(
    arrays: Sequence[FloatArray], extra: Sequence[float] = (), skip_fraction: float = 0.2, factor: float = 3.0
) -> tuple[tuple[float, float] | None, float]:
    """y-limits that show the bulk of the run when its first phase is much larger.

    Returns ((lo, hi) or None for autoscale, the peak |value|). The early
    transient is clipped only if its peak exceeds ``factor`` times the largest
    magnitude of the rest (the samples after the first ``skip_fraction``) and
    of ``extra`` (values that must stay in view: limit lines, a realised
    signal's whole range).
    """
    vals = [np.asarray(a, dtype=float) for a in arrays if len(a)]
    if not vals:
        return None, 0.0
    peak = max(float(np.nanmax(np.abs(a))) for a in vals)
    rest = [a[int(len(a) * skip_fraction) :] for a in vals]
    rest = [a for a in rest if len(a)]
    if not rest:
        return None, peak
    lo = min(float(np.nanmin(a)) for a in rest)
    hi = max(float(np.nanmax(a)) for a in rest)
    for e in extra:
        lo, hi = min(lo, e), max(hi, e)
    span = max(hi - lo, 1e-12)
    if peak <= factor * max(abs(lo), abs(hi)):
        return None, peak
    pad = 0.12 * span
    return (lo - pad, hi + pad), peak


def _note_peak(ax: Axes, text: str) -> None:
    ax.text(
        0.99,
        0.97,
        text,
        transform=ax.transAxes,
        ha="right",
        va="top",
        fontsize=8.5,
        zorder=5,
        bbox=dict(boxstyle="round,pad=0.25", fc="white", ec="0.6", alpha=0.95),
    )


def _clip(
    ax: Axes,
    arrays: Sequence[FloatArray],
    times: Sequence[FloatArray],
    name: str,
    unit: str,
    keep: Sequence[FloatArray] = (),
    extra: Sequence[float] = (),
) -> None:
    """Clip the early transient of ``arrays`` (not of ``keep``, shown whole) and say so in the panel."""
    keep_vals = [float(v) for k in keep if len(k) for v in (np.nanmin(k), np.nanmax(k))]
    limits, peak = robust_limits(arrays, list(extra) + keep_vals)
    if limits is None:
        return
    ax.set_ylim(*limits)
    best = max(range(len(arrays)), key=lambda i: float(np.nanmax(np.abs(arrays[i]))) if len(arrays[i]) else -1.0)
    a = np.asarray(arrays[best])
    when = f" at t = {float(times[best][int(np.nanargmax(np.abs(a)))]):.3g} s" if len(a) else ""
    _note_peak(ax, f"off scale: peak |{name}| = {peak:.4g} {unit}{when}")


def _color(i: int) -> str:
    return COLORS[i % len(COLORS)]


def _label(runs: Sequence[PlotRun], i: int, what: str) -> str:
    return what if len(runs) == 1 else f"{what} ({runs[i].label})"


def _desired_once(runs: Sequence[PlotRun], key: str) -> list[int]:
    """Indices of runs whose desired signal differs from an earlier run's (draw it once per distinct)."""
    out: list[int] = []
    for i, r in enumerate(runs):
        d = np.asarray(r.series.get(key, []))
        if not any(len(d) == len(runs[j].series[key]) and np.allclose(d, runs[j].series[key]) for j in out):
            out.append(i)
    return out


# ---------------------------------------------------------------------------
# Panels
# ---------------------------------------------------------------------------
def path_spans(runs: Sequence[PlotRun]) -> tuple[float, float]:
    """The largest x and y extents (m) of the realised and desired paths."""
    spans = []
    for r in runs:
        for kx, ky in (("x", "y"), ("x_d", "y_d")):
            if kx in r.series and len(r.series[kx]):
                spans.append((float(np.ptp(r.series[kx])), float(np.ptp(r.series[ky]))))
    return max((a for a, _ in spans), default=1.0), max((b for _, b in spans), default=1.0)


def panel_a(ax: Axes, runs: Sequence[PlotRun], equal_aspect: bool = False) -> None:
    """The path in the plane: true scale when it is at most 4:1 or ``equal_aspect`` asks, else stated not to be."""
    for j in _desired_once(runs, "x_d"):
        s = runs[j].series
        ax.plot(s["x_d"], s["y_d"], **DESIRED_STYLE, label="desired" if j == 0 else f"desired ({runs[j].label})")
    for i, r in enumerate(runs):
        s = r.series
        ax.plot(s["x"], s["y"], color=_color(i), label=_label(runs, i, "realised"))
        ax.plot(s["x"][:1], s["y"][:1], "o", color=_color(i), ms=5, label="start" if i == 0 else None)
    ax.set_xlabel("x [m] (north)")
    ax.set_ylabel("y [m] (east)")
    sx, sy = path_spans(runs)
    if equal_aspect or max(sx, sy) <= 4.0 * max(min(sx, sy), 1e-9):
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title("(a) desired and realised path")
    else:  # a long, narrow path: true scale would flatten it into a line
        ax.set_title("(a) desired and realised path (axes not to the same scale)")
    ax.legend(loc="best")


def panel_b(ax: Axes, runs: Sequence[PlotRun]) -> None:
    for i, r in enumerate(runs):
        s = r.series
        ax.plot(s["t"], s["x_E"], color=_color(i), label=_label(runs, i, r"$x_e^E$"))
        ax.plot(s["t"], s["y_E"], color=_color(i), linestyle="--", label=_label(runs, i, r"$y_e^E$"))
    ax.axhline(0.0, color="k", linewidth=0.7)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("position error [m]")
    ax.set_title(r"(b) position errors in the earth frame ($x_e^E$ solid, $y_e^E$ dashed)")
    ax.legend(loc="best", ncol=2)


def panel_c(axes: Sequence[Axes], runs: Sequence[PlotRun]) -> None:
    ax, ax2 = axes
    for i, r in enumerate(runs):
        s = r.series
        ax.plot(s["t"], s["x_e"], color=_color(i), label=_label(runs, i, r"$x_e$"))
        ax.plot(s["t"], s["y_e"], color=_color(i), linestyle="--", label=_label(runs, i, r"$y_e$"))
        ax2.plot(s["t"], s["psi_e"], color=_color(i), label=_label(runs, i, r"$\psi_e$"))
    for a in (ax, ax2):
        a.axhline(0.0, color="k", linewidth=0.7)
    ax.set_ylabel("position error [m]")
    ax.set_title(r"(c) body-frame errors ($x_e$ solid, $y_e$ dashed) and heading error $\psi_e$")
    ax.legend(loc="best", ncol=2)
    ax2.set_ylabel(r"$\psi_e$ [rad]")
    ax2.set_xlabel("t [s]")
    ax2.legend(loc="best")


def _desired_vs_real(
    ax: Axes, runs: Sequence[PlotRun], real: str, desired: str, traj: str, unit: str, title: str, sym: str, vsym: str
) -> None:
    clipped: list[FloatArray] = []
    times: list[FloatArray] = []
    kept: list[FloatArray] = []
    for i, r in enumerate(runs):
        s = r.series
        if desired in s:
            ax.plot(
                s["t"],
                s[desired],
                color=_color(i),
                linestyle="--",
                linewidth=1.2,
                label=_label(runs, i, f"${sym}_d = {vsym}$ (desired, virtual)"),
            )
            clipped.append(np.asarray(s[desired]))
            times.append(np.asarray(s["t"]))
        if traj in s and i == 0:
            ax.plot(s["t"], s[traj], **dict(DESIRED_STYLE, linestyle=":"), label=f"${sym}$ of the trajectory")
            kept.append(np.asarray(s[traj]))
        ax.plot(s["t"], s[real], color=_color(i), label=_label(runs, i, f"${sym}$ (realised)"))
        kept.append(np.asarray(s[real]))
    _clip(ax, clipped, times, f"${sym}_d$", unit, keep=kept, extra=[0.0])
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"${sym}$ [{unit}]")
    ax.set_title(title)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.27), ncol=3, frameon=False)


def panel_d(ax: Axes, runs: Sequence[PlotRun]) -> None:
    _desired_vs_real(
        ax, runs, "u", "zeta_1d", "u_d", "m/s", "(d) desired and realised surge velocity", "u", r"\zeta_{1d}"
    )


def panel_e(ax: Axes, runs: Sequence[PlotRun]) -> None:
    _desired_vs_real(ax, runs, "r", "zeta_3d", "r_d", "rad/s", "(e) desired and realised yaw rate", "r", r"\zeta_{3d}")


def panel_f(axes: Sequence[Axes], runs: Sequence[PlotRun]) -> None:
    ax, ax2 = axes
    lim = next((r.limits for r in runs if r.limits is not None), None)
    arrays = []
    for i, r in enumerate(runs):
        s = r.series
        ax.plot(s["t"], s["u"], color=_color(i), label=_label(runs, i, "$u$"))
        ax.plot(s["t"], s["v"], color=_color(i), linestyle="--", label=_label(runs, i, "$v$"))
        ax2.plot(s["t"], s["r"], color=_color(i), label=_label(runs, i, "$r$"))
        arrays += [np.asarray(s["u"]), np.asarray(s["v"])]
    if lim is not None:
        for val, name in ((lim.u_max, r"u_{max}"), (lim.v_max, r"v_{max}")):
            ax.axhline(val, **LIMIT_STYLE)
            ax.axhline(-val, **LIMIT_STYLE)
            ax.annotate(
                f"$\\pm {name}$ = {val:g} m/s",
                xy=(0.99, val),
                xycoords=("axes fraction", "data"),
                fontsize=8,
                color=LIMIT_STYLE["color"],
                va="bottom",
                ha="right",
            )
    if lim is not None:
        top = 1.18 * max(lim.u_max, lim.v_max, *(float(np.nanmax(np.abs(a))) for a in arrays if len(a)))
        ax.set_ylim(-top, top)
    ax.axhline(0.0, color="k", linewidth=0.7)
    ax.set_ylabel("$u$, $v$ [m/s]")
    ax.set_title("(f) realised velocities ($u$ solid, $v$ dashed) and their limits (dotted)")
    ax.legend(loc="lower right", ncol=2)
    ax2.set_ylabel("$r$ [rad/s]")
    ax2.set_xlabel("t [s]")
    ax2.legend(loc="best")


def panel_g(axes: Sequence[Axes], runs: Sequence[PlotRun]) -> None:
    ax, ax2 = axes
    lim = next((r.limits for r in runs if r.limits is not None), None)
    for a, key, sym, unit, lval in (
        (ax, "tau_u_applied", "tau_u", "N", lim.tau_u_max if lim else None),
        (ax2, "tau_r_applied", "tau_r", "N m", lim.tau_r_max if lim else None),
    ):
        tex = {"tau_u": r"$\tau_u$", "tau_r": r"$\tau_r$"}[sym]
        arrays, times = [], []
        for i, r in enumerate(runs):
            s = r.series
            k = key if key in s else sym
            a.plot(s["t"], s[k], color=_color(i), label=_label(runs, i, tex))
            arrays.append(np.asarray(s[k]))
            times.append(np.asarray(s["t"]))
        extra: list[float] = []
        if lval is not None:
            a.axhline(lval, **LIMIT_STYLE, label=f"limit $\\pm${lval:g} {unit}")
            a.axhline(-lval, **LIMIT_STYLE)
            extra = [lval, -lval]
        _clip(a, arrays, times, tex, unit, extra=extra)
        a.set_ylabel(f"{tex} [{unit}]")
        a.legend(loc="lower right")
    ax.set_title("(g) applied force and torque, thrust limits dotted (checked, not applied)")
    ax2.set_xlabel("t [s]")


def panel_energy(axes: Sequence[Axes], runs: Sequence[PlotRun]) -> None:
    ax, ax2 = axes
    have = [r for r in runs if r.energy is not None]
    if not have:
        for a in (ax, ax2):
            a.text(0.5, 0.5, "no energy split (vessel parameters unknown)", ha="center", transform=a.transAxes)
        return
    comp = (
        ("E_zeta1", r"$\frac{1}{2}N_1\zeta_1^2$"),
        ("E_zeta2", r"$\frac{1}{2}N_2\zeta_2^2$"),
        ("E_zeta3", r"$\frac{1}{2}N_3\zeta_3^2$"),
    )
    comp_colors = ("#4c72b0", "#dd8452", "#55a467")
    floor = np.inf
    worst_zeta_coupling = 0.0
    for i, r in enumerate(have):
        e = r.energy
        assert e is not None
        suffix = "" if len(have) == 1 else f" ({r.label})"
        ke = e.series["KE"]
        for (k, n), c in zip(comp, comp_colors, strict=True):
            ax.plot(
                e.t,
                e.series[k],
                color=c if len(have) == 1 else _color(i),
                linestyle="-" if len(have) == 1 else ("-", "--", ":")[comp.index((k, n))],
                label=n + suffix,
            )
        ax.plot(
            e.t,
            np.abs(e.series["E_coupling_nu"]),
            color="#c44e52" if len(have) == 1 else _color(i),
            linewidth=0.9,
            linestyle="-.",
            label=r"$|m_{23} v r|$ (cross term in $\nu$)" + suffix,
        )
        if len(have) == 1:  # on top, dashed: the surge share nearly equals it
            ax.plot(e.t, ke, color="k", linewidth=1.1, linestyle="--", label=r"KE $=\frac{1}{2}\nu^T M \nu$")
        pos = ke[ke > 0]
        if len(pos):
            floor = min(floor, float(np.max(pos)) * 1e-7)
        worst_zeta_coupling = max(worst_zeta_coupling, float(np.max(np.abs(e.series["E_coupling_zeta"]))))
    ax.set_yscale("log")
    if np.isfinite(floor):
        ax.set_ylim(bottom=floor)
    _note_peak(
        ax,
        "coupling in $\\zeta$: KE $-\\sum\\frac{1}{2}N_i\\zeta_i^2$, "
        f"max |.| = {worst_zeta_coupling:.2g} J (rounding)",
    )
    ax.set_xlabel("t [s]")
    ax.set_ylabel("energy [J] (log scale)")
    ax.set_title("kinetic energy along the quasi-velocities $\\zeta = [u,\\ v - Y_{23} r,\\ r]$")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=5, fontsize=8, frameon=False)

    keys = [
        ("E_zeta1", r"$\frac{1}{2}N_1\zeta_1^2$"),
        ("E_zeta2", r"$\frac{1}{2}N_2\zeta_2^2$"),
        ("E_zeta3", r"$\frac{1}{2}N_3\zeta_3^2$"),
        ("E_coupling_zeta", r"coupling in $\zeta$"),
        ("E_coupling_nu", r"$m_{23} v r$ in $\nu$"),
    ]
    width = 0.8 / len(have)
    x = np.arange(len(keys))
    for i, r in enumerate(have):
        e = r.energy
        assert e is not None
        vals = [100.0 * e.shares[k] for k, _ in keys]
        bars = ax2.bar(x + (i - (len(have) - 1) / 2) * width, vals, width, color=_color(i), label=r.label)
        for b, v in zip(bars, vals, strict=True):
            ax2.annotate(
                "0 %" if abs(v) < 1e-6 else f"{v:.3g} %",
                (b.get_x() + b.get_width() / 2, max(v, 0.0)),
                ha="center",
                va="bottom",
                fontsize=8 if len(have) == 1 else 7,
                rotation=0 if len(have) == 1 else 90,
            )
    ax2.axhline(0.0, color="k", linewidth=0.8)
    ax2.set_ylim(top=max(ax2.get_ylim()[1], 112.0))  # room for the labels above the bars
    ax2.set_xticks(x, [n for _, n in keys])
    ax2.set_ylabel("share of $K_m$ [%]")
    ax2.set_title(r"time means as a share of $K_m$ (the $\zeta$ shares sum to 100 %)")
    if len(have) > 1:
        ax2.legend(loc="best")


# ---------------------------------------------------------------------------
# Files
# ---------------------------------------------------------------------------
PanelFn = Callable[[Any, Sequence[PlotRun]], None]
PANELS: tuple[tuple[str, PanelFn, int], ...] = (
    ("fig_a_path", panel_a, 1),
    ("fig_b_errors_earth", panel_b, 1),
    ("fig_c_errors_body", panel_c, 2),
    ("fig_d_surge", panel_d, 1),
    ("fig_e_yaw_rate", panel_e, 1),
    ("fig_f_velocities", panel_f, 2),
    ("fig_g_wrench", panel_g, 2),
    ("fig_energy", panel_energy, 2),
)


def _path_figsize(runs: Sequence[PlotRun], equal_aspect: bool) -> tuple[float, float]:
    """(width, height) in inches of the path figure: at true scale, as tall as the path is (within 2.6-9 in)."""
    if not equal_aspect:
        return 7.0, 6.0
    sx, sy = path_spans(runs)
    width = 9.0
    return width, float(np.clip(width * sy / max(sx, 1e-9) + 1.6, 2.6, 9.0))  # + 1.6 in: labels, legend


def path_figure(runs: Sequence[PlotRun], equal_aspect: bool = False) -> Figure:
    """The figure of panel (a) alone (see ``plot_runs`` for ``equal_aspect``)."""
    fig, ax = plt.subplots(figsize=_path_figsize(runs, equal_aspect), layout="constrained")
    panel_a(ax, runs, equal_aspect)
    return fig


def _new_figure(rows: int, name: str) -> tuple[Figure, Any]:
    if rows == 1:
        fig, ax = plt.subplots(figsize=(9.0, 4.2), layout="constrained")
        return fig, ax
    sharex = name != "fig_energy"
    heights = (1.4, 1.0) if name != "fig_energy" else (1.3, 1.0)
    fig, axes = plt.subplots(
        2, 1, figsize=(9.0, 6.4), sharex=sharex, layout="constrained", gridspec_kw={"height_ratios": heights}
    )
    return fig, axes


def _suptitle(fig: Figure, title: str | None) -> None:
    if title:
        fig.suptitle(title, fontsize=10, color="0.3")


def plot_runs(
    runs: Sequence[PlotRun],
    out_dir: str | os.PathLike[str],
    title: str | None = None,
    formats: Sequence[str] = ("png", "svg"),
    equal_aspect: bool = False,
) -> list[Path]:
    """Write every panel and the overview as PNG and SVG into ``out_dir``; return the files.

    ``title``: the line above every figure (None: none, e.g. for a paper whose caption says it);
    ``equal_aspect``: the path (a) at true scale however long and narrow it is, its figure as tall
    as the path (else true scale up to 4:1, and a path beyond that is said not to be)."""
    if not runs:
        raise ValueError("plot_runs: no runs to plot")
    _style()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    for name, fn, rows in PANELS:
        if fn is panel_a:
            fig = path_figure(runs, equal_aspect)
        else:
            fig, ax = _new_figure(rows, name)
            fn(ax, runs)
        _suptitle(fig, title)
        written += _save(fig, out / name, formats)
    fig = overview(runs, title, equal_aspect)
    written += _save(fig, out / "overview", formats)
    return written


def overview(runs: Sequence[PlotRun], title: str | None = None, equal_aspect: bool = False) -> Figure:
    """All panels (a)-(g) and the energy split on one page."""
    _style()
    fig = plt.figure(figsize=(16.0, 19.0), layout="constrained")
    grid = fig.add_gridspec(4, 2)
    panel_a(fig.add_subplot(grid[0, 0]), runs, equal_aspect)
    panel_b(fig.add_subplot(grid[0, 1]), runs)
    sub = grid[1, 0].subgridspec(2, 1, height_ratios=(1.4, 1.0))
    a1 = fig.add_subplot(sub[0])
    panel_c((a1, fig.add_subplot(sub[1], sharex=a1)), runs)
    sub = grid[1, 1].subgridspec(2, 1)
    panel_d(fig.add_subplot(sub[0]), runs)
    panel_e(fig.add_subplot(sub[1]), runs)
    sub = grid[2, 0].subgridspec(2, 1, height_ratios=(1.4, 1.0))
    a1 = fig.add_subplot(sub[0])
    panel_f((a1, fig.add_subplot(sub[1], sharex=a1)), runs)
    sub = grid[2, 1].subgridspec(2, 1)
    a1 = fig.add_subplot(sub[0])
    panel_g((a1, fig.add_subplot(sub[1], sharex=a1)), runs)
    sub = grid[3, :].subgridspec(1, 2, width_ratios=(1.6, 1.0))
    panel_energy((fig.add_subplot(sub[0]), fig.add_subplot(sub[1])), runs)
    _suptitle(fig, title)
    return fig


def _save(fig: Figure, stem: Path, formats: Sequence[str]) -> list[Path]:
    paths = []
    for i, ext in enumerate(formats):
        p = stem.with_suffix("." + ext)
        fig.savefig(p)
        if i == 0:
            fig.set_layout_engine("none")  # keep the layout of the first save (it is costly)
        paths.append(p)
    plt.close(fig)
    return paths
