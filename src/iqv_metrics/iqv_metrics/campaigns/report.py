"""iqv-campaign report: statistics and plots of a campaign's results table.

Per grid cell: the divergence rate and mean / std / p5 / p50 / p95 / max of every
metric (over the runs that did not diverge or raise). Plots: each metric
against each factor with percentile bands, box plots per grid cell, the
divergence rate over two factors, and for a paired campaign the per-run
difference between the two values of each two-valued paired grid factor
(e.g. IQV - CL) with its median and a bootstrap 95 % interval of the median.

The report is built once as blocks (headings, text, tables, images) and
rendered to Markdown and, with --html, to one self-contained HTML file
(images embedded). Everything is read from DIR: results, campaign.yaml, meta.json.
"""

from __future__ import annotations

import base64
import html
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from iqv_metrics.campaigns.run import LIMIT_COLUMNS, METRIC_COLUMNS, load_results
from iqv_metrics.evaluation.metrics import METRIC_LABELS
from iqv_vessel_sim.validation import load_yaml_mapping

PLOT_METRICS = ("RMS_e", "MIAC_tu", "MIAC_tr", "Km")
STAT_NAMES = ("mean", "std", "p5", "p50", "p95", "max")
BOOTSTRAP_SAMPLES = 2000
RANDOM_BINS = 8
#: Random factors plotted (those most rank-correlated with RMS ||e|| or divergence); all are in the table.
MAX_RANDOM_PLOTS = 6


@dataclass
class Block:
    kind: str  # "h2", "h3", "p", "table", "image"
    content: Any


def _unit(column: str) -> str:
    if column in METRIC_LABELS:
        kind, sym, unit = METRIC_LABELS[column]
        return f"{kind} {sym} ({unit})"
    units = {"u": "m/s", "v": "m/s", "tau_u": "N", "tau_r": "N m"}
    if column.startswith("peak_"):
        return f"peak |{column[5:]}| ({units[column[5:]]})"
    if column.startswith("time_above_"):
        return f"time above {column[11:]} limit (s)"
    return column


def _fmt(x: float) -> str:
    if x is None or not np.isfinite(x):
        return "-"
    a = abs(x)
    if a != 0 and (a >= 1e5 or a < 1e-3):
        return f"{x:.3e}"
    return f"{x:.4g}"


def stats(values: np.ndarray) -> dict[str, float]:
    v = values[np.isfinite(values)]
    if len(v) == 0:
        return {k: float("nan") for k in STAT_NAMES}
    p5, p50, p95 = np.percentile(v, [5, 50, 95])
    return {
        "mean": float(v.mean()),
        "std": float(v.std(ddof=1)) if len(v) > 1 else 0.0,
        "p5": float(p5),
        "p50": float(p50),
        "p95": float(p95),
        "max": float(v.max()),
    }


def _ranks(x: np.ndarray) -> np.ndarray:
    order = np.argsort(x, kind="stable")
    r = np.empty(len(x))
    r[order] = np.arange(len(x))
    for v in np.unique(x):  # ties share their mean rank
        tie = x == v
        if tie.sum() > 1:
            r[tie] = r[tie].mean()
    return r


def spearman(x: np.ndarray, y: np.ndarray) -> float:
    """Spearman rank correlation over the finite pairs (nan when either is constant)."""
    keep = np.isfinite(x) & np.isfinite(y)
    if keep.sum() < 3:
        return float("nan")
    rx, ry = _ranks(x[keep]), _ranks(y[keep])
    if rx.std() == 0 or ry.std() == 0:
        return float("nan")
    return float(np.corrcoef(rx, ry)[0, 1])


def bootstrap_median_ci(d: np.ndarray, seed: int = 0, level: float = 0.95) -> tuple[float, float]:
    """Percentile bootstrap interval of the median of d."""
    rng = np.random.default_rng(seed)
    meds = np.median(rng.choice(d, size=(BOOTSTRAP_SAMPLES, len(d)), replace=True), axis=1)
    lo, hi = np.percentile(meds, [100 * (1 - level) / 2, 100 * (1 + level) / 2])
    return float(lo), float(hi)


