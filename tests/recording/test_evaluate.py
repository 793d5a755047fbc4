"""iqv-metrics on recordings: equal to the offline engine, truncated files, several runs, errors."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("rclpy")

from iqv_metrics.evaluation import evaluate_cli
from iqv_metrics.evaluation.energy import energy_split
from iqv_metrics.evaluation.metrics import METRIC_KEYS, compute_metrics
from iqv_metrics.offline.engine import run
from iqv_vessel_sim import frames

from synth import short_scenario, write_run

REFERENCE_KEYS = set(METRIC_KEYS)


def _rel(a: float, b: float) -> float:
    return abs(a - b) / max(abs(b), 1e-300)


def _json(capsys, argv: list[str]) -> tuple[int, dict]:
    rc = evaluate_cli.main(argv)
    out = capsys.readouterr().out
    return rc, json.loads(out)


@pytest.mark.parametrize("convention", [frames.ENU, frames.NED])
def test_recorded_run_gives_the_engine_metrics(tmp_path: Path, capsys, convention: str) -> None:
    sc = short_scenario(duration=30.0)
    res = write_run(tmp_path / "run.mcap", sc, convention=convention)
    rc, out = _json(capsys, [str(tmp_path / "run.mcap"), "--json"])
    assert rc == 0
    assert REFERENCE_KEYS <= set(out)
    for k in METRIC_KEYS:
        assert _rel(out[k], res.metrics[k]) < 1e-9, (k, out[k], res.metrics[k])
    assert out["samples"] == sc.steps + 1 and out["tf"] == pytest.approx(sc.steps * sc.dt, abs=1e-12)
    assert out["reference_key"] == "sampled/sirene/linear/const"
    assert out["recording"]["complete"] and not out["recording"]["warnings"]
    limits = {e["signal"]: e for e in out["limits"]}
    assert limits["tau_u"]["peak"] == pytest.approx(max(abs(res.series["tau_u"])), rel=1e-12)
    e = energy_split(res.series, sc.vessel)
    assert out["energy"]["mean_J"]["KE"] == pytest.approx(res.metrics["Km"], rel=1e-9)
    assert out["energy"]["mean_J"]["E_zeta1"] == pytest.approx(e.means["E_zeta1"], rel=1e-9)
    assert abs(out["energy"]["mean_J"]["E_coupling_zeta"]) < 1e-9 * out["energy"]["mean_J"]["KE"]


def test_table_layout(tmp_path: Path, capsys) -> None:
    sc = short_scenario(duration=6.0)
    write_run(tmp_path / "run.mcap", sc)
    assert evaluate_cli.main([str(tmp_path / "run.mcap")]) == 0
    text = capsys.readouterr().out
    lines = text.splitlines()
    head = next(i for i, ln in enumerate(lines) if ln.startswith("Index"))
    rows = [ln.split()[:2] for ln in lines[head + 1 : head + 12]]
    assert rows == [
        ["MIA", "x_e^E"],
        ["MIA", "y_e^E"],
        ["MIA", "psi_e"],
        ["MIA", "x_e"],
        ["MIA", "y_e"],
        ["MIA", "u_e"],
        ["MIA", "r_e"],
        ["MIAC", "tau_u"],
        ["MIAC", "tau_r"],
        ["RMS", "||e||"],
        ["KE", "K_m"],
    ]
    assert "Limits" in text and "tau_u" in text and "1/2 N1 zeta1^2" in text


def test_truncated_and_unfinished_recordings_evaluate_over_what_they_hold(tmp_path: Path, capsys) -> None:
    sc = short_scenario(duration=30.0)
    full = tmp_path / "full.mcap"
    res = write_run(full, sc, chunk_size=16 * 1024)
    data = full.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2 + 777])
    unfinished = tmp_path / "unfinished.mcap"
    write_run(unfinished, sc, res, chunk_size=16 * 1024, finish=False)
    for path in (cut, unfinished):
        rc, out = _json(capsys, [str(path), "--json"])
        assert rc == evaluate_cli.EXIT_PARTIAL
        assert _json(capsys, [str(path), "--json", "--allow-partial"])[0] == 0
        assert not out["recording"]["complete"] and not out["complete"]
        assert out["coverage"]["expected"] == [0.0, pytest.approx(sc.steps * sc.dt)]
        if path is cut:
            assert out["coverage"]["tf"] < sc.duration and out["coverage"]["missing_samples"] > 0
        assert any("incomplete" in w for w in out["recording"]["warnings"])
        n = out["samples"]
        assert 2 < n <= sc.steps + 1
        prefix = {k: v[:n] for k, v in res.series.items()}
        expected = compute_metrics(prefix, sc.vessel)
        for k in METRIC_KEYS:
            assert _rel(out[k], expected[k]) < 1e-9, (path.name, k)
    # the text output warns on stderr and still prints the table
    assert evaluate_cli.main([str(cut)]) == evaluate_cli.EXIT_PARTIAL
    cap = capsys.readouterr()
    assert "warning" in cap.err and "incomplete" in cap.err and "MIAC" in cap.out and "PARTIAL" in cap.out


def test_several_recordings_side_by_side(tmp_path: Path, capsys) -> None:
    a = short_scenario(duration=6.0)
    b = short_scenario("kambara_linear_const", duration=6.0)
    ra = write_run(tmp_path / "a.mcap", a)
    rb = write_run(tmp_path / "b.mcap", b)
    rc, out = _json(capsys, [str(tmp_path / "a.mcap"), str(tmp_path / "b.mcap"), "--json"])
    assert rc == 0 and set(out) == {"sampled/sirene/linear/const", "sampled/kambara/linear/const"}
    assert _rel(out["sampled/kambara/linear/const"]["Km"], rb.metrics["Km"]) < 1e-9
    assert _rel(out["sampled/sirene/linear/const"]["Km"], ra.metrics["Km"]) < 1e-9
    # the same scenario twice: labels fall back to the file names
    write_run(tmp_path / "a2.mcap", a, ra)
    assert evaluate_cli.main([str(tmp_path / "a.mcap"), str(tmp_path / "a2.mcap")]) == 0
    text = capsys.readouterr().out
    header = next(ln for ln in text.splitlines() if ln.startswith("Index"))
    assert header.split()[-2:] == ["a", "a2"]


def test_csv_time_series(tmp_path: Path, capsys) -> None:
    sc = short_scenario(duration=3.0)
    res = write_run(tmp_path / "run.mcap", sc)
    assert evaluate_cli.main([str(tmp_path / "run.mcap"), "--csv", str(tmp_path / "s.csv")]) == 0
    with open(tmp_path / "s.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == sc.steps + 1
    assert float(rows[-1]["t"]) == pytest.approx(sc.steps * sc.dt)
    assert np.allclose([float(r["x_E"]) for r in rows], res.series["x_E"], rtol=0, atol=1e-12)
    assert "E_zeta1" in rows[0] and "KE" in rows[0]


def test_errors_and_divergence(tmp_path: Path, capsys) -> None:
    assert evaluate_cli.main([str(tmp_path / "missing.mcap")]) == 2
    assert "cannot read recording" in capsys.readouterr().err
    (tmp_path / "junk.mcap").write_text("junk")
    assert evaluate_cli.main([str(tmp_path / "junk.mcap")]) == 2
    assert "not an MCAP file" in capsys.readouterr().err

    sc = short_scenario(duration=3.0)
    res = run(sc)
    bad = dict(res.series)
    bad["x"] = bad["x"].copy()
    bad["x"][40:] = math.nan
    res.series.update(bad)
    write_run(tmp_path / "div.mcap", sc, res)
    assert evaluate_cli.main([str(tmp_path / "div.mcap")]) == 3
    assert "diverged at t = 1.2 s" in capsys.readouterr().out


def test_vessel_from_option_when_the_file_has_no_manifest(tmp_path: Path, capsys) -> None:
    from iqv_metrics.bag.reader import read_recording
    from iqv_metrics.bag.writer import Rosbag2McapWriter

    sc = short_scenario(duration=3.0)
    res = write_run(tmp_path / "run.mcap", sc)
    # copy the messages into a file without manifest
    rec = read_recording(tmp_path / "run.mcap")
    with Rosbag2McapWriter(tmp_path / "bare.mcap") as w:
        ids = {}
        for ch in rec.channels.values():
            ids[ch.id] = w.add_topic(ch.topic, rec.schemas[ch.schema_id].name)
        for m in rec.messages:
            w.write(ids[m.channel_id], m.data, m.log_time, m.publish_time, m.sequence)
    assert evaluate_cli.main([str(tmp_path / "bare.mcap")]) == 2
    assert "pass --vessel FILE" in capsys.readouterr().err
    rc, out = _json(capsys, [str(tmp_path / "bare.mcap"), "--vessel", "sirene.yaml", "--json"])
    assert rc == 0 and _rel(out["Km"], res.metrics["Km"]) < 1e-9


def test_recorded_scenario_with_the_sample_mean_is_evaluated_with_it(tmp_path: Path, capsys) -> None:
    """metrics.mean: sample in the recorded manifest: iqv-metrics takes the plain sample mean, as the engine."""
    sc = short_scenario(duration=20.0, **{"metrics.mean": "sample"})
    res = write_run(tmp_path / "run.mcap", sc)
    rc, out = _json(capsys, [str(tmp_path / "run.mcap"), "--json"])
    assert rc == 0
    for k in METRIC_KEYS:
        assert _rel(out[k], res.metrics[k]) < 1e-9, (k, out[k], res.metrics[k])
    trapezoid = run(short_scenario(duration=20.0))
    assert out["MIAC_tu"] > 1.05 * trapezoid.metrics["MIAC_tu"]  # the 32 kN command at t = 0 weighs a full sample


def test_after_scores_the_run_from_that_time_on(tmp_path: Path, capsys) -> None:
    """metrics.after in the recorded manifest, and --after: iqv-metrics scores as the engine does from t = after."""
    after: dict[str, Any] = {"metrics.after": 8.0}  # a dotted --set key
    sc = short_scenario(duration=20.0, **after)
    res = write_run(tmp_path / "run.mcap", sc)
    whole = run(short_scenario(duration=20.0))
    t, s = whole.series["t"], whole.series
    keep = t >= 8.0
    e2 = s["x_E"][keep] ** 2 + s["y_E"][keep] ** 2
    by_hand = math.sqrt(np.trapezoid(e2, t[keep]) / (t[keep][-1] - t[keep][0]))
    assert res.metrics["RMS_e"] == pytest.approx(by_hand, rel=1e-12)
    assert by_hand < 0.9 * whole.metrics["RMS_e"]  # the start from rest is left out
    rc, out = _json(capsys, [str(tmp_path / "run.mcap"), "--json"])
    assert rc == 0 and _rel(out["RMS_e"], by_hand) < 1e-9
    rc, out = _json(capsys, [str(tmp_path / "run.mcap"), "--json", "--after", "0"])
    assert rc == 0 and _rel(out["RMS_e"], whole.metrics["RMS_e"]) < 1e-9
    rc = evaluate_cli.main([str(tmp_path / "run.mcap"), "--after", "25"])
    assert rc == 2 and "metrics.after: 25 s leaves fewer than two samples" in capsys.readouterr().err
