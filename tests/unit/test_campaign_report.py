"""The campaign report's figures and HTML, on a small results table made here (no run needed).

The table: scenario {alpha, beta} x controller {iqv, cl}, paired over the controller,
8 replicates, random start_pose.x and plant_scale.m22. IQV's RMS ||e|| is CL's + 0.1 m
in every pair, its MIAC tau_u 2 N lower; every run of (beta, cl) diverged.
"""

from __future__ import annotations

from html.parser import HTMLParser
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from iqv_metrics.campaigns import figures
from iqv_metrics.campaigns.report import write_report
from iqv_metrics.campaigns.run import LIMIT_COLUMNS, METRIC_COLUMNS
from iqv_metrics.campaigns.table import Results, paired_differences
from iqv_metrics.campaigns.units import factor_label, factor_unit, metric_label

RUNS = 8
SCENARIOS = ("alpha", "beta")
CONTROLLERS = ("iqv", "cl")
CAMPAIGN_YAML = """
name: synthetic
description: a table made by the test, `code` in the description
base: kambara_cycloid_var.yaml
seed: 3
runs: 8
paired: [controller]
grid:
  scenario: [alpha.yaml, beta.yaml]
  controller:
    iqv: {type: iqv}
    cl: {type: cl}
random:
  start_pose: {box: {x: [-1, 1], y: [0, 0], psi: [0, 0]}}
  plant_scale: {params: [m22], dist: uniform, low: -0.2, high: 0.2}
"""


def write_table(out: Path) -> dict[str, np.ndarray]:
    """results.parquet and campaign.yaml as a campaign run writes them; the columns as numpy arrays."""
    rng = np.random.default_rng(7)
    rows: list[dict[str, Any]] = []
    draws = [(float(rng.uniform(-1, 1)), float(rng.uniform(0.8, 1.2))) for _ in range(RUNS)]  # shared by a pair
    base = [0.3 + 0.05 * k for k in range(RUNS)]
    for s, scenario in enumerate(SCENARIOS):
        for c, controller in enumerate(CONTROLLERS):
            cell = 2 * s + c
            for k in range(RUNS):
                row: dict[str, Any] = {c: float("nan") for c in METRIC_COLUMNS + LIMIT_COLUMNS}
                rms = base[k] + s + (0.1 if controller == "iqv" else 0.0)
                row.update(
                    index=cell * RUNS + k,
                    cell=cell,
                    replicate=k,
                    scenario=scenario,
                    controller=controller,
                    **{"start_pose.x": draws[k][0], "plant_scale.m22": draws[k][1]},
                    RMS_e=rms,
                    MIAC_tu=50.0 + k - (2.0 if controller == "iqv" else 0.0),
                    MIAC_tr=1.0 + 0.1 * k,
                    Km=20.0 + k,
                    diverged_at=120.0 if (scenario, controller) == ("beta", "cl") else None,
                    wall_time=0.01,
                    error="",
                    command=f"iqv-campaign expand synthetic.yaml --index {cell * RUNS + k}",
                )
                rows.append(row)
    out.mkdir(parents=True)
    pq.write_table(pa.Table.from_pylist(rows), out / "results.parquet")
    (out / "campaign.yaml").write_text(CAMPAIGN_YAML)
    return {k: np.array([r[k] for r in rows], dtype=object) for k in rows[0]}


@pytest.fixture(scope="module")
def table_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("campaign") / "out"
    write_table(out)
    return out


def test_units_come_from_the_declarations() -> None:
    # the scenario schema's fields (docs/configuration.md lists the same units)
    assert factor_unit("dt") == "s"
    assert factor_unit("controller.W") == ""  # declared "1": dimensionless
    assert factor_label("controller.W") == "controller.W (-)"
    assert factor_unit("controller.gains.k_px") == "1/s^2"  # a CL gain
    assert factor_unit("controller.gains.k_psi") == "rad/s"  # an IQV gain
    assert factor_unit("trajectory.radius") == "m"
    assert factor_unit("current.V_x") == "m/s"
    assert factor_unit("metrics.after") == "s"
    # the campaign's own random factors
    assert factor_label("start_pose.psi") == "start_pose.psi (rad)"
    assert factor_unit("current.speed") == "m/s"
    assert factor_unit("plant_scale.m22") == "plant / vessel file"
    # categories and unknown keys carry none (and say nothing false)
    assert factor_label("controller") == "controller"
    assert factor_label("scenario") == "scenario"
    assert factor_unit("controller.type") is None
    assert factor_unit("no.such.key") is None
    assert metric_label("RMS_e") == "RMS ||e|| (m)"
    assert metric_label("peak_tau_r") == "peak |tau_r| (N m)"
    assert metric_label("time_above_u") == "time above u limit (s)"