class Results:
    """The results table as numpy columns, with the campaign's factors from campaign.yaml."""

    def __init__(self, out_dir: Path) -> None:
        table = load_results(out_dir)
        self.n = table.num_rows
        self.cols: dict[str, np.ndarray] = {}
        for name in table.column_names:
            col = table.column(name).to_pylist()
            if name in ("error", "command") or any(isinstance(v, str) for v in col if v is not None):
                self.cols[name] = np.array(["" if v is None else str(v) for v in col], dtype=object)
            else:
                self.cols[name] = np.array([np.nan if v is None else v for v in col], dtype=float)
        self.spec = load_yaml_mapping(out_dir / "campaign.yaml")  # the configuration files' loader and limits
        meta_path = out_dir / "meta.json"
        self.meta = json.loads(meta_path.read_text(encoding="utf-8")) if meta_path.is_file() else {}
        self.grid = [k for k in (self.spec.get("grid") or {}) if k in self.cols]
        fixed = set(["index", "cell", "replicate", "diverged_at", "wall_time", "error", "command"])
        fixed |= set(METRIC_COLUMNS) | set(LIMIT_COLUMNS) | set(self.grid)
        self.random = [c for c in table.column_names if c not in fixed]
        self.diverged = np.isfinite(self.cols["diverged_at"])
        self.raised = self.cols["error"] != ""
        self.metrics = [c for c in METRIC_COLUMNS + LIMIT_COLUMNS if c in self.cols and np.isfinite(self.cols[c]).any()]
        paired = self.spec.get("paired", False)
        self.paired = self.grid if paired is True else (list(paired) if isinstance(paired, list) else [])

    def cells(self) -> list[tuple[int, str, np.ndarray]]:
        out = []
        for cell in np.unique(self.cols["cell"]).astype(int):
            mask = self.cols["cell"] == cell
            first = int(np.argmax(mask))
            label = ", ".join(f"{k}={_label(self.cols[k][first])}" for k in self.grid) or "all runs"
            out.append((cell, label, mask))
        return out


def _label(v: Any) -> str:
    return _fmt(v) if isinstance(v, float) else str(v)


def _is_numeric(col: np.ndarray) -> bool:
    return col.dtype != object


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _strata(res: Results, factor: str) -> list[tuple[str, np.ndarray]]:
    """One curve per value of the other grid factors (when there are at most 8), else one for all runs."""
    others = [g for g in res.grid if g != factor]
    if not others:
        return [("", np.ones(res.n, dtype=bool))]
    keys = [tuple(res.cols[g][i] for g in others) for i in range(res.n)]
    combos = list(dict.fromkeys(keys))
    if len(combos) > 8:
        return [("all cells", np.ones(res.n, dtype=bool))]
    return [(", ".join(_label(v) for v in combo), np.array([k == combo for k in keys])) for combo in combos]


