"""Tuning that predicts the boat: scoring after t seconds, the saturation weight, the documented gain
bounds, gains files that work from anywhere, progress without a terminal, the baseline's name."""

from __future__ import annotations

import dataclasses
import io
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from iqv_controller.bounds import gain_bound_warnings, loop_delay
from iqv_controller.factory import controller_from_config
from iqv_controller.iqv import IQV_GAINS
from iqv_metrics.evaluation.metrics import compute_metrics
from iqv_metrics.offline import batch
from iqv_metrics.offline import cli as offline_cli
from iqv_metrics.offline.engine import run
from iqv_metrics.scenario import load_scenario
from iqv_metrics.tuning import gains_file, objective, study
from iqv_metrics.tuning import spec as tuning_spec
from iqv_vessel_sim.config_paths import package_file, portable_name, resolve_config_file
from iqv_vessel_sim.model import load_vessel

ROOT = Path(__file__).resolve().parents[2]
CATAMARAN_GAINS = yaml.safe_load((ROOT / "config/scenarios/catamaran_circle.yaml").read_text())["controller"]["gains"]


def rms_by_hand(series: dict[str, np.ndarray], after: float) -> float:
    t = series["t"]
    keep = t >= t[0] + after
    e2 = series["x_E"][keep] ** 2 + series["y_E"][keep] ** 2
    return math.sqrt(np.trapezoid(e2, t[keep]) / (t[keep][-1] - t[keep][0]))


