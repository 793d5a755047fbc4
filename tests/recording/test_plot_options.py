"""iqv-metrics --plot for a paper: --no-title drops the provenance line, --equal-aspect draws the path at true scale."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from iqv_metrics.evaluation import evaluate_cli
from iqv_metrics.evaluation.plots import PANELS, PlotRun, overview, path_figure
from iqv_metrics.offline.engine import run

from synth import short_scenario, write_run

STEMS = [name for name, _, _ in PANELS] + ["overview"]


def _svg_texts(path: Path) -> list[str]:
    """Every text of an SVG written with svg.fonttype none (text kept as text)."""
    root = ET.parse(path).getroot()
    return ["".join(el.itertext()) for el in root.iter() if el.tag.endswith("text")]


def _size_in(path: Path) -> tuple[float, float]:
    root = ET.parse(path).getroot()
    return (
        float(root.get("width", "0").removesuffix("pt")) / 72.0,
        float(root.get("height", "0").removesuffix("pt")) / 72.0,
    )


def _cycloid_run() -> PlotRun:
    """A cycloid for 60 s: about 36 m along x and 6 m across, longer than 4:1."""
    sc = short_scenario("kambara_cycloid_const", duration=60.0)
    return PlotRun("cycloid", run(sc).series, sc.vessel.limits)


def test_path_figure_true_scale_on_request() -> None:
    import matplotlib.pyplot as plt

    runs = [_cycloid_run()]
    fig = path_figure(runs)
    try:
        ax = fig.axes[0]
        assert ax.get_aspect() == "auto"  # 6:1: stretched by default, and the title says so
        assert ax.get_title() == "(a) desired and realised path (axes not to the same scale)"
    finally:
        plt.close(fig)
    fig = path_figure(runs, equal_aspect=True)
    try:
        ax = fig.axes[0]
        assert ax.get_aspect() == 1.0 and ax.get_title() == "(a) desired and realised path"
        width, height = fig.get_size_inches()
        assert width == pytest.approx(9.0) and height < 0.6 * width  # as flat as the path, not a square
    finally:
        plt.close(fig)
    fig = overview(runs, title=None, equal_aspect=True)
    try:
        assert fig.get_suptitle() == "" and fig.axes[0].get_aspect() == 1.0
    finally:
        plt.close(fig)


def test_plot_options_need_plot(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    some = str(tmp_path / "run.mcap")  # refused before any recording is read
    assert evaluate_cli.main([some, "--no-title"]) == 2
    assert "--no-title shapes the figures: it needs --plot DIR" in capsys.readouterr().err
    assert evaluate_cli.main([some, "--equal-aspect"]) == 2
    assert "--equal-aspect shapes the figures: it needs --plot DIR" in capsys.readouterr().err


@pytest.mark.full  # 36 figures through matplotlib
@pytest.mark.timeout(300)
def test_cli_no_title_and_equal_aspect(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rec = tmp_path / "cycloid.mcap"
    write_run(rec, short_scenario("kambara_cycloid_const", duration=60.0))
    assert evaluate_cli.main([str(rec), "--plot", str(tmp_path / "default"), "--quiet"]) == 0
    for stem in STEMS:  # the provenance line: "<label>: <file> (size, messages, complete)"
        titles = [t for t in _svg_texts(tmp_path / "default" / f"{stem}.svg") if f"{rec} (" in t]
        assert len(titles) == 1, stem
    assert "(a) desired and realised path (axes not to the same scale)" in _svg_texts(
        tmp_path / "default" / "fig_a_path.svg"
    )
    argv = [str(rec), "--plot", str(tmp_path / "paper"), "--no-title", "--equal-aspect", "--quiet"]
    assert evaluate_cli.main(argv) == 0
    for stem in STEMS:
        texts = _svg_texts(tmp_path / "paper" / f"{stem}.svg")
        assert not [t for t in texts if str(rec) in t], stem
        assert texts, stem  # the panels' own labels are still there
    texts = _svg_texts(tmp_path / "paper" / "fig_a_path.svg")
    assert "(a) desired and realised path" in texts and "x [m] (north)" in texts
    width, height = _size_in(tmp_path / "paper" / "fig_a_path.svg")
    assert width == pytest.approx(9.0) and height < 0.6 * width
    capsys.readouterr()