def plot_metric_vs_factor(res: Results, factor: str, path: Path) -> None:
    plt = _plt()
    metrics = [m for m in PLOT_METRICS if m in res.metrics]
    fig, axes = plt.subplots(1, len(metrics), figsize=(3.6 * len(metrics), 3.2), squeeze=False)
    x_all = res.cols[factor]
    ok = ~res.diverged & ~res.raised
    strata = _strata(res, factor)
    for ax, m in zip(axes[0], metrics, strict=True):
        y_all = res.cols[m]
        for k, (name, in_stratum) in enumerate(strata):
            sel = ok & in_stratum
            if _is_numeric(x_all) and factor not in res.grid:
                edges = np.unique(np.quantile(x_all[np.isfinite(x_all)], np.linspace(0, 1, RANDOM_BINS + 1)))
                groups = [
                    (0.5 * (lo + hi), sel & (x_all >= lo) & (x_all <= hi))
                    for lo, hi in zip(edges[:-1], edges[1:], strict=True)
                ]
                positions = [g[0] for g in groups]
            else:
                values = list(dict.fromkeys(x_all.tolist()))
                groups = [(v, sel & (x_all == v)) for v in values]
                positions = [float(v) for v in values] if _is_numeric(x_all) else list(range(len(values)))
                if not _is_numeric(x_all):
                    ax.set_xticks(positions, [str(v) for v in values], rotation=30, ha="right", fontsize=7)
            pct = np.array(
                [np.percentile(y_all[mask], [5, 25, 50, 75, 95]) if mask.any() else [np.nan] * 5 for _, mask in groups]
            )
            if not len(pct):
                continue
            color = f"C{k % 10}"
            if len(strata) == 1:
                ax.fill_between(positions, pct[:, 0], pct[:, 4], alpha=0.2, color=color, label="p5-p95")
                ax.fill_between(positions, pct[:, 1], pct[:, 3], alpha=0.35, color=color, label="p25-p75")
                ax.plot(positions, pct[:, 2], "o-", color=color, ms=3, label="median")
            else:
                if np.any(pct[:, 4] > pct[:, 0]):
                    ax.fill_between(positions, pct[:, 0], pct[:, 4], alpha=0.12, color=color)
                ax.plot(positions, pct[:, 2], "o-", color=color, ms=3, label=name)
        finite = y_all[ok & np.isfinite(y_all)]
        if len(finite) and finite.min() > 0 and finite.max() > 100 * finite.min():
            ax.set_yscale("log")  # spans decades (e.g. a sweep into divergence)
        ax.set_xlabel(factor)
        ax.set_title(_unit(m), fontsize=9)
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def plot_boxes(res: Results, path: Path) -> None:
    plt = _plt()
    metrics = [m for m in PLOT_METRICS if m in res.metrics]
    cells = res.cells()
    ok = ~res.diverged & ~res.raised
    fig, axes = plt.subplots(
        len(metrics), 1, figsize=(max(6.0, 0.45 * len(cells) + 2), 2.3 * len(metrics)), squeeze=False
    )
    for ax, m in zip(axes[:, 0], metrics, strict=True):
        data = [res.cols[m][mask & ok] for _, _, mask in cells]
        ax.boxplot([d if len(d) else [np.nan] for d in data], whis=(5, 95), showfliers=True, flierprops={"ms": 2})
        ax.set_ylabel(_unit(m), fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xticks(range(1, len(cells) + 1), [lab for _, lab, _ in cells], rotation=60, ha="right", fontsize=7)
    for ax in axes[:-1, 0]:
        ax.set_xticks(range(1, len(cells) + 1), [""] * len(cells))
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def _bins(res: Results, factor: str) -> tuple[list[str], np.ndarray]:
    """(bin labels, bin index per run) of a factor: grid values as they are, random ones in quantile bins."""
    x = res.cols[factor]
    if factor in res.grid or not _is_numeric(x):
        values = list(dict.fromkeys(x.tolist()))
        return [_label(v) for v in values], np.array([values.index(v) for v in x.tolist()])
    edges = np.unique(np.quantile(x[np.isfinite(x)], np.linspace(0, 1, 7)))
    idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, len(edges) - 2)
    return [f"{_fmt(lo)}..{_fmt(hi)}" for lo, hi in zip(edges[:-1], edges[1:], strict=True)], idx


def divergence_factors(res: Results) -> list[str]:
    """The two factors along which the divergence rate varies most (grid factors first on ties)."""
    candidates = [f for f in res.grid + res.random if len(np.unique(res.cols[f])) > 1]
    scored = []
    for f in candidates:
        labels, idx = _bins(res, f)
        rates = [res.diverged[idx == b].mean() for b in range(len(labels)) if (idx == b).any()]
        scored.append((-(max(rates) - min(rates)) if rates else 0.0, 0 if f in res.grid else 1, f))
    return [f for *_, f in sorted(scored)[:2]]