def test_categorical_factor_gets_boxes_not_lines(table_dir: Path) -> None:
    res = Results(table_dir)
    fig = figures.metric_vs_factor(res, "controller")
    try:
        for ax in fig.axes:
            # nothing drawn from one category to the next: every line stays within one category's slot
            for line in ax.lines:
                x = np.asarray(line.get_xdata(), dtype=float)
                assert np.ptp(x) < 0.8, line
            assert not ax.collections  # no percentile band between categories
            # one box per controller and scenario (the other grid factor, side by side), none for
            # (beta, cl) whose runs all diverged
            centres = sorted(round(float(np.mean(p.get_path().get_extents().intervalx)), 2) for p in ax.patches)
            assert centres == [-0.2, 0.2, 0.8]
            assert [t.get_text() for t in ax.get_xticklabels()] == list(CONTROLLERS)
            assert ax.get_xlabel() == "controller"
        assert fig.axes[0].get_ylabel() == "RMS ||e|| (m)"
        assert fig.axes[1].get_ylabel() == "MIAC tau_u (N)"
        legend = fig.axes[0].get_legend()
        assert legend.get_title().get_text() == "scenario"
        assert sorted(t.get_text() for t in legend.get_texts()) == sorted(SCENARIOS)
    finally:
        figures._plt().close(fig)


def test_ordered_factor_gets_a_median_line_with_units(table_dir: Path) -> None:
    res = Results(table_dir)
    fig = figures.metric_vs_factor(res, "start_pose.x")
    try:
        ax = fig.axes[0]
        assert ax.get_xlabel() == "start_pose.x (m)"
        assert ax.get_ylabel() == "RMS ||e|| (m)"
        assert any(len(line.get_xdata()) > 2 for line in ax.lines)  # the median over the quantile bins
    finally:
        figures._plt().close(fig)
    fig = figures.metric_vs_factor(res, "plant_scale.m22")
    try:
        assert fig.axes[0].get_xlabel() == "plant_scale.m22 (plant / vessel file)"
    finally:
        figures._plt().close(fig)


def test_paired_figure_says_which_sign_favours_which_controller(table_dir: Path) -> None:
    res = Results(table_dir)
    diffs = paired_differences(res)
    fig = figures.paired(diffs, [None] * len(diffs))
    try:
        by_title = {ax.get_xlabel().split(": ", 1)[1].split(",")[0]: ax for ax in fig.axes}
        rms = by_title["RMS ||e|| (m)"]
        assert rms.get_title() == "< 0: iqv better    > 0: cl better"
        assert rms.get_xlabel().startswith("iqv - cl: RMS ||e|| (m)")
        assert by_title["KE K_m (J)"].get_title() == "< 0: iqv lower    > 0: cl lower"  # energy is not ranked
        # the median marker sits where the table's numbers put it: iqv - cl = +0.1 m (cl better)
        medians = [line for line in rms.lines if line.get_marker() == "D"]
        assert [float(m.get_xdata()[0]) for m in medians] == pytest.approx([0.1])  # alpha; (beta, cl) all diverged
        assert [t.get_text() for t in rms.get_yticklabels()] == ["scenario=alpha", "scenario=beta"]
        lo, hi = rms.get_xlim()
        assert lo < 0.0 < 0.1 < hi  # zero and the median in view
        miac = by_title["MIAC tau_u (N)"]
        assert [float(m.get_xdata()[0]) for m in miac.lines if m.get_marker() == "D"] == pytest.approx([-2.0])
    finally:
        figures._plt().close(fig)


def test_divergence_map_text_reads_on_its_cell(table_dir: Path) -> None:
    res = Results(table_dir)
    fig = figures.divergence_map(res, "controller", "scenario")
    try:
        ax = fig.axes[0]
        texts = {(round(t.get_position()[0]), round(t.get_position()[1])): t for t in ax.texts}
        full = texts[(1, 1)]  # (cl, beta): every run diverged, the darkest red
        assert full.get_text().startswith("100 %") and full.get_color() == "white"
        empty = texts[(0, 0)]  # (iqv, alpha): none, the palest
        assert empty.get_text().startswith("0 %") and empty.get_color() == "black"
        assert ax.get_xlabel() == "controller" and ax.get_ylabel() == "scenario"
        assert fig.axes[1].get_ylabel() == "runs that diverged (%)"  # the colour bar
    finally:
        figures._plt().close(fig)
    fig = figures.divergence_map(res, "start_pose.x", "plant_scale.m22")
    try:
        assert fig.axes[0].get_xlabel() == "start_pose.x (m), sextile bins"
    finally:
        figures._plt().close(fig)


