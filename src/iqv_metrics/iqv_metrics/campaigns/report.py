"""iqv-campaign report: statistics and plots of a campaign's results table.

Per grid cell: the divergence rate and mean / std / p5 / p50 / p95 / max of every
metric (over the runs that did not diverge or raise). Plots (``campaigns.figures``):
each metric against each factor (box plots for a categorical factor, percentile bands
for an ordered one), box plots per grid cell, the divergence rate over two factors, and
for a paired campaign the per-run difference between the two values of each two-valued
paired grid factor (e.g. IQV - CL) with its median and a bootstrap 95 % interval of the
median, the sign that favours each value named on the figure.

The report is built once as blocks (headings, text, tables, images) and rendered to
Markdown and, with --html, to one self-contained HTML file (images embedded; `code`
spans become <code>). Everything is read from DIR: results, campaign.yaml, meta.json.
"""

from __future__ import annotations

import base64
import html
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from iqv_metrics.campaigns import figures
from iqv_metrics.campaigns.table import (
    BOOTSTRAP_SAMPLES,
    PLOT_METRICS,
    RANDOM_BINS,
    STAT_NAMES,
    Results,
    bootstrap_median_ci,
    divergence_factors,
    fmt,
    is_numeric,
    paired_differences,
    spearman,
    stats,
    value_label,
)
from iqv_metrics.campaigns.units import metric_label

__all__ = ["bootstrap_median_ci", "build_report", "spearman", "stats", "write_report"]

#: Random factors plotted (those most rank-correlated with RMS ||e|| or divergence); all are in the table.
MAX_RANDOM_PLOTS = 6
BOX_CAPTION = "boxes p25-p75, line the median, whiskers p5-p95"


@dataclass
class Block:
    kind: str  # "h2", "h3", "p", "table", "image"
    content: Any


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
                fmt(s["p50"]),
                fmt(s["p95"]),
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
            rows.append([f, fmt(r_div)] + [fmt(v) for v in r_m])
        blocks.append(Block("table", rows))
        varying = sorted(varying, key=lambda f: -score[f])[:max_random_plots]

    blocks.append(Block("h2", "Plots"))
    blocks += _factor_plots(res, [g for g in res.grid if len(np.unique(res.cols[g])) > 1] + varying, report_dir)
    blocks += _cell_boxes(res, report_dir)
    factors = divergence_factors(res)
    if div and len(factors) == 2:
        path = figures.save(figures.divergence_map(res, factors[0], factors[1]), report_dir / "divergence_map.png")
        blocks.append(
            Block("image", (f"share of runs that diverged over {factors[0]} and {factors[1]} (grey: no runs)", path))
        )
    elif not div:
        blocks.append(Block("p", "No run diverged: no divergence map."))

    blocks += _paired_blocks(res, report_dir)

    blocks.append(Block("h2", "Appendix: every metric per grid cell"))
    for m in res.metrics:
        blocks.append(Block("h3", metric_label(m) + f" (`{m}`)"))
        rows = [["cell", "n", *STAT_NAMES]]
        for _, label, mask in res.cells():
            ok = mask & ~res.diverged & ~res.raised & np.isfinite(res.cols[m])
            s = stats(res.cols[m][ok])
            rows.append([label, str(int(ok.sum()))] + [fmt(s[k]) for k in STAT_NAMES])
        blocks.append(Block("table", rows))

    if err:
        blocks.append(Block("h2", "Runs that raised"))
        rows = [["index", "error", "reproduce"]]
        for i in np.flatnonzero(res.raised)[:20]:
            rows.append([str(int(res.cols["index"][i])), res.cols["error"][i], f"`{res.cols['command'][i]}`"])
        blocks.append(Block("table", rows))
    return blocks