def plot_divergence_map(res: Results, fx: str, fy: str, path: Path) -> None:
    plt = _plt()
    lx, ix = _bins(res, fx)
    ly, iy = _bins(res, fy)
    rate = np.full((len(ly), len(lx)), np.nan)
    count = np.zeros((len(ly), len(lx)), dtype=int)
    for a in range(len(lx)):
        for b in range(len(ly)):
            mask = (ix == a) & (iy == b)
            count[b, a] = int(mask.sum())
            if mask.any():
                rate[b, a] = res.diverged[mask].mean()
    fig, ax = plt.subplots(figsize=(max(4.5, 0.8 * len(lx) + 2), max(3.2, 0.45 * len(ly) + 1.5)))
    im = ax.imshow(rate, origin="lower", aspect="auto", cmap="Reds", vmin=0.0, vmax=1.0)
    for a in range(len(lx)):
        for b in range(len(ly)):
            if count[b, a]:
                ax.text(a, b, f"{100 * rate[b, a]:.0f}%\nn={count[b, a]}", ha="center", va="center", fontsize=6)
    ax.set_xticks(range(len(lx)), lx, rotation=45, ha="right", fontsize=7)
    ax.set_yticks(range(len(ly)), ly, fontsize=7)
    ax.set_xlabel(fx)
    ax.set_ylabel(fy)
    fig.colorbar(im, ax=ax, label="divergence rate")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


@dataclass
class PairedDiff:
    factor: str
    a: str
    b: str
    stratum: str  # the other grid factors' values
    metric: str
    diffs: np.ndarray  # a - b per pair where both finished
    pairs: int  # pairs formed
    a_only_diverged: int
    b_only_diverged: int


def paired_differences(res: Results) -> list[PairedDiff]:
    """Per pair of runs differing only in a two-valued paired grid factor: metric(a) - metric(b)."""
    out: list[PairedDiff] = []
    for factor in res.paired:
        values = list(dict.fromkeys(res.cols[factor].tolist()))
        if len(values) != 2:
            continue
        others = [g for g in res.grid if g != factor]
        keys = [tuple(res.cols[g][i] for g in others) + (res.cols["replicate"][i],) for i in range(res.n)]
        index = {(res.cols[factor][i], keys[i]): i for i in range(res.n)}
        strata = list(dict.fromkeys(k[:-1] for k in keys))
        for stratum in strata:
            pairs = [
                (index[(values[0], k)], index[(values[1], k)])
                for k in dict.fromkeys(keys)
                if k[:-1] == stratum and (values[0], k) in index and (values[1], k) in index
            ]
            if not pairs:
                continue
            ia = np.array([p[0] for p in pairs])
            ib = np.array([p[1] for p in pairs])
            fa, fb = res.diverged[ia] | res.raised[ia], res.diverged[ib] | res.raised[ib]
            label = ", ".join(f"{g}={_label(v)}" for g, v in zip(others, stratum, strict=True)) or "all runs"
            for m in PLOT_METRICS:
                if m not in res.metrics:
                    continue
                d = res.cols[m][ia] - res.cols[m][ib]
                keep = ~fa & ~fb & np.isfinite(d)
                out.append(
                    PairedDiff(
                        factor,
                        _label(values[0]),
                        _label(values[1]),
                        label,
                        m,
                        d[keep],
                        len(pairs),
                        int((fa & ~fb).sum()),
                        int((fb & ~fa).sum()),
                    )
                )
    return out


