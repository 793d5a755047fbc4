"""The figure set: every panel written as PNG and SVG, one run and several overlaid."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("rclpy")

from iqv_metrics.evaluation import evaluate_cli
from iqv_metrics.evaluation.plots import PANELS, robust_limits

from synth import short_scenario, write_run

STEMS = [name for name, _, _ in PANELS] + ["overview"]


def _check_files(d: Path) -> None:
    for stem in STEMS:
        png = d / f"{stem}.png"
        svg = d / f"{stem}.svg"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", png
        assert png.stat().st_size > 10_000, png  # not an empty canvas
        root = ET.parse(svg).getroot()
        assert root.tag.endswith("svg")


@pytest.mark.full  # 36 figures through matplotlib; test_cl.py draws the overlay set in the default tier
@pytest.mark.timeout(300)  # 36 figures through matplotlib
def test_plots_one_and_several_runs(tmp_path: Path, capsys) -> None:
    a = short_scenario(duration=12.0)
    gains: dict[str, Any] = {"controller.gains.k_x": 10.0}
    b = short_scenario(duration=12.0, **gains)
    write_run(tmp_path / "a.mcap", a)
    write_run(tmp_path / "b.mcap", b)
    assert evaluate_cli.main([str(tmp_path / "a.mcap"), "--plot", str(tmp_path / "one")]) == 0
    _check_files(tmp_path / "one")
    assert evaluate_cli.main([str(tmp_path / "a.mcap"), str(tmp_path / "b.mcap"), "--plot", str(tmp_path / "two")]) == 0
    _check_files(tmp_path / "two")
    svg = (tmp_path / "two" / "fig_a_path.svg").read_text()
    assert "(a) desired and realised path" in svg and "x [m] (north)" in svg
    # both runs are labelled in the overlay (same scenario key: the file names are the labels)
    assert "(a)" in svg and "(b)" in svg
    assert "plots: " in capsys.readouterr().out


def test_robust_limits_clip_only_a_dominating_transient() -> None:
    t = np.linspace(0, 100, 1001)
    decaying = 100 * np.exp(-t / 5) + 0.5
    lim, peak = robust_limits([decaying])
    assert lim is not None and lim[1] < 5 and peak == pytest.approx(100.5)
    lim, _ = robust_limits([np.sin(t)])
    assert lim is None
    lim, _ = robust_limits([decaying], extra=[500.0, -500.0])  # limit lines keep their place
    assert lim is None