class _Tags(HTMLParser):
    """Open/close balance of the non-void elements and the text of each heading."""

    VOID = {"meta", "img", "br", "hr", "link", "input"}

    def __init__(self) -> None:
        super().__init__()
        self.stack: list[str] = []
        self.headings: list[str] = []
        self.code_in_heading = 0
        self.errors: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        if tag == "code" and self.stack and self.stack[-1] in ("h1", "h2", "h3"):
            self.code_in_heading += 1
        if tag in ("h1", "h2", "h3"):
            self.headings.append("")
        if tag not in self.VOID:
            self.stack.append(tag)

    def handle_endtag(self, tag: str) -> None:
        if not self.stack or self.stack[-1] != tag:
            self.errors.append(f"</{tag}> closes {self.stack[-1] if self.stack else 'nothing'}")
        else:
            self.stack.pop()

    def handle_data(self, data: str) -> None:
        if any(t in ("h1", "h2", "h3") for t in self.stack):
            self.headings[-1] += data


def test_report_markdown_and_html(table_dir: Path, tmp_path: Path) -> None:
    paths = write_report(table_dir, tmp_path / "rep", html=True, max_random_plots=0)
    assert [p.name for p in paths] == ["report.md", "report.html"]
    md = (tmp_path / "rep" / "report.md").read_text()
    # the paired table: iqv - cl of RMS ||e|| is +0.1 in every pair of alpha; "a lower" in none
    assert "| iqv - cl | scenario=alpha | RMS_e | 8 / 8 | 0.1 |" in md
    row = next(line for line in md.splitlines() if line.startswith("| iqv - cl | scenario=alpha | RMS_e |"))
    assert row.split(" | ")[6] == "0 %"
    row = next(line for line in md.splitlines() if line.startswith("| iqv - cl | scenario=alpha | MIAC_tu |"))
    assert row.split(" | ")[4] == "-2" and row.split(" | ")[6] == "100 %"
    assert "| iqv - cl | scenario=beta | RMS_e | 0 / 8 |" in md  # every cl run of beta diverged
    for name in ("vs_scenario.png", "vs_controller.png", "boxes.png", "divergence_map.png", "paired.png"):
        assert (tmp_path / "rep" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
        assert f"]({name})" in md
    assert "metrics vs controller (boxes p25-p75, line the median, whiskers p5-p95)" in md

    page = (tmp_path / "rep" / "report.html").read_text()
    body = page.split("<body>", 1)[1]
    assert "`" not in body, "a Markdown code span left as literal backticks"
    assert "<code>kambara_cycloid_var.yaml</code>" in body and "<code>code</code> in the description" in body
    assert page.startswith("<!DOCTYPE html>") and '<html lang="en">' in page
    assert "<title>Campaign synthetic</title>" in page
    assert body.count('src="data:image/png;base64,') == md.count("](") == 5  # every figure embedded
    tags = _Tags()
    tags.feed(page)
    assert not tags.errors and not tags.stack
    assert "RMS ||e|| (m) (RMS_e)" in tags.headings  # the heading's text, code without backticks
    assert tags.code_in_heading == 4  # one per metric of the table (the appendix)


def test_html_links_or_embeds_its_images(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from iqv_metrics.campaigns import cli
    from iqv_metrics.campaigns.report import Block, render_html

    png = tmp_path / "sub" / "fig.png"
    png.parent.mkdir()
    png.write_bytes(b"\x89PNG\r\n\x1a\n-not-really-")
    blocks = [Block("h1", "Campaign x"), Block("image", ("a <caption> with `code`", png))]
    linked = render_html(blocks, tmp_path)
    assert '<img src="sub/fig.png" alt="a &lt;caption&gt; with code">' in linked
    assert "<figcaption>a &lt;caption&gt; with <code>code</code></figcaption>" in linked
    embedded = render_html(blocks)
    assert 'src="data:image/png;base64,iVBORw0KGgotbm90LXJlYWxseS0="' in embedded
    assert cli.main(["report", str(tmp_path), "--link-images"]) == 2
    assert "--link-images: only with --html" in capsys.readouterr().err


def test_one_categorical_grid_factor_has_no_second_box_figure(tmp_path: Path) -> None:
    """With the scenario the only grid factor, its plot already holds a box per cell: no boxes.png."""
    out = tmp_path / "out"
    write_table(out)
    spec = (out / "campaign.yaml").read_text()
    (out / "campaign.yaml").write_text(spec.replace("paired: [controller]\n", "").replace("  controller:\n", "  _x:\n"))
    res = Results(out)
    assert res.grid == ["scenario"] and not res.paired
    from iqv_metrics.campaigns.report import _cell_boxes

    assert _cell_boxes(res, tmp_path / "rep") == []


def test_paired_figure_names_numeric_values_by_their_factor() -> None:
    from iqv_metrics.campaigns.table import PairedDiff

    d = PairedDiff("controller.W", "0.1", "0.3", "all runs", "RMS_e", np.array([-0.02, -0.01, -0.015]), 3, 0, 0)
    fig = figures.paired([d], [(-0.02, -0.01)])
    try:
        ax = fig.axes[0]
        assert ax.get_title() == "< 0: controller.W=0.1 better    > 0: controller.W=0.3 better"
        assert ax.get_xlabel() == "controller.W=0.1 - controller.W=0.3: RMS ||e|| (m)"
    finally:
        figures._plt().close(fig)
