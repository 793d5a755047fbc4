"""The campaign report's figures, drawn from the results table (``campaigns.table``).

- ``metric_vs_factor``: the main metrics against one factor. A factor whose values are
  categories (the scenario, named controllers or currents) gets box plots side by side,
  one box per value of the other grid factors; nothing joins two categories. A numeric
  grid factor (e.g. W) and a random factor (in quantile bins) are ordered: their median
  is a line, with p25-p75 and p5-p95 bands.
- ``cell_boxes``: one box per grid cell.
- ``divergence_map``: the divergence rate over two factors; each cell's rate and run
  count in black or white, whichever reads on the cell's colour.
- ``paired``: for each paired factor a - b and stratum, every pair's difference (dots),
  its p25-p75 box, the median with its bootstrap 95 % interval, the zero line, and which
  side of zero favours which value.

Boxes everywhere: p25-p75, the median as a line, whiskers p5-p95 (the tables'
percentiles). Every axis names its quantity and its unit (``campaigns.units``). Each
function returns the figure; ``save`` writes it as PNG and closes it.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from iqv_metrics.campaigns.table import (
    PLOT_METRICS,
    RANDOM_BINS,
    PairedDiff,
    Results,
    factor_bins,
    fmt,
    is_numeric,
    lower_is_better,
    strata_of,
)
from iqv_metrics.campaigns.units import factor_label, metric_label

DPI = 110
#: A panel of positive values gets a log axis when its largest value exceeds the smallest this many times.
LOG_SPAN = 30.0
#: Boxes, whiskers and fliers of every box plot (whiskers at the p5 and p95 of the tables).
WHISKERS = (5, 95)
#: A paired panel switches to a symmetric log axis when its largest |difference| exceeds this many
#: times the p25-p75 scale of the differences (a few far pairs would flatten the rest into a line).
SYMLOG_SPAN = 30.0


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save(fig: Any, path: Path) -> Path:
    """Write the figure as PNG and close it."""
    fig.savefig(path, dpi=DPI)
    _plt().close(fig)
    return path


def _metrics(res: Results) -> list[str]:
    return [m for m in PLOT_METRICS if m in res.metrics]


def _log_if_decades(ax: Any, values: np.ndarray) -> None:
    finite = values[np.isfinite(values)]
    if len(finite) and finite.min() > 0 and finite.max() > LOG_SPAN * finite.min():
        from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

        ax.set_yscale("log")  # spans decades (e.g. a sweep into divergence, one far run)
        if finite.max() < 1e3 * finite.min():  # a few decades: 1-2-5 ticks as plain numbers
            ax.yaxis.set_major_locator(LogLocator(base=10.0, subs=(1.0, 2.0, 5.0)))
            ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
        ax.yaxis.set_minor_formatter(NullFormatter())


def _box_style(color: str) -> dict[str, Any]:
    return {
        "whis": WHISKERS,
        "patch_artist": True,
        "manage_ticks": False,
        "boxprops": {"facecolor": color, "alpha": 0.45, "edgecolor": color},
        "medianprops": {"color": "k", "linewidth": 1.4},
        "whiskerprops": {"color": color},
        "capprops": {"color": color},
        "flierprops": {"marker": ".", "markersize": 3, "markeredgecolor": color},
    }


def _category_boxes(
    ax: Any, res: Results, factor: str, metric: str, ok: np.ndarray, strata: list[tuple[str, np.ndarray]]
) -> list[Any]:
    """One box per category and stratum, the strata side by side within a category; the legend handles."""
    from matplotlib.patches import Patch

    x = res.cols[factor]
    y = res.cols[metric]
    values = list(dict.fromkeys(x.tolist()))
    width = 0.8 / len(strata)
    handles = []
    for k, (name, in_stratum) in enumerate(strata):
        data, positions = [], []
        for j, v in enumerate(values):
            sel = y[ok & in_stratum & (x == v) & np.isfinite(y)]
            if len(sel):
                data.append(sel)
                positions.append(j + (k - (len(strata) - 1) / 2) * width)
        if not data:
            continue
        color = f"C{k % 10}"
        ax.boxplot(data, positions=positions, widths=0.8 * width, **_box_style(color))
        handles.append(Patch(facecolor=color, alpha=0.45, edgecolor=color, label=name or "all runs"))
    longest = max((len(str(v)) for v in values), default=0)
    ax.set_xticks(
        range(len(values)),
        [str(v) for v in values],
        rotation=35 if longest > 8 else 0,
        ha="right" if longest > 8 else "center",
    )
    ax.set_xlim(-0.5, len(values) - 0.5)
    return handles if len(strata) > 1 else []


def _ordered_bands(
    ax: Any, res: Results, factor: str, metric: str, ok: np.ndarray, strata: list[tuple[str, np.ndarray]]
) -> list[Any]:
    """Median line with percentile bands over an ordered factor (grid values, or quantile bins of a random one)."""
    x = res.cols[factor]
    y = res.cols[metric]
    handles = []
    for k, (name, in_stratum) in enumerate(strata):
        sel = ok & in_stratum
        if factor not in res.grid:
            edges = np.unique(np.quantile(x[np.isfinite(x)], np.linspace(0, 1, RANDOM_BINS + 1)))
            groups = [
                (0.5 * (lo + hi), sel & (x >= lo) & (x <= hi)) for lo, hi in zip(edges[:-1], edges[1:], strict=True)
            ]
        else:
            groups = [(float(v), sel & (x == v)) for v in dict.fromkeys(x.tolist())]
        groups = [(pos, mask) for pos, mask in groups if mask.any()]
        if not groups:
            continue
        positions = [g[0] for g in groups]
        pct = np.array([np.percentile(y[mask], [5, 25, 50, 75, 95]) for _, mask in groups])
        color = f"C{k % 10}"
        if len(strata) == 1:
            ax.fill_between(positions, pct[:, 0], pct[:, 4], alpha=0.2, color=color, label="p5-p95")
            ax.fill_between(positions, pct[:, 1], pct[:, 3], alpha=0.35, color=color, label="p25-p75")
            ax.plot(positions, pct[:, 2], "o-", color=color, ms=3, label="median")
        else:
            if np.any(pct[:, 4] > pct[:, 0]):
                ax.fill_between(positions, pct[:, 0], pct[:, 4], alpha=0.12, color=color)
            ax.plot(positions, pct[:, 2], "o-", color=color, ms=3, label=name)
    handles, _ = ax.get_legend_handles_labels()
    return handles


def metric_vs_factor(res: Results, factor: str) -> Any:
    """The main metrics against one factor (one panel each): boxes for categories, bands for ordered values."""
    plt = _plt()
    metrics = _metrics(res)
    categorical = not is_numeric(res.cols[factor])
    categories = len(np.unique(res.cols[factor])) if categorical else 0
    panel = max(3.7, 0.5 * categories + 0.8)  # in, wide enough for every category's label
    fig, axes = plt.subplots(1, len(metrics), figsize=(panel * len(metrics), 3.6), squeeze=False, layout="constrained")
    ok = ~res.diverged & ~res.raised
    strata = strata_of(res, factor)
    handles: list[Any] = []
    for ax, m in zip(axes[0], metrics, strict=True):
        draw = _category_boxes if categorical else _ordered_bands
        handles = draw(ax, res, factor, m, ok, strata) or handles
        _log_if_decades(ax, res.cols[m][ok])
        ax.set_xlabel(factor_label(factor))
        ax.set_ylabel(metric_label(m))
        ax.grid(alpha=0.3)
    if handles:
        others = ", ".join(g for g in res.grid if g != factor) if len(strata) > 1 else None
        axes[0][0].legend(handles=handles, fontsize=7, title=others, title_fontsize=7)
    return fig


def cell_boxes(res: Results) -> Any:
    """The main metrics per grid cell, one panel each, stacked (for cells of several runs)."""
    plt = _plt()
    metrics = _metrics(res)
    cells = res.cells()
    ok = ~res.diverged & ~res.raised
    width = min(max(6.0, 0.32 * len(cells) + 2.5), 24.0)
    fig, axes = plt.subplots(len(metrics), 1, figsize=(width, 1.9 * len(metrics) + 1.6), squeeze=False, sharex=True)
    for ax, m in zip(axes[:, 0], metrics, strict=True):
        data = [res.cols[m][mask & ok & np.isfinite(res.cols[m])] for _, _, mask in cells]
        kept = [i for i, d in enumerate(data) if len(d)]
        if kept:
            ax.boxplot([data[i] for i in kept], positions=kept, widths=0.6, **_box_style("C0"))
        _log_if_decades(ax, res.cols[m][ok])
        ax.set_ylabel(metric_label(m), fontsize=8)
        ax.grid(alpha=0.3)
    last = axes[-1, 0]
    last.set_xticks(range(len(cells)), [lab for _, lab, _ in cells], rotation=60, ha="right", fontsize=7)
    last.set_xlim(-0.6, len(cells) - 0.4)
    last.set_xlabel("grid cell")
    fig.set_layout_engine("constrained")
    return fig


def _text_colour(rgba: Sequence[float]) -> str:
    """Black or white, whichever reads on a background of this colour (relative luminance, sRGB)."""
    r, g, b = rgba[:3]
    return "white" if 0.2126 * r + 0.7152 * g + 0.0722 * b < 0.5 else "black"


def divergence_map(res: Results, fx: str, fy: str) -> Any:
    """The divergence rate (%) per pair of bins of two factors, with each cell's run count."""
    plt = _plt()
    lx, ix = factor_bins(res, fx)
    ly, iy = factor_bins(res, fy)
    rate = np.full((len(ly), len(lx)), np.nan)
    count = np.zeros((len(ly), len(lx)), dtype=int)
    for a in range(len(lx)):
        for b in range(len(ly)):
            mask = (ix == a) & (iy == b)
            count[b, a] = int(mask.sum())
            if mask.any():
                rate[b, a] = 100.0 * res.diverged[mask].mean()
    fig, ax = plt.subplots(
        figsize=(max(5.0, 0.95 * len(lx) + 2.6), max(3.6, 0.55 * len(ly) + 2.0)), layout="constrained"
    )
    cmap = plt.get_cmap("Reds").with_extremes(bad="0.85")  # grey: no run in this pair of bins
    im = ax.imshow(np.ma.masked_invalid(rate), origin="lower", aspect="auto", cmap=cmap, vmin=0.0, vmax=100.0)
    for a in range(len(lx)):
        for b in range(len(ly)):
            if count[b, a]:
                colour = _text_colour(cmap(im.norm(rate[b, a])))
                text = f"{rate[b, a]:.0f} %\nn = {count[b, a]}"
            else:
                colour, text = "0.3", "no runs"
            ax.text(a, b, text, ha="center", va="center", fontsize=7, color=colour)
    ax.set_xticks(range(len(lx)), lx, rotation=45 if len(lx) > 3 else 0, ha="right" if len(lx) > 3 else "center")
    ax.set_yticks(range(len(ly)), ly)
    ax.tick_params(labelsize=7)
    ax.set_xlabel(factor_label(fx) + ("" if fx in res.grid else ", sextile bins"))
    ax.set_ylabel(factor_label(fy) + ("" if fy in res.grid else ", sextile bins"))
    fig.colorbar(im, ax=ax, label="runs that diverged (%)")
    return fig