def plot_paired(diffs: Sequence[PairedDiff], path: Path) -> None:
    plt = _plt()
    metrics = list(dict.fromkeys(d.metric for d in diffs))
    strata = list(dict.fromkeys(d.stratum for d in diffs))
    fig, axes = plt.subplots(len(strata), len(metrics), figsize=(3.4 * len(metrics), 2.6 * len(strata)), squeeze=False)
    for d in diffs:
        ax = axes[strata.index(d.stratum), metrics.index(d.metric)]
        if len(d.diffs):
            ax.hist(d.diffs, bins=30, color="C2", alpha=0.8)
            med = float(np.median(d.diffs))
            ax.axvline(med, color="k", lw=1.2, label=f"median {_fmt(med)}")
            ax.axvline(0.0, color="r", lw=0.8, ls="--")
            ax.legend(fontsize=7)
        ax.set_title(f"{d.metric}: {d.a} - {d.b}\n{d.stratum}", fontsize=8)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def build_report(out_dir: Path, report_dir: Path, max_random_plots: int = MAX_RANDOM_PLOTS) -> list[Block]:
    res = Results(out_dir)
    report_dir.mkdir(parents=True, exist_ok=True)
    blocks: list[Block] = []
    name = res.spec.get("name", out_dir.name)
    blocks.append(Block("h1", f"Campaign {name}"))
    if res.spec.get("description"):
        blocks.append(Block("p", str(res.spec["description"]).strip()))
    total, div, err = res.n, int(res.diverged.sum()), int(res.raised.sum())
    blocks.append(
        Block(
            "p",
            (
                f"{total} runs ({len(res.cells())} grid cells x {res.spec.get('runs', 1)} runs), "
                + (f"base scenario `{res.spec['base']}`, " if res.spec.get("base") else "")
                + f"seed {res.spec.get('seed', 0)}; {res.meta.get('version', '')}. "
                f"Diverged: {div} ({100 * div / max(total, 1):.1f} %); raised: {err}. "
                f"Grid factors: {', '.join(res.grid) or 'none'}; random factors: {', '.join(res.random) or 'none'}"
                + (f"; paired over {', '.join(res.paired)}." if res.paired else ".")
            ),
        )
    )
    blocks.append(
        Block("p", "Statistics are over the runs that neither diverged nor raised; p5/p50/p95 are percentiles.")
    )

    blocks.append(Block("h2", "Per grid cell"))
    rows = [["cell", "runs", "diverged", "raised", "RMS ||e|| p50 (m)", "RMS ||e|| p95 (m)"]]
    for _cell, label, mask in res.cells():
        ok = mask & ~res.diverged & ~res.raised
        s = stats(res.cols["RMS_e"][ok]) if "RMS_e" in res.cols else stats(np.array([]))
        rows.append(
            [
                label,
                str(int(mask.sum())),
                f"{100 * res.diverged[mask].mean():.1f} %",
                str(int(res.raised[mask].sum())),
                _fmt(s["p50"]),
                _fmt(s["p95"]),
            ]
        )
    blocks.append(Block("table", rows))

    if len(res.grid) == 2:
        blocks += pivot_tables(res)
    varying = [f for f in res.random if len(np.unique(res.cols[f])) > 1]
    ok = ~res.diverged & ~res.raised
    if varying:
        blocks.append(Block("h2", "Random factors: rank correlation"))
        blocks.append(
            Block(
                "p",
                "Spearman rank correlation of each random factor with the divergence flag (all runs) "
                "and with each metric (finished runs).",
            )
        )
        shown = [m for m in PLOT_METRICS if m in res.metrics]
        rows = [["factor", "diverged", *shown]]
        score = {}
        for f in varying:
            r_div = spearman(res.cols[f], res.diverged.astype(float))
            r_m = [spearman(res.cols[f][ok], res.cols[m][ok]) for m in shown]
            score[f] = max(abs(np.nan_to_num(r_div)), abs(np.nan_to_num(r_m[0])) if r_m else 0.0)
            rows.append([f, _fmt(r_div)] + [_fmt(v) for v in r_m])
        blocks.append(Block("table", rows))
        varying = sorted(varying, key=lambda f: -score[f])[:max_random_plots]

    blocks.append(Block("h2", "Plots"))
    for factor in [g for g in res.grid if len(np.unique(res.cols[g])) > 1] + varying:
        path = report_dir / f"vs_{factor.replace('.', '_')}.png"
        plot_metric_vs_factor(res, factor, path)
        blocks.append(Block("image", (f"metrics vs {factor} (median, p25-p75, p5-p95)", path)))
    if len(res.cells()) > 1:
        path = report_dir / "boxes.png"
        plot_boxes(res, path)
        blocks.append(Block("image", ("box plots per grid cell (whiskers p5-p95)", path)))
    factors = divergence_factors(res)
    if div and len(factors) == 2:
        path = report_dir / "divergence_map.png"
        plot_divergence_map(res, factors[0], factors[1], path)
        blocks.append(Block("image", (f"divergence rate over {factors[0]} and {factors[1]}", path)))
    elif not div:
        blocks.append(Block("p", "No run diverged: no divergence map."))

    diffs = paired_differences(res)
    if diffs:
        blocks.append(Block("h2", "Paired differences"))
        blocks.append(
            Block(
                "p",
                (
                    "Each pair: two runs with identical random draws that differ only in the named grid factor. "
                    "Median of the difference and a percentile bootstrap 95 % interval of the median "
                    f"({BOOTSTRAP_SAMPLES} resamples); 'a better' counts pairs with a smaller value for a. "
                    "Pairs where either run diverged are left out of the statistics and counted."
                ),
            )
        )
        rows = [
            [
                "difference",
                "stratum",
                "metric",
                "pairs used",
                "median",
                "95 % CI of median",
                "a better",
                "only a diverged",
                "only b diverged",
            ]
        ]
        for k, d in enumerate(diffs):
            if len(d.diffs):
                lo, hi = bootstrap_median_ci(d.diffs, seed=k)
                med, ci, better = (
                    _fmt(float(np.median(d.diffs))),
                    f"[{_fmt(lo)}, {_fmt(hi)}]",
                    f"{100 * np.mean(d.diffs < 0):.0f} %",
                )
            else:
                med, ci, better = "-", "-", "-"
            rows.append(
                [
                    f"{d.a} - {d.b}",
                    d.stratum,
                    d.metric,
                    f"{len(d.diffs)} / {d.pairs}",
                    med,
                    ci,
                    better,
                    str(d.a_only_diverged),
                    str(d.b_only_diverged),
                ]
            )
        blocks.append(Block("table", rows))
        path = report_dir / "paired.png"
        plot_paired(diffs, path)
        blocks.append(Block("image", ("paired differences (red dashed: zero)", path)))

    blocks.append(Block("h2", "Appendix: every metric per grid cell"))
    for m in res.metrics:
        blocks.append(Block("h3", _unit(m) + f" (`{m}`)"))
        rows = [["cell", "n", *STAT_NAMES]]
        for _, label, mask in res.cells():
            ok = mask & ~res.diverged & ~res.raised & np.isfinite(res.cols[m])
            s = stats(res.cols[m][ok])
            rows.append([label, str(int(ok.sum()))] + [_fmt(s[k]) for k in STAT_NAMES])
        blocks.append(Block("table", rows))

    if err:
        blocks.append(Block("h2", "Runs that raised"))
        rows = [["index", "error", "reproduce"]]
        for i in np.flatnonzero(res.raised)[:20]:
            rows.append([str(int(res.cols["index"][i])), res.cols["error"][i], f"`{res.cols['command'][i]}`"])
        blocks.append(Block("table", rows))
    return blocks