# ------------------------------------------------------------------ metrics after t seconds
def test_scenario_metrics_after_scores_from_that_time_on(capsys: pytest.CaptureFixture[str]) -> None:
    whole = run(load_scenario("catamaran_circle.yaml", ["duration=40"]))
    late = run(load_scenario("catamaran_circle.yaml", ["duration=40", "metrics.after=20"]))
    assert late.metrics["RMS_e"] == pytest.approx(rms_by_hand(whole.series, 20.0), rel=1e-12)
    assert late.metrics["RMS_e"] < 0.5 * whole.metrics["RMS_e"]  # the start 1.4 m off is left out
    direct = compute_metrics(whole.series, whole.scenario.vessel, after=20.0)
    assert direct == late.metrics
    assert batch.unsupported(late.scenario) is None  # the kernel scores from metrics.after too (test_batch.py)
    assert offline_cli.main(["catamaran_circle.yaml", "--set", "duration=40", "--after", "20", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["RMS_e"] == late.metrics["RMS_e"]


def test_metrics_after_errors_name_the_field() -> None:
    with pytest.raises(ValueError, match=r"metrics.after: expected a time before the last step \(39.95 s\)"):
        load_scenario("catamaran_circle.yaml", ["duration=40", "metrics.after=40"])
    with pytest.raises(ValueError, match="metrics.after"):
        load_scenario("catamaran_circle.yaml", ["metrics.after=-1"])
    series = run(load_scenario("catamaran_circle.yaml", ["duration=2"])).series
    with pytest.raises(ValueError, match="metrics.after: expected a time >= 0 s"):
        compute_metrics(series, load_vessel(resolve_config_file("catamaran_usv.yaml", "vessels")), after=math.nan)


# ------------------------------------------------------------------ the objective
def test_objective_after_and_saturated_weight() -> None:
    cfg = {"after": 20.0, "saturated_weight": 2.0, "miac_weight": 0.0, "above_limit_weight": 0.0}
    obj = tuning_spec._objective(cfg, "objective")
    assert (obj.after, obj.saturated_weight) == (20.0, 2.0)
    assert "from t = 20 s on" in obj.describe() and "fraction of time saturated" in obj.describe()
    sc = load_scenario("catamaran_circle.yaml", ["duration=40", "start_pose=[20.0, 5.0, 0.0]", "metrics.after=20"])
    res = run(sc)
    cost, metrics = objective.run_cost(res, obj)
    s = res.series
    keep = s["t"] >= 20.0
    moved = (s["tau_u"][keep] != s["tau_u_unsat"][keep]) | (s["tau_r"][keep] != s["tau_r_unsat"][keep])
    assert 0.0 < metrics["saturated_fraction"] == pytest.approx(float(np.mean(moved)))
    assert cost == pytest.approx(rms_by_hand(s, 20.0) + 2.0 * float(np.mean(moved)), rel=1e-12)
    with pytest.raises(ValueError, match="objective.after: expected"):
        tuning_spec._objective({"after": -2.0}, "objective")


# ------------------------------------------------------------------ the documented bounds
def full_gains(kind: str, gains: dict) -> dict:
    """Every gain of the controller type, defaults filled (as the controller holds them)."""
    vessel = load_vessel(resolve_config_file("kambara.yaml", "vessels"))
    return dataclasses.asdict(controller_from_config(vessel, {"type": kind, "gains": gains}).gains)


def test_gain_bounds_in_closed_form() -> None:
    cat = load_vessel(resolve_config_file("catamaran_usv.yaml", "vessels"))
    shipped = full_gains("iqv", CATAMARAN_GAINS)
    assert loop_delay(cat, 0.05, 0.1) == pytest.approx(0.2 + 0.1 + 0.025)
    assert gain_bound_warnings(cat, "iqv", 0.0, shipped, 0.05, 0.1) == []  # the shipped gains keep every bound
    fast = {**shipped, "k_x": 4.0, "Gamma_2": 60.0}
    found = gain_bound_warnings(cat, "iqv", 0.0, fast, 0.05, 0.1)
    # (k_x + lambda_1) tau_loop = 5 x 0.325 = 1.63 > 1; Gamma_2 = 60 N m > tau_r_max = 40 N m
    assert any("k_x + lambda_1" in w and "1.63 > 1" in w for w in found), found
    assert any(w.startswith("Gamma_2 = 60 N m is above the vessel's limit 40 N m") for w in found), found
    assert any("yaw adaptive loop's damping" in w for w in found), found  # 0.5 x 60 x 2 x sqrt(0.5/42.5)
    slow = {**shipped, "beta_2": 0.01}  # T_n = 2 pi sqrt(42.5 x 0.01) = 4.1 s < 40 x 0.325 s
    found = gain_bound_warnings(cat, "iqv", 0.0, slow, 0.05, 0.1)
    assert any(w.startswith("beta_2: the yaw adaptive loop's period") and "= 4.1 s" in w for w in found), found
    kambara = load_vessel(resolve_config_file("kambara.yaml", "vessels"))
    paper = full_gains("iqv", {})  # the paper's gains at 33 Hz on Kambara, W = 0.2
    w = gain_bound_warnings(kambara, "iqv", 0.2, paper, 0.03)
    omega = 0.8 * (IQV_GAINS["k_x"].default + IQV_GAINS["lambda_1"].default)
    assert any(f"{omega * 0.03:.3g} > 0.3" in x for x in w), w
    cl = full_gains("cl", {})
    assert any(x.startswith("k_vx:") for x in gain_bound_warnings(kambara, "cl", 0.2, cl, 0.03))


# ------------------------------------------------------------------ gains files that work anywhere
def test_package_urls_resolve_from_any_directory(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    shipped = resolve_config_file("kambara.yaml", "vessels")
    url = "package://iqv_vessel_sim/config/vessels/kambara.yaml"
    assert resolve_config_file(url, "vessels") == package_file(url)
    assert package_file(url).read_text() == shipped.read_text()
    assert portable_name(shipped, "vessels") == url
    mine = tmp_path / "my_boat.yaml"
    mine.write_text(shipped.read_text())
    assert portable_name(mine, "vessels") == str(mine.resolve())
    with pytest.raises(ValueError, match="package://iqv_vessel_sim/config/vessels/nope.yaml: not found"):
        resolve_config_file("package://iqv_vessel_sim/config/vessels/nope.yaml", "vessels")
    with pytest.raises(ValueError, match="expected package://PACKAGE/PATH"):
        package_file("package://iqv_vessel_sim")


def test_gains_file_names_a_users_vessel_by_its_absolute_path(tmp_path: Path) -> None:
    boat = tmp_path / "boats" / "my_boat.yaml"
    boat.parent.mkdir()
    boat.write_text(resolve_config_file("catamaran_usv.yaml", "vessels").read_text())
    spec = load_tiny_catamaran(tmp_path, boat)
    text = gains_file.gains_file_text(spec, CATAMARAN_GAINS)
    params = yaml.safe_load(text)["iqv_controller"]["ros__parameters"]
    assert params["vessel_file"] == str(boat.resolve())
    assert params["saturation"] == "envelope"
    assert load_vessel(resolve_config_file(params["vessel_file"], "vessels")) == load_vessel(boat)


def load_tiny_catamaran(tmp: Path, boat: Path) -> tuning_spec.TuningSpec:
    scenario = yaml.safe_load((ROOT / "config/scenarios/catamaran_circle.yaml").read_text())
    scenario.update(vessel={"file": str(boat)}, duration=5.0)
    (tmp / "base.yaml").write_text(yaml.safe_dump(scenario))
    campaign = {"name": "c", "base": "base.yaml", "seed": 1, "runs": 1}
    (tmp / "c.yaml").write_text(yaml.safe_dump(campaign))
    tuning = {
        "name": "t",
        "controller": {"type": "iqv", "W": 0.0, "anti_windup": True, "saturation": "envelope"},
        "gains": {"k_x": [0.2, 1.0]},
        "baseline": CATAMARAN_GAINS,
        "train": "c.yaml",
        "heldout": {"campaign": "c.yaml", "seed": 2, "runs": 1},
        "search": {"trials": 1, "batch": 1},
        "scenarios": [],
    }
    (tmp / "t.yaml").write_text(yaml.safe_dump(tuning))
    return tuning_spec.load_tuning(tmp / "t.yaml")


# ------------------------------------------------------------------ progress, the baseline's name
def test_progress_is_plain_lines_without_a_terminal() -> None:
    stream = io.StringIO()
    p = study.LineProgress(10, 0, stream, every=4)
    for k in range(10):
        p.set_postfix(best=f"{1.0 / (k + 1):.4g}")
        p.update(1)
    p.close()
    lines = stream.getvalue().splitlines()
    assert [ln.split(",")[0] for ln in lines] == [
        "iqv-tune: trial 4/10",
        "iqv-tune: trial 8/10",
        "iqv-tune: trial 10/10",
    ]
    assert lines[-1].startswith("iqv-tune: trial 10/10, best 0.1, ")
    assert isinstance(study._progress(5, 0), study.LineProgress)  # pytest's captured stderr is no terminal


def test_the_report_says_the_papers_gains_only_for_the_papers() -> None:
    paper = {f.name: f.default for f in IQV_GAINS.fields if f.kind == "number"}
    assert gains_file.baseline_label("iqv", paper) == "the paper's gains"
    assert gains_file.baseline_label("iqv", {"k_x": 25.0}) == "the paper's gains"
    assert gains_file.baseline_label("iqv", CATAMARAN_GAINS) == "the baseline gains"
    # SIRENE's set, eq. (69), is the paper's too (the gain block's defaults are Kambara's, eq. (70))
    sirene = {"k_x": 20.0, "k_psi": 2.0, "lambda_1": 0.1, "lambda_2": 0.1, "Gamma_1": 0.1, "Gamma_2": 0.1}
    sirene |= {"beta_1": 0.1, "beta_2": 0.1, "gamma": 10.0}
    assert gains_file.baseline_label("iqv", sirene) == "the paper's gains"
    assert gains_file.baseline_label("iqv", {**sirene, "k_x": 20.5}) == "the baseline gains"
    assert gains_file.baseline_label("iqv", {"k_x": 20.0}) == "the baseline gains"  # Kambara's but k_x
    cl_sirene = {"k_vx": 5.5, "k_vy": 5.5, "k_px": 1.0, "k_py": 1.4, "k_Ix": 0.02, "k_Iy": 0.02, "hand_offset": 1.5}
    assert gains_file.baseline_label("cl", cl_sirene) == "the paper's gains"
    assert gains_file.baseline_label("cl", {"k_vx": 20.0}) == "the paper's gains"  # eq. (79)
    assert dataclasses.is_dataclass(tuning_spec.Objective())


def test_the_tuning_files_conditions_reach_every_training_and_heldout_run(tmp_path: Path) -> None:
    boat = resolve_config_file("catamaran_usv.yaml", "vessels")
    load_tiny_catamaran(tmp_path, boat)
    data = yaml.safe_load((tmp_path / "t.yaml").read_text())
    data["conditions"] = {"sensors": {"position_noise": 0.3, "latency": 0.1, "seed": 4}}
    (tmp_path / "t.yaml").write_text(yaml.safe_dump(data))
    spec = tuning_spec.load_tuning(tmp_path / "t.yaml")
    for campaign in (spec.train, spec.heldout):
        (sc,) = tuning_spec.run_set(campaign).scenarios
        assert sc.sensors is not None and sc.sensors.position_noise == 0.3 and sc.sensors.latency_steps == 2
    # and the noise is in the score: the same gains cost more than on the noise-free loop
    plain = run(load_scenario(tmp_path / "base.yaml"))
    noisy = run(tuning_spec.run_set(spec.train).scenarios[0])
    assert noisy.metrics["RMS_e"] != plain.metrics["RMS_e"]
    data["conditions"] = {"sensors": {"position_nois": 0.3}}
    (tmp_path / "t.yaml").write_text(yaml.safe_dump(data))
    with pytest.raises(ValueError, match=r"conditions: .*position_nois"):
        tuning_spec.load_tuning(tmp_path / "t.yaml")


def test_an_objective_after_beyond_the_runs_is_refused(tmp_path: Path) -> None:
    load_tiny_catamaran(tmp_path, resolve_config_file("catamaran_usv.yaml", "vessels"))
    data = yaml.safe_load((tmp_path / "t.yaml").read_text())
    data["objective"] = {"after": 5.0}  # the runs last 5 s
    (tmp_path / "t.yaml").write_text(yaml.safe_dump(data))
    with pytest.raises(ValueError, match=r"objective.after: 5 s is not before the last step .* \(4.95 s\)"):
        tuning_spec.load_tuning(tmp_path / "t.yaml")
    data["objective"] = {"after": 2.0}
    (tmp_path / "t.yaml").write_text(yaml.safe_dump(data))
    assert tuning_spec.load_tuning(tmp_path / "t.yaml").objective.after == 2.0


def test_iqv_offline_warns_of_gains_beyond_the_bounds(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["catamaran_circle.yaml", "--set", "duration=2", "--json"]
    assert offline_cli.main(argv) == 0
    assert "warning" not in capsys.readouterr().err  # the shipped gains keep every bound
    assert offline_cli.main([*argv, "--set", "controller.gains.k_x=8.0"]) == 0
    # (k_x + lambda_1) (T + dt/2) = 9 x (0.2 + 0.025) s = 2.02 > 1
    assert "iqv-offline: warning: gains: k_x + lambda_1: " in (err := capsys.readouterr().err) and "2.02 > 1" in err