def _paired_view(values: np.ndarray, cis: Sequence[tuple[float, float]]) -> tuple[float, float, float | None]:
    """x range of a paired panel (0 and every interval in view) and, for a heavy tail, the symlog threshold."""
    ends = [0.0] + [v for ci in cis for v in ci]
    if len(values):
        ends += [float(values.min()), float(values.max())]
    lo, hi = min(ends), max(ends)
    size = max(abs(lo), abs(hi))
    pad = 0.06 * (hi - lo) if hi - lo > 1e-9 * size else (0.1 * size or 1.0)  # all equal: a view about them
    if not len(values):
        return lo - pad, hi + pad, None
    p25, p75 = np.percentile(values, [25, 75])
    scale = max(abs(p25), abs(p75), float(np.percentile(np.abs(values), 50)))
    if scale > 0 and max(abs(lo), abs(hi)) > SYMLOG_SPAN * scale:
        linthresh = 10.0 ** np.ceil(np.log10(scale))  # a decade: no tick crowds the linear part
        return lo * 1.5 if lo < 0 else lo - linthresh, hi * 1.5 if hi > 0 else hi + linthresh, float(linthresh)
    return lo - pad, hi + pad, None


def paired(diffs: Sequence[PairedDiff], cis: Sequence[tuple[float, float] | None]) -> Any:
    """Per metric a panel; per paired factor a - b and stratum a row: dots, box, median and its 95 % interval."""
    from matplotlib.patches import Rectangle

    plt = _plt()
    metrics = list(dict.fromkeys(d.metric for d in diffs))
    rows = list(dict.fromkeys((d.a, d.b, d.stratum) for d in diffs))
    # a value that is a name (iqv, cl) stands alone; a number is named by its factor (controller.W=0.1)
    pairs = list(dict.fromkeys(tuple(v if v.isidentifier() else f"{d.factor}={v}" for v in (d.a, d.b)) for d in diffs))
    fig, axes = plt.subplots(
        1,
        len(metrics),
        figsize=(3.9 * len(metrics), 1.9 + 0.8 * len(rows)),
        squeeze=False,
        sharey=True,
        layout="constrained",
    )
    rng = np.random.default_rng(0)  # the dots' vertical jitter only
    for ax, m in zip(axes[0], metrics, strict=True):
        mine = [(d, ci) for d, ci in zip(diffs, cis, strict=True) if d.metric == m]
        values = np.concatenate([d.diffs for d, _ in mine]) if mine else np.array([])
        lo, hi, linthresh = _paired_view(values, [ci for _, ci in mine if ci is not None])
        for d, ci in mine:
            y = rows.index((d.a, d.b, d.stratum))
            if not len(d.diffs):
                ax.text(0.5, y, "no pair where both finished", ha="center", va="center", fontsize=7)
                continue
            ax.plot(d.diffs, y + rng.uniform(-0.2, 0.2, len(d.diffs)), ".", color="C0", alpha=0.55, ms=4)
            p25, med, p75 = np.percentile(d.diffs, [25, 50, 75])
            ax.add_patch(Rectangle((p25, y - 0.28), p75 - p25, 0.56, facecolor="C0", alpha=0.18, edgecolor="C0"))
            if ci is not None:
                ax.plot(ci, [y, y], color="k", linewidth=3.0, solid_capstyle="butt")
            ax.plot([med], [y], "D", color="k", ms=5)
            ax.text(med, y - 0.33, f"{fmt(float(med))}", ha="center", va="bottom", fontsize=8)
        ax.axvline(0.0, color="C3", linestyle="--", linewidth=1.0)
        if linthresh is not None:
            ax.set_xscale("symlog", linthresh=linthresh)
        ax.set_xlim(lo, hi)
        ax.set_ylim(len(rows) - 0.5, -0.6)
        a, b = pairs[0] if len(pairs) == 1 else ("a", "b")
        scale = ", symmetric log beyond \u00b1" + fmt(linthresh) if linthresh is not None else ""
        ax.set_xlabel(f"{a} - {b}: {metric_label(m)}{scale}", fontsize=9)
        word = "better" if lower_is_better(m) else "lower"
        ax.set_title(f"< 0: {a} {word}    > 0: {b} {word}", fontsize=9)
        ax.grid(alpha=0.3, axis="x")
    labels = [s if len(pairs) == 1 else f"{a} - {b}, {s}" for a, b, s in rows]
    axes[0][0].set_yticks(range(len(rows)), labels, fontsize=9)
    return fig