def pivot_tables(res: Results) -> list[Block]:
    """Two grid factors: the divergence rate and the median of the main metrics as row x column tables."""
    fa, fb = res.grid
    va = list(dict.fromkeys(res.cols[fa].tolist()))
    vb = list(dict.fromkeys(res.cols[fb].tolist()))
    ok = ~res.diverged & ~res.raised
    blocks = [
        Block("h2", f"{fa} x {fb}"),
        Block(
            "p",
            "Median over the cell's finished runs; 'div' marks a cell whose runs all diverged; "
            "a percentage is the cell's divergence rate when some runs diverged.",
        ),
    ]
    for m in [m for m in PLOT_METRICS if m in res.metrics]:
        rows = [[f"{_unit(m)}: {fa} \\ {fb}"] + [_label(v) for v in vb]]
        for a in va:
            row = [_label(a)]
            for b in vb:
                cell = (res.cols[fa] == a) & (res.cols[fb] == b)
                vals = res.cols[m][cell & ok]
                rate = res.diverged[cell].mean() if cell.any() else float("nan")
                text = _fmt(float(np.median(vals))) if len(vals) else ("div" if rate == 1.0 else "-")
                if 0.0 < rate < 1.0:
                    text += f" ({100 * rate:.0f} % div)"
                row.append(text)
            rows.append(row)
        blocks.append(Block("table", rows))
    return blocks


