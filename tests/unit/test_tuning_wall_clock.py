"""iqv-tune --check-wall-clock, the parts that need no node set: the rank correlations against values
computed by hand, the held-out runs it scores (the very runs and cost of iqv-tune's held-out check),
the ideal loop, the spread of the wall-clock runs, a failed run, and the errors of its options.
The measurement itself (nodes on the wall clock): tests/e2e/test_wall_clock_ranking.py (full tier)."""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml

from iqv_metrics.nodeset import cli as experiment_cli
from iqv_metrics.tuning import cli as tuning_cli
from iqv_metrics.tuning import gains_file, objective, wall_clock, wall_clock_report
from iqv_metrics.tuning import spec as tuning_spec
from iqv_metrics.tuning.ranking import exact_spearman_p, rank_agreement, ranks

ROOT = Path(__file__).resolve().parents[2]
TUNING = ROOT / "config/tuning/catamaran_iqv.yaml"
SHIPPED = yaml.safe_load((ROOT / "config/gains/catamaran_iqv_shipped.yaml").read_text())


# ------------------------------------------------------------------ rank correlations, by hand
def test_rank_agreement_without_ties_matches_the_hand_computation() -> None:
    # ranks differ by d = (1, -1, 1, -1, 0): rho = 1 - 6 * 4 / (5 * 24) = 0.8; of the 10 pairs, (1, 2) and
    # (3, 4) are discordant: tau = (8 - 2) / 10 = 0.6. Exact two-sided p over the 120 pairings: rho >= 0.8
    # needs sum d^2 <= 4 (the identity, 4 adjacent swaps, 3 pairs of disjoint adjacent swaps: 8), and as
    # many reach rho <= -0.8: p = 16/120; |tau| >= 0.6 is <= 2 or >= 8 inversions: (1 + 4 + 9) * 2 = 28.
    a = rank_agreement([1.0, 2.0, 3.0, 4.0, 5.0], [2.0, 1.0, 4.0, 3.0, 5.0])
    assert a.n == 5
    assert a.rho == pytest.approx(0.8, abs=1e-12)
    assert a.rho_p == pytest.approx(16 / 120, abs=1e-12)
    assert a.tau == pytest.approx(0.6, abs=1e-12)
    assert a.tau_p == pytest.approx(28 / 120, abs=1e-12)
    reverse = rank_agreement([1.0, 2.0, 3.0, 4.0, 5.0], [5.0, 4.0, 3.0, 2.0, 1.0])
    assert (reverse.rho, reverse.tau) == (pytest.approx(-1.0), pytest.approx(-1.0))
    assert reverse.rho_p == pytest.approx(2 / 120)  # the identity and its reverse


def test_rank_agreement_with_ties_uses_average_ranks_and_tau_b() -> None:
    # x ranks (1, 2.5, 2.5, 4), y ranks (1, 3, 2, 4): centred, sum rx ry = 4.5, sum rx^2 = 4.5, sum ry^2 = 5,
    # rho = 4.5 / sqrt(22.5); pairs: 5 concordant, 1 tied in x only: tau_b = 5 / sqrt(6 * 5).
    # Exact p: only the first and last of y's centred ranks (-1.5, -0.5, 0.5, 1.5) count (x's middle two are
    # 0), |rho| reaches the observed value only with {first, last} = {-1.5, 1.5}: 2 * 2 of 24 pairings.
    a = rank_agreement([1.0, 2.0, 2.0, 3.0], [1.0, 3.0, 2.0, 4.0])
    assert a.rho == pytest.approx(4.5 / math.sqrt(22.5), abs=1e-12)
    assert a.tau == pytest.approx(5 / math.sqrt(30), abs=1e-12)
    assert a.rho_p == pytest.approx(4 / 24, abs=1e-12)
    assert ranks([0.3, 0.1, 0.3, 10.0]) == [2.5, 1.0, 2.5, 4.0]


def test_exact_spearman_p_of_a_perfect_ranking_is_one_over_the_pairings_not_zero() -> None:
    # scipy's t approximation gives p = 0 for rho = 1 whatever n; by enumeration it is 2 / n!
    assert exact_spearman_p([1, 2, 3], [10, 20, 30]) == pytest.approx(2 / 6)
    assert rank_agreement([1, 2, 3, 4], [1, 2, 3, 4]).rho_p == pytest.approx(2 / 24)
    big = rank_agreement(list(range(10)), list(range(10)))  # above EXACT_MAX_N: scipy's value
    assert big.rho == pytest.approx(1.0) and big.rho_p < 1e-6