def _paired_blocks(res: Results, report_dir: Path) -> list[Block]:
    """The paired differences: their table (median, bootstrap interval, who is lower, divergences) and figure."""
    blocks: list[Block] = []
    diffs = paired_differences(res)
    if not diffs:
        return blocks
    blocks.append(Block("h2", "Paired differences"))
    blocks.append(
        Block(
            "p",
            (
                "Each pair: two runs with identical random draws that differ only in the named grid factor. "
                "Median of the difference and a percentile bootstrap 95 % interval of the median "
                f"({BOOTSTRAP_SAMPLES} resamples); 'a lower' counts the pairs in which a has the smaller value, "
                "the better one for the errors (RMS, MIA) and the effort (MIAC); K_m, the mean kinetic "
                "energy, is compared, not ranked. Pairs where either run diverged are left out of the "
                "statistics and counted."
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
            "a lower",
            "only a diverged",
            "only b diverged",
        ]
    ]
    cis = [bootstrap_median_ci(d.diffs, seed=k) if len(d.diffs) else None for k, d in enumerate(diffs)]
    for d, interval in zip(diffs, cis, strict=True):
        if interval is not None:
            lo, hi = interval
            med, ci, better = (
                fmt(float(np.median(d.diffs))),
                f"[{fmt(lo)}, {fmt(hi)}]",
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
    path = figures.save(figures.paired(diffs, cis), report_dir / "paired.png")
    blocks.append(
        Block(
            "image",
            (
                "paired differences a - b, one dot per pair; box p25-p75, diamond the median, black bar its "
                "95 % interval, red dashed zero; each panel's title says which sign favours which value",
                path,
            ),
        )
    )

    return blocks


def _cell_boxes(res: Results, report_dir: Path) -> list[Block]:
    """Box plots per grid cell, unless the factor plots show the same boxes or a cell holds one run."""
    cells = res.cells()
    if len(cells) < 2:
        return []
    if len(res.grid) == 1 and not is_numeric(res.cols[res.grid[0]]):
        return []  # one categorical grid factor: its plot above has a box per cell
    if any(int(mask.sum()) < 2 for _, _, mask in cells):
        return [Block("p", "One run per grid cell: no box plots per cell (the tables give each cell's values).")]
    path = figures.save(figures.cell_boxes(res), report_dir / "boxes.png")
    return [Block("image", (f"the main metrics per grid cell ({BOX_CAPTION})", path))]


def _factor_plots(res: Results, factors: list[str], report_dir: Path) -> list[Block]:
    """The main metrics against each factor: box plots over categories, percentile bands over ordered values."""
    blocks = []
    for factor in factors:
        path = figures.save(figures.metric_vs_factor(res, factor), report_dir / f"vs_{factor.replace('.', '_')}.png")
        if not is_numeric(res.cols[factor]):
            what = BOX_CAPTION
        elif factor in res.grid:
            what = "median, p25-p75 and p5-p95 bands"
        else:
            what = f"median, p25-p75 and p5-p95 bands over {RANDOM_BINS} quantile bins"
        blocks.append(Block("image", (f"metrics vs {factor} ({what})", path)))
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
        rows = [[f"{metric_label(m)}: {fa} \\ {fb}"] + [value_label(v) for v in vb]]
        for a in va:
            row = [value_label(a)]
            for b in vb:
                cell = (res.cols[fa] == a) & (res.cols[fb] == b)
                vals = res.cols[m][cell & ok]
                rate = res.diverged[cell].mean() if cell.any() else float("nan")
                text = fmt(float(np.median(vals))) if len(vals) else ("div" if rate == 1.0 else "-")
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


#: A Markdown code span (the report's only inline markup).
_CODE_SPAN = re.compile(r"`([^`]+)`")


def inline_html(text: str) -> str:
    """Text for HTML: escaped, and each `code` span of the Markdown as <code>."""
    out, pos = [], 0
    for m in _CODE_SPAN.finditer(text):
        out.append(html.escape(text[pos : m.start()]))
        out.append(f"<code>{html.escape(m.group(1))}</code>")
        pos = m.end()
    out.append(html.escape(text[pos:]))
    return "".join(out)


def _slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-") or "section"


def render_html(blocks: list[Block], report_dir: Path | None = None) -> str:
    """One HTML5 page: the blocks in order, images embedded as data URIs (self-contained), or with
    ``report_dir`` linked by their path relative to it (the page then needs the PNG files beside it)."""
    body = []
    ids: set[str] = set()
    for b in blocks:
        if b.kind in ("h1", "h2", "h3"):
            anchor = _slug(str(b.content))
            while anchor in ids:
                anchor += "-"
            ids.add(anchor)
            body.append(f'<{b.kind} id="{anchor}">{inline_html(str(b.content))}</{b.kind}>')
        elif b.kind == "p":
            body.append(f"<p>{inline_html(str(b.content))}</p>")
        elif b.kind == "table":
            head = "".join(f"<th>{inline_html(c)}</th>" for c in b.content[0])
            rows = "".join("<tr>" + "".join(f"<td>{inline_html(c)}</td>" for c in r) + "</tr>" for r in b.content[1:])
            body.append(f"<table><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>")
        elif b.kind == "image":
            caption, path = b.content
            if report_dir is None:
                src = "data:image/png;base64," + base64.b64encode(Path(path).read_bytes()).decode("ascii")
            else:
                src = html.escape(Path(path).relative_to(report_dir).as_posix())
            body.append(
                f'<figure><img src="{src}" alt="{html.escape(caption.replace("`", ""))}">'
                f"<figcaption>{inline_html(caption)}</figcaption></figure>"
            )
    style = (
        "body{font-family:sans-serif;max-width:1200px;margin:auto;padding:0 1em;line-height:1.4}"
        "table{border-collapse:collapse;font-size:12px;margin:0.5em 0 1em}"
        "td,th{border:1px solid #ccc;padding:2px 6px;text-align:right}"
        "th{background:#f2f2f2}td:first-child,th:first-child{text-align:left}"
        "code{font-family:monospace;background:#f4f4f4;padding:0 2px}"
        "figure{margin:1em 0}img{max-width:100%}figcaption{font-size:13px;color:#444}"
    )
    title = next((str(b.content) for b in blocks if b.kind == "h1"), "Campaign report")
    head = (
        '<head><meta charset="utf-8"><meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>{html.escape(title)}</title><style>{style}</style></head>"
    )
    return f'<!DOCTYPE html>\n<html lang="en">{head}<body>{"".join(body)}</body></html>\n'


def write_report(
    out_dir: Path,
    report_dir: Path | None = None,
    html: bool = False,
    max_random_plots: int = MAX_RANDOM_PLOTS,
    link_images: bool = False,
) -> list[Path]:
    """Write report.md (and report.html, its images embedded or with ``link_images`` linked) with its plots;
    the paths written."""
    if not out_dir.is_dir():
        raise ValueError(f"{out_dir}: not a campaign directory")
    report_dir = report_dir or out_dir / "report"
    blocks = build_report(out_dir, report_dir, max_random_plots)
    md = report_dir / "report.md"
    md.write_text(render_markdown(blocks, report_dir), encoding="utf-8")
    paths = [md]
    if html:
        page = report_dir / "report.html"
        page.write_text(render_html(blocks, report_dir if link_images else None), encoding="utf-8")
        paths.append(page)
    return paths
