"""A campaign's results table as the report reads it: columns, cells, strata, bins, paired differences.

``Results`` holds the table of DIR (``results.parquet``, or the parts of an unfinished
campaign) as numpy columns with the factors named in ``DIR/campaign.yaml``; the
statistics (percentiles, Spearman rank correlation, a percentile bootstrap of the
median) are plain functions of arrays. The report (``campaigns.report``) and its
figures (``campaigns.figures``) read it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from iqv_metrics.campaigns.run import LIMIT_COLUMNS, METRIC_COLUMNS, load_results
from iqv_vessel_sim.validation import load_yaml_mapping

PLOT_METRICS = ("RMS_e", "MIAC_tu", "MIAC_tr", "Km")
STAT_NAMES = ("mean", "std", "p5", "p50", "p95", "max")
BOOTSTRAP_SAMPLES = 2000
RANDOM_BINS = 8


def lower_is_better(metric: str) -> bool:
    """Whether a smaller value of the metric is the better run: the errors (MIA, RMS) and the effort (MIAC).

    The mean kinetic energy K_m and the limit columns are reported, not ranked."""
    return metric.startswith(("MIA", "RMS"))


def fmt(x: float) -> str:
    """A number for a table cell: 4 significant digits, scientific beyond 1e5 or below 1e-3, '-' if not finite."""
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
            label = ", ".join(f"{k}={value_label(self.cols[k][first])}" for k in self.grid) or "all runs"
            out.append((cell, label, mask))
        return out


def value_label(v: Any) -> str:
    return fmt(v) if isinstance(v, float) else str(v)


def is_numeric(col: np.ndarray) -> bool:
    return col.dtype != object


def strata_of(res: Results, factor: str) -> list[tuple[str, np.ndarray]]:
    """One curve per value of the other grid factors (when there are at most 8), else one for all runs."""
    others = [g for g in res.grid if g != factor]
    if not others:
        return [("", np.ones(res.n, dtype=bool))]
    keys = [tuple(res.cols[g][i] for g in others) for i in range(res.n)]
    combos = list(dict.fromkeys(keys))
    if len(combos) > 8:
        return [("all cells", np.ones(res.n, dtype=bool))]
    return [(", ".join(value_label(v) for v in combo), np.array([k == combo for k in keys])) for combo in combos]


def factor_bins(res: Results, factor: str) -> tuple[list[str], np.ndarray]:
    """(bin labels, bin index per run) of a factor: grid values as they are, random ones in quantile bins."""
    x = res.cols[factor]
    if factor in res.grid or not is_numeric(x):
        values = list(dict.fromkeys(x.tolist()))
        return [value_label(v) for v in values], np.array([values.index(v) for v in x.tolist()])
    edges = np.unique(np.quantile(x[np.isfinite(x)], np.linspace(0, 1, 7)))
    idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, len(edges) - 2)
    return [f"{fmt(lo)}..{fmt(hi)}" for lo, hi in zip(edges[:-1], edges[1:], strict=True)], idx


def divergence_factors(res: Results) -> list[str]:
    """The two factors along which the divergence rate varies most (grid factors first on ties)."""
    candidates = [f for f in res.grid + res.random if len(np.unique(res.cols[f])) > 1]
    scored = []
    for f in candidates:
        labels, idx = factor_bins(res, f)
        rates = [res.diverged[idx == b].mean() for b in range(len(labels)) if (idx == b).any()]
        scored.append((-(max(rates) - min(rates)) if rates else 0.0, 0 if f in res.grid else 1, f))
    return [f for *_, f in sorted(scored)[:2]]


@dataclass
class PairedDiff:
    """The per-pair differences of one metric between the two values a and b of a paired grid factor."""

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
            label = ", ".join(f"{g}={value_label(v)}" for g, v in zip(others, stratum, strict=True)) or "all runs"
            for m in PLOT_METRICS:
                if m not in res.metrics:
                    continue
                d = res.cols[m][ia] - res.cols[m][ib]
                keep = ~fa & ~fb & np.isfinite(d)
                out.append(
                    PairedDiff(
                        factor,
                        value_label(values[0]),
                        value_label(values[1]),
                        label,
                        m,
                        d[keep],
                        len(pairs),
                        int((fa & ~fb).sum()),
                        int((fb & ~fa).sum()),
                    )
                )
    return out