@pytest.mark.parametrize(
    ("x", "y", "message"),
    [
        ([1, 2, 3], [1, 2], "same length, got 3 and 2"),
        ([1, 2], [1, 2], "at least 3 gain sets"),
        ([1, 2, math.nan], [1, 2, 3], "predicted scores must be finite"),
        ([1, 2, 3], [1, math.inf, 3], "observed scores must be finite"),
        ([1, 2, 3], [0.5, 0.5, 0.5], "observed scores are all equal"),
    ],
)
def test_rank_agreement_refuses_what_has_no_ranking(x: list[float], y: list[float], message: str) -> None:
    with pytest.raises(ValueError, match=f"wall: .*{message}"):
        rank_agreement(x, y, "wall")


# ------------------------------------------------------------------ the runs it scores
def test_the_tools_score_is_iqv_tunes_held_out_cost_on_the_same_runs() -> None:
    spec = tuning_spec.load_tuning(TUNING)
    held = wall_clock.heldout_data(spec, None)
    assert len(held) == spec.heldout.total == 6
    ours = wall_clock.run_set("check", held[:1])
    block = spec.controller_block(SHIPPED)
    mine = objective.evaluate_runs(ours, block, [0], spec.objective)[0]
    tunes = objective.evaluate_runs(tuning_spec.run_set(spec.heldout), block, [0], spec.objective)[0]
    assert not mine.diverged and mine.cost == tunes.cost and mine.metrics == tunes.metrics
    # the boat's loop is in the run: its noise and latency, 20 Hz on 40 Hz, the thrusters
    sc = ours.scenarios[0]
    assert sc.sensors is not None and sc.sensors.latency_steps == 4 and sc.control_steps == 2
    assert sc.plant_thrusters is not None and sc.metrics_after == spec.objective.after == 15.0


def test_the_ideal_loop_drops_the_imperfections_only() -> None:
    spec = tuning_spec.load_tuning(TUNING)
    data, _ = wall_clock.heldout_data(spec, 20.0)[0]
    ideal = wall_clock.ideal_loop(data)
    assert data["duration"] == 20.0 and "sensors" in data and "plant_thrusters" in data
    assert "sensors" not in ideal and "plant_thrusters" not in ideal and ideal["plant_saturation"] is True
    assert {k: v for k, v in ideal.items() if k != "plant_saturation"} == {
        k: v for k, v in data.items() if k not in ("sensors", "plant_thrusters", "plant_saturation")
    }
    assert ideal["vessel"]["plant_scale"] == data["vessel"]["plant_scale"]  # the same plant draw


def test_the_late_loop_adds_one_control_period_of_latency() -> None:
    spec = tuning_spec.load_tuning(TUNING)
    data, base = wall_clock.heldout_data(spec, 20.0)[0]
    late = wall_clock.late_loop(data)
    assert late["sensors"] == {**data["sensors"], "latency": pytest.approx(0.15)}
    assert data["sensors"]["latency"] == 0.1  # the original untouched
    (sc,) = wall_clock.run_set("late", [(late, base)]).scenarios
    assert sc.sensors is not None and sc.sensors.latency_steps == 6  # 0.15 s of 0.025 s steps


def test_water_runs_are_spread_over_the_held_out_campaign() -> None:
    assert wall_clock.water_indices(6, 3) == [0, 2, 4]  # one per noise seed of the grid
    assert wall_clock.water_indices(6, 6) == [0, 1, 2, 3, 4, 5]
    assert wall_clock.water_indices(6, 1) == [0]
    for bad in (0, 7):
        with pytest.raises(ValueError, match=r"--check-runs: expected 1 \.\. 6"):
            wall_clock.water_indices(6, bad)


