"""iqv-tune's stability check: each trial's slowest mode, and gains that ring rejected or penalised.

The case: SIRENE IQV on short linear runs, searching beta_2 alone. A small beta_2 (fast yaw
adaptation) wins on 60 s runs while its yaw sliding loop grows (+0.016 1/s, period 28 s): the
unguarded search picks a ringing loop; with the guard it picks a stable one.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
import yaml

from iqv_metrics.analysis.linearize import analyze
from iqv_metrics.scenario import load_scenario
from iqv_metrics.tuning import cli as tuning_cli
from iqv_metrics.tuning import objective as tuning_objective
from iqv_metrics.tuning import spec as tuning_spec
from iqv_metrics.tuning import study as tuning_study

ROOT = Path(__file__).resolve().parents[2]
CAMPAIGN: dict[str, Any] = {
    "name": "ring_conditions",
    "base": "sirene_linear_const.yaml",
    "set": {"duration": 60.0},
    "seed": 5,
    "runs": 2,
    "random": {"plant_scale": {"params": ["N_r", "m33"], "dist": "uniform", "low": -0.05, "high": 0.05}},
}
TUNING: dict[str, Any] = {
    "name": "ring",
    "controller": {"type": "iqv", "W": 0.2},
    "gains": {"beta_2": {"low": 0.01, "high": 1.0, "log": True}},
    "fixed": {"gamma": 10.0},
    "train": "ring_conditions.yaml",
    "heldout": {"campaign": "ring_conditions.yaml", "seed": 6, "runs": 1},
    "search": {"sampler": "tpe", "seed": 3, "trials": 4, "batch": 4},
    "scenarios": ["short_linear.yaml"],
}


def write_tuning(tmp: Path, stability: dict[str, Any] | None = None, name: str = "ring") -> Path:
    (tmp / "ring_conditions.yaml").write_text(yaml.safe_dump(CAMPAIGN), encoding="utf-8")
    scenario = yaml.safe_load((ROOT / "config/scenarios/sirene_linear_const.yaml").read_text())
    (tmp / "short_linear.yaml").write_text(yaml.safe_dump({**scenario, "duration": 10.0}), encoding="utf-8")
    data = json.loads(json.dumps(TUNING))
    data["name"] = name
    if stability is not None:
        data["stability"] = stability
    path = tmp / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


def study_trials(path: Path, out: Path) -> tuple[Any, list[Any]]:
    spec = tuning_spec.load_tuning(path)
    with tuning_objective.Evaluator(workers=0) as ev:
        tuning_study.optimise(spec, out, ev)
    study = tuning_study.load_study(out, spec.name)
    return study, list(tuning_study.iter_trials(study))


def growth(trial: Any) -> float:
    return float(trial.user_attrs["slowest_mode"]["growth_per_s"])


@pytest.fixture(scope="module")
def unguarded(tmp_path_factory: pytest.TempPathFactory) -> tuple[Any, list[Any]]:
    tmp = tmp_path_factory.mktemp("unguarded")
    return study_trials(write_tuning(tmp), tmp / "out")


def test_unguarded_best_trial_rings_and_is_reported(tmp_path: Path, unguarded: tuple[Any, list[Any]]) -> None:
    study, trials = unguarded
    best = study.best_trial
    assert best.user_attrs["slowest_mode"]["label"] == "yaw" and growth(best) > 0.005  # it rings, and grows
    assert any(growth(t) < 0.0 for t in trials)  # a stable trial was there, with a worse objective
    for t in trials:
        assert t.value == t.user_attrs["unguarded_objective"]  # report only: the objective is untouched
        cases = [m["case"] for m in t.user_attrs["modes"]]
        assert cases[0] == "nominal" and len(cases) == 3  # the nominal model and both training draws
    # the nominal case is the engine's loop linearised independently from the scenario file
    nominal = next(m for m in best.user_attrs["modes"] if m["case"] == "nominal")
    gains = tuning_spec.load_tuning(write_tuning(tmp_path)).gains_of(best.params)  # the defaults + the trial's
    sets = [f"controller.gains={json.dumps(gains)}", "disturbance=null"]
    expected = analyze(load_scenario("sirene_linear_const.yaml", sets)).slowest
    assert nominal["growth_per_s"] == pytest.approx(expected.growth, rel=1e-9)


def test_reject_keeps_the_best_stable_trial(tmp_path: Path, unguarded: tuple[Any, list[Any]]) -> None:
    study, trials = study_trials(write_tuning(tmp_path, {"action": "reject", "max_growth": 0.0}), tmp_path / "out")
    free = {t.number: t for t in unguarded[1]}
    assert growth(study.best_trial) <= 0.0 and study.best_trial.number != unguarded[0].best_trial.number
    for t in trials:
        assert t.params == free[t.number].params  # the same trials (one batch): only their scores differ
        assert t.user_attrs["unguarded_objective"] == free[t.number].value
        assert t.value == (10.0 if growth(t) > 0.0 else free[t.number].value)  # the divergence penalty
    stable = [t for t in unguarded[1] if growth(t) <= 0.0]
    assert study.best_trial.number == min(stable, key=lambda t: t.value).number


def test_penalise_adds_the_weighted_excess(tmp_path: Path, unguarded: tuple[Any, list[Any]]) -> None:
    guard = {"action": "penalise", "max_growth": -0.0001, "penalty_weight": 500.0}
    study, trials = study_trials(write_tuning(tmp_path, guard), tmp_path / "out")
    for t in trials:
        excess = max(0.0, growth(t) + 0.0001)
        assert t.value == pytest.approx(t.user_attrs["unguarded_objective"] + 500.0 * excess, rel=1e-12)
    assert growth(study.best_trial) <= -0.0001


def test_summary_and_report_show_the_slowest_modes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write_tuning(tmp_path, {"action": "reject", "draws": False})
    out = tmp_path / "tuned"
    assert tuning_cli.main([str(path), "--workers", "0", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stability"]["action"] == "reject" and summary["stability"]["draws"] is False
    assert summary["best_slowest_mode"]["growth_per_s"] <= 0.0
    assert [m["case"] for m in summary["modes"]["tuned"]] == ["nominal"]  # draws off: the nominal model only
    # the paper's beta_2 = 0.1: SIRENE's printed set-up, the unstable yaw pair of docs/analysis.md
    paper = summary["modes"]["paper"][0]
    assert paper["label"] == "yaw" and 0.0013 < paper["growth_per_s"] < 0.0018
    assert [i["trial"] for i in summary["incumbents"]][0] == 0
    report = (out / "report.md").read_text()
    assert "## The linearised loop: slowest mode" in report
    assert f"| paper | {paper['growth_per_s']:+.5f} |" in report


@pytest.mark.parametrize(
    "stability,field",
    [
        ({"action": "warn"}, "stability.action: expected one of report, reject, penalise"),
        ({"max_growth": "small"}, "stability.max_growth"),
        ({"penalty_weight": -1.0}, "stability.penalty_weight"),
        ({"draws": "yes"}, "stability.draws: expected true or false"),
        ({"trajectory": {"type": "circle"}}, "stability.trajectory: expected a linear trajectory"),
        ({"trajectory": {"velocity": [0.0, 0.0]}}, "stability.trajectory.velocity"),
        ({"bound": 0.0}, "stability.bound"),
        ("reject", "stability: expected a mapping"),
    ],
)
def test_bad_stability_block_is_exit_2_naming_the_field(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], stability: Any, field: str
) -> None:
    path = write_tuning(tmp_path, stability)
    assert tuning_cli.main([str(path), "--workers", "0", "--out", str(tmp_path / "o")]) == 2
    assert field in capsys.readouterr().err
