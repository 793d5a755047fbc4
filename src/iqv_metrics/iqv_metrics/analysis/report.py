"""Tables and plots of a linearisation and of a sweep (iqv-analyze; docs/analysis.md)."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from iqv_metrics.analysis.linearize import Analysis, Mode
from iqv_metrics.analysis.sweep import Sweep


def _fmt_time(x: float) -> str:
    return "inf" if math.isinf(x) else f"{x:.4g}"


def mode_row(m: Mode) -> str:
    lam = f"{m.lam.real:+.5f} {'+-' if m.pair else '  '} {m.omega:.4f}j"
    flag = "GROWS" if m.growth > 0.0 else ""
    return (
        f"{lam:>26}  {m.frequency:9.5f}  {_fmt_time(m.period):>8}  {m.damping_ratio:+8.4f}  "
        f"{_fmt_time(m.time_constant):>9}  {m.label:<9} {', '.join(m.states):<40} {flag}"
    ).rstrip()


def format_analysis(a: Analysis) -> str:
    """The operating point and the mode table."""
    sc = a.scenario
    lines = [
        f"{sc.name}: {sc.coupling} coupling, dt = {sc.dt:g} s, {a.path} path, {len(a.state_names)} states",
        f"operating point (path frame; fixed point of the engine's step, residual {a.residual:.2g}):",
    ]
    lines += [f"  {name:<14} {value:+.6g}" for name, value in zip(a.state_names, a.operating_point, strict=True)]
    lines.append(f"  command        tau_u = {a.command[0]:+.6g} N, tau_r = {a.command[1]:+.6g} N m")
    header = (
        f"{'lambda (1/s)':>26}  {'freq (Hz)':>9}  {'period s':>8}  {'damping':>8}  {'tau (s)':>9}  "
        f"{'part':<9} states (participation >= 0.1)"
    )
    lines += ["", header, "-" * len(header)]
    lines += [mode_row(m) for m in a.modes]
    s = a.slowest
    verdict = (
        f"UNSTABLE: the {s.label} mode grows at {s.growth:+.5f} 1/s (e-folding {abs(s.time_constant):.0f} s"
        + (f", period {s.period:.1f} s)" if s.pair else ")")
        if s.growth > 0.0
        else f"stable: slowest mode {s.growth:+.5f} 1/s ({s.label})"
    )
    lines += ["", verdict]
    return "\n".join(lines)


def format_sweep(sw: Sweep) -> str:
    keys = [a.key for a in sw.axes]
    header = "  ".join(f"{k:>14}" for k in keys) + f"  {'growth (1/s)':>13}  {'freq (Hz)':>9}  slowest mode"
    lines = [header, "-" * len(header)]
    for p in sw.points:
        vals = "  ".join(f"{v:>14.6g}" for v in p.values)
        m = p.slowest
        if m is None:
            lines.append(f"{vals}  no operating point: {p.error}")
        else:
            lines.append(f"{vals}  {m.growth:+13.6f}  {m.frequency:9.5f}  {m.label} ({', '.join(m.states)})")
    lines.append("")
    if not sw.crossings:
        lines.append("no mode crosses the imaginary axis in this range")
    for c in sw.crossings:
        fixed = "".join(f" at {k} = {v:g}" for k, v in c.fixed.items())
        period = f", period {c.mode.period:.1f} s" if c.mode.pair else ""
        lines.append(
            f"crossing: {c.key} = {c.value:.5g}{fixed}: the {c.mode.label} mode ({', '.join(c.mode.states)}"
            f"{period}) becomes {c.becomes} as {c.key} rises"
        )
    return "\n".join(lines)


def plot_eigenvalues(a: Analysis, path: str | Path) -> None:
    """The continuous-time eigenvalues: all of them, and the slow ones near the imaginary axis."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    lam = [m.lam for m in a.modes] + [m.lam.conjugate() for m in a.modes if m.pair]
    slow = [x for x in lam if abs(x) <= 1.0]
    for ax, pts, title in ((axes[0], lam, "all modes"), (axes[1], slow, "|lambda| <= 1 1/s")):
        re = [x.real for x in pts]
        im = [x.imag for x in pts]
        colors = ["tab:red" if x.real > 0.0 else "tab:blue" for x in pts]
        ax.scatter(re, im, c=colors, marker="x", s=50)
        ax.axvline(0.0, color="0.3", lw=0.8)
        ax.axhline(0.0, color="0.7", lw=0.5)
        ax.set_xlabel("Re lambda (1/s)")
        ax.set_ylabel("Im lambda (rad/s)")
        ax.set_title(title)
        ax.grid(alpha=0.3)
    for m in a.modes:
        if abs(m.lam) <= 1.0 and (m.pair or m is a.slowest):  # the real modes crowd near -lambda
            axes[1].annotate(
                f"{m.label} {m.growth:+.4f}",
                (m.lam.real, m.lam.imag),
                fontsize=7,
                xytext=(4, 4),
                textcoords="offset points",
            )
    fig.suptitle(f"{a.scenario.name}: eigenvalues of the linearised loop ({a.scenario.coupling}, {a.path} path)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_sweep(sw: Sweep, path: str | Path) -> None:
    """1 parameter: the largest growth rate (and each part's) against it; 2: a map of the largest."""
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    key = sw.axes[0].key
    if len(sw.axes) == 1:
        xs = [p.values[0] for p in sw.points if p.analysis is not None]
        for label in ("surge", "sway", "yaw", "position"):
            ys = []
            for p in sw.points:
                if p.analysis is None:
                    continue
                g = [m.growth for m in p.analysis.modes if m.label == label]
                ys.append(max(g) if g else math.nan)
            if any(not math.isnan(y) for y in ys):
                ax.plot(xs, ys, marker="o", ms=3, label=f"slowest {label} mode")
        ax.axhline(0.0, color="0.3", lw=0.8)
        top = [p.slowest.growth for p in sw.points if p.slowest is not None]
        if top:  # frame the slowest mode (faster-decaying parts fall below the frame)
            lo, hi = min(top), max(top)
            span = max(hi - lo, abs(hi), abs(lo), 1e-6)
            ax.set_ylim(min(lo, 0.0) - 0.5 * span, max(hi, 0.0) + 0.5 * span)
        for c in sw.crossings:
            ax.axvline(c.value, color="tab:red", ls="--", lw=0.8)
            ax.annotate(f"{c.value:.4g}", (c.value, 0.0), fontsize=8, xytext=(3, 6), textcoords="offset points")
        ax.set_xlabel(key)
        ax.set_ylabel("growth rate Re lambda (1/s)")
        ax.legend(fontsize=8)
    else:
        x = list(sw.axes[0].values)
        y = list(sw.axes[1].values)
        grid = [[math.nan] * len(x) for _ in y]
        for p in sw.points:
            if p.slowest is not None:
                grid[y.index(p.values[1])][x.index(p.values[0])] = p.slowest.growth
        finite = [g for row in grid for g in row if not math.isnan(g)]
        bound = max((abs(g) for g in finite), default=1.0) or 1.0
        mesh = ax.pcolormesh(x, y, grid, shading="nearest", cmap="coolwarm", vmin=-bound, vmax=bound)  # 0: white
        if len(x) > 1 and len(y) > 1:
            ax.contour(x, y, grid, levels=[0.0], colors="k", linewidths=1.2)
        fig.colorbar(mesh, ax=ax, label="largest growth rate (1/s)")
        ax.set_xlabel(key)
        ax.set_ylabel(sw.axes[1].key)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