def test_a_failed_wall_clock_run_has_no_cost_and_says_why(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    spec = tuning_spec.load_tuning(TUNING)
    data, base = wall_clock.heldout_data(spec, 20.0)[0]
    monkeypatch.setattr(wall_clock, "_experiment_command", lambda: [sys.executable, "-c", "raise SystemExit(2)"])
    g = wall_clock.GainSet("shipped", "catamaran_iqv_shipped.yaml", dict(SHIPPED))
    run = wall_clock.water_run(spec, g, 0, data, base, tmp_path / "run")
    assert run.cost is None and run.error == "no result (exit 2)"
    written = yaml.safe_load((tmp_path / "run" / "scenario.yaml").read_text())
    assert written["controller"]["gains"] == SHIPPED and written["metrics"] == {"after": 15.0}


# ------------------------------------------------------------------ the options
@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--check-wall-clock", "catamaran_iqv_shipped.yaml", "catamaran_iqv_sluggish.yaml"], "at least 3 gain sets"),
        (["--check-wall-clock", "catamaran_iqv_shipped.yaml", "no_such_gains.yaml", "x.yaml"], "no_such_gains.yaml"),
        (
            ["--check-wall-clock", "catamaran_iqv_shipped.yaml", "catamaran_iqv_sluggish.yaml", "kambara_iqv_eq70.yaml"]
            + ["--check-duration", "15"],
            r"--check-duration: expected a run length \(s\) longer than objective.after = 15 s, got 15.0",
        ),
        (
            ["--check-wall-clock", "catamaran_iqv_shipped.yaml", "catamaran_iqv_sluggish.yaml", "kambara_iqv_eq70.yaml"]
            + ["--check-runs", "0"],
            r"--check-runs: expected 1 \.\. 6",
        ),
        (
            ["--check-wall-clock", "catamaran_iqv_shipped.yaml", "catamaran_iqv_shipped.yaml", "kambara_iqv_eq70.yaml"],
            "a second gain set labelled 'catamaran_iqv_shipped'",
        ),
    ],
)
def test_check_options_are_refused_before_any_run(
    extra: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args = [str(TUNING), *extra, "--out", str(tmp_path / "out"), "--check-runs-dir", str(tmp_path / "runs")]
    assert tuning_cli.main(args) == 2
    err = capsys.readouterr().err
    assert err.startswith("iqv-tune: error: ") and len(err.strip().splitlines()) == 1
    assert re.search(message, err), err
    assert not (tmp_path / "runs").exists()  # nothing ran


def test_gains_file_runs_the_controller_at_the_boats_control_period() -> None:
    # the tuning's conditions put the controller at 20 Hz on a 40 Hz plant: the node's sample_period is
    # the control period (before: the plant's dt, 0.025 s, a controller integrating at twice its rate)
    spec = tuning_spec.load_tuning(TUNING)
    params = yaml.safe_load(gains_file.gains_file_text(spec, SHIPPED))["iqv_controller"]["ros__parameters"]
    assert params["sample_period"] == 0.05 and params["gains"] == SHIPPED


def test_experiment_real_time_deadline_option_reaches_the_simulator(capsys: pytest.CaptureFixture[str]) -> None:
    ns = argparse.Namespace(clock_every=2, real_time_deadline="hold")
    assert experiment_cli._sim_overrides(ns) == {"sim": {"clock_every": 2, "real_time_deadline": "hold"}}
    assert experiment_cli._sim_overrides(argparse.Namespace(clock_every=1, real_time_deadline="wait")) is None
    with pytest.raises(SystemExit) as exc:
        experiment_cli.main(["x.yaml", "--pacing", "realtime", "--real-time-deadline", "never"])
    assert exc.value.code == 2 and "invalid choice: 'never'" in capsys.readouterr().err


def test_the_report_tells_the_ranks_the_correlations_and_the_misses(tmp_path: Path) -> None:
    def row(label: str, tools: float, water: float, misses: float) -> dict[str, Any]:
        stats = {"sim_deadline_misses": misses, "ctrl_samples": 100.0, "sim_real_time_factor": 0.9}
        stats["ctrl_latency_p99_us"] = 4000.0
        run = {"cost": water, "metrics": {"RMS_e": water / 2}, "stats": stats, "load": [1.0, 3.0], "error": None}
        out: dict[str, Any] = {"label": label, "tools": tools, "tools_same_runs": tools, "late": 2 * tools}
        return out | {"ideal": 1.0, "water": water, "water_runs": [run]}

    rows = [row("a", 0.2, 0.25, 10.0), row("b", 0.4, 0.3, 30.0), row("c", 0.9, 1.2, 20.0)]
    for key in ("tools", "water"):
        for r, k in zip(rows, ranks([r[key] for r in rows]), strict=True):
            r[f"rank_{key}"] = k
    agreement = rank_agreement([0.2, 0.4, 0.9], [0.25, 0.3, 1.2]).as_dict()
    result = {"tuning": "t", "tuning_file": "t.yaml", "objective_text": "mean", "heldout_runs": 6}
    result |= {"water_indices": [0], "duration": 40.0, "after": 15.0, "cpu_count": 2, "rows": rows}
    result |= {"agreement": {"tools": agreement, "tools_same_runs": agreement, "late": None, "ideal": None}}
    result["lockstep_control"] = {"label": "a", "index": 0, "cost": 0.2 * (1 + 4e-15), "tools": 0.2, "error": None}
    report = wall_clock_report.write(result, tmp_path, "iqv-tune t.yaml --check-wall-clock a b c")
    text = report.read_text()
    assert "| b | 0.4 | 0.4 | 0.8 | 1 | 0.3 | 2 | 2 | 0.15 | 0.3 |" in text
    assert "| the tools (held-out objective, the boat's loop) | 1.000 | 0.333 | 1.000 | 0.333 | 3 |" in text
    assert "| the ideal loop (no sensor model, no thrusters) | - | - | - | - | - |" in text
    assert "20.0 % of the controller's samples on\naverage, 30.0 % at most" in text
    assert "load average 2 on average, 3 at most, on 2 cores" in text
    assert "costs 0.2 from its recording, the tools\n0.2 (relative difference 4.0e-15)" in text
    assert (tmp_path / "plots" / "ranking.png").stat().st_size > 10_000
    assert json.loads((tmp_path / "wall_clock.json").read_text())["rows"][1]["label"] == "b"