def _md_table(rows: list[list[str]]) -> str:
    esc = [[c.replace("|", "\\|") for c in r] for r in rows]
    lines = ["| " + " | ".join(esc[0]) + " |", "|" + "---|" * len(esc[0])]
    lines += ["| " + " | ".join(r) + " |" for r in esc[1:]]
    return "\n".join(lines)


def render_markdown(blocks: list[Block], report_dir: Path) -> str:
    out = []
    for b in blocks:
        if b.kind == "h1":
            out.append(f"# {b.content}")
        elif b.kind == "h2":
            out.append(f"## {b.content}")
        elif b.kind == "h3":
            out.append(f"### {b.content}")
        elif b.kind == "p":
            out.append(str(b.content))
        elif b.kind == "table":
            out.append(_md_table(b.content))
        elif b.kind == "image":
            caption, path = b.content
            out.append(f"![{caption}]({Path(path).relative_to(report_dir)})")
    return "\n\n".join(out) + "\n"


def render_html(blocks: list[Block]) -> str:
    body = []
    for b in blocks:
        if b.kind in ("h1", "h2", "h3"):
            body.append(f"<{b.kind}>{html.escape(str(b.content))}</{b.kind}>")
        elif b.kind == "p":
            body.append(f"<p>{html.escape(str(b.content))}</p>")
        elif b.kind == "table":
            head = "".join(f"<th>{html.escape(c)}</th>" for c in b.content[0])
            rows = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in b.content[1:])
            body.append(f"<table><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>")
        elif b.kind == "image":
            caption, path = b.content
            data = base64.b64encode(Path(path).read_bytes()).decode("ascii")
            body.append(
                f'<figure><img src="data:image/png;base64,{data}" alt="{html.escape(caption)}">'
                f"<figcaption>{html.escape(caption)}</figcaption></figure>"
            )
    style = (
        "body{font-family:sans-serif;max-width:1200px;margin:auto}table{border-collapse:collapse;font-size:12px}"
        "td,th{border:1px solid #ccc;padding:2px 6px;text-align:right}img{max-width:100%}"
    )
    head = f"<head><meta charset='utf-8'><style>{style}</style></head>"
    return f"<!DOCTYPE html><html>{head}<body>{''.join(body)}</body></html>\n"


def write_report(
    out_dir: Path, report_dir: Path | None = None, html: bool = False, max_random_plots: int = MAX_RANDOM_PLOTS
) -> list[Path]:
    """Write report.md (and report.html) with its plots; the paths written."""
    if not out_dir.is_dir():
        raise ValueError(f"{out_dir}: not a campaign directory")
    report_dir = report_dir or out_dir / "report"
    blocks = build_report(out_dir, report_dir, max_random_plots)
    md = report_dir / "report.md"
    md.write_text(render_markdown(blocks, report_dir), encoding="utf-8")
    paths = [md]
    if html:
        page = report_dir / "report.html"
        page.write_text(render_html(blocks), encoding="utf-8")
        paths.append(page)
    return paths
