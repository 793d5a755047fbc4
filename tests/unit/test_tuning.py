"""iqv-tune: seeded reproducibility (serial and real Dask), resume after SIGKILL, the gains file in
iqv-offline and in controller_node's own parameter declaration, bad tuning files, diverging trials."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
import yaml
from interrupts import interrupted_line

from iqv_metrics.offline import cli as offline_cli
from iqv_metrics.offline.engine import run
from iqv_metrics.scenario import load_scenario
from iqv_metrics.tuning import cli as tuning_cli
from iqv_metrics.tuning import objective as tuning_objective
from iqv_metrics.tuning import spec as tuning_spec
from iqv_metrics.tuning import study as tuning_study
from iqv_vessel_sim.config_paths import resolve_config_file
from iqv_vessel_sim.model import load_vessel

ROOT = Path(__file__).resolve().parents[2]
SRC_PATHS = [str(ROOT / "src" / p) for p in ("iqv_vessel_sim", "iqv_trajectory", "iqv_controller", "iqv_metrics")]

CAMPAIGN: dict[str, Any] = {
    "name": "tiny_conditions",
    "base": "kambara_cycloid_var.yaml",
    "set": {"duration": 12.0},
    "seed": 11,
    "runs": 2,
    "random": {
        "plant_scale": {"params": "all", "dist": "uniform", "low": -0.2, "high": 0.2},
        "start_pose": {"box": {"x": [-1.0, 1.0], "y": [-1.0, 1.0], "psi": [-0.3, 0.3]}},
    },
}
TUNING: dict[str, Any] = {
    "name": "tiny",
    "controller": {"type": "iqv", "W": 0.2},
    "gains": {
        "k_x": {"low": 5.0, "high": 50.0, "log": True},
        "k_psi": [0.5, 3.0],
        "beta_1": {"low": 0.05, "high": 2.0, "log": True},
    },
    "fixed": {"gamma": 10.0},
    "train": "tiny_conditions.yaml",
    "heldout": {"campaign": "tiny_conditions.yaml", "seed": 12, "runs": 2},
    "search": {"sampler": "tpe", "seed": 3, "trials": 7, "batch": 3},
    "scenarios": ["tiny_linear.yaml"],
}


def write_tuning(tmp: Path, **changes) -> Path:
    (tmp / "tiny_conditions.yaml").write_text(yaml.safe_dump(CAMPAIGN), encoding="utf-8")
    scenario = yaml.safe_load((ROOT / "config/scenarios/kambara_linear_const.yaml").read_text())
    (tmp / "tiny_linear.yaml").write_text(yaml.safe_dump({**scenario, "duration": 10.0}), encoding="utf-8")
    data = json.loads(json.dumps(TUNING))
    for key, value in changes.items():
        if value is None:
            data.pop(key, None)
        else:
            data[key] = value
    path = tmp / f"{data['name']}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


def trial_table(out_dir: Path, name: str = "tiny") -> list[tuple[int, dict, float]]:
    study = tuning_study.load_study(out_dir, name)
    return [(t.number, dict(t.params), t.value) for t in tuning_study.iter_trials(study)]


@pytest.mark.full  # ~4 s with its LocalCluster; the campaigns' LocalCluster test stays in the default tier
def test_seeded_study_is_reproducible_serial_and_on_dask(tmp_path: Path) -> None:
    spec = tuning_spec.load_tuning(write_tuning(tmp_path))
    with tuning_objective.Evaluator(workers=0) as ev:
        tuning_study.optimise(spec, tmp_path / "a", ev)
        tuning_study.optimise(spec, tmp_path / "b", ev)
    with tuning_objective.Evaluator(workers=2) as ev:  # a real LocalCluster of two worker processes
        tuning_study.optimise(spec, tmp_path / "c", ev)
    a, b, c = (trial_table(tmp_path / d) for d in "abc")
    assert len(a) == 7 and [n for n, _, _ in a] == list(range(7))
    assert a == b == c  # same params and objective values, bit for bit
    # trial 0 is the paper's gains (the search starts from them); the rest differ
    assert a[0][1] == {k: spec.baseline[k] for k in ("k_x", "k_psi", "beta_1")}
    assert len({json.dumps(p, sort_keys=True) for _, p, _ in a}) == 7
    # another seed gives another study
    other = tuning_spec.load_tuning(write_tuning(tmp_path, search={**TUNING["search"], "seed": 4}))
    with tuning_objective.Evaluator(workers=0) as ev:
        tuning_study.optimise(other, tmp_path / "d", ev)
    assert trial_table(tmp_path / "d")[1:] != a[1:]


def _count_complete(journal: Path) -> int:
    try:
        text = journal.read_text(encoding="utf-8")
    except FileNotFoundError:
        return 0
    return len(re.findall(r'"op_code":6,[^\n]*"state":1', text))


@pytest.mark.full  # ~4 s; Ctrl-C and --resume stay in the default tier
def test_resume_after_sigkill_continues_without_repeating(tmp_path: Path) -> None:
    path = write_tuning(tmp_path, search={**TUNING["search"], "trials": 24, "batch": 2})
    out = tmp_path / "killed"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(SRC_PATHS + [os.environ.get("PYTHONPATH", "")]))
    cmd = [sys.executable, "-m", "iqv_metrics.tuning.cli", str(path), "--workers", "0", "--out", str(out)]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 60.0
        while _count_complete(out / tuning_spec.STUDY_FILE) < 3:
            assert proc.poll() is None, proc.stderr.read().decode() if proc.stderr else ""
            assert time.monotonic() < deadline, "no trials completed"
            time.sleep(0.02)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait(timeout=10)
    before = trial_table(out)
    assert 3 <= len(before) < 24
    assert not (out / "gains.yaml").exists()
    with open(out / tuning_spec.STUDY_FILE, "ab") as f:  # as if the kill had cut an append short
        f.write(b'{"op_code":6,"worker_id":"x","trial_id":')

    rc = tuning_cli.main([str(path), "--workers", "0", "--out", str(out)])
    assert rc == 2  # a study is there: --resume is required
    spec = tuning_spec.load_tuning(path)
    with tuning_objective.Evaluator(workers=0) as ev:
        tuning_study.optimise(spec, out, ev, resume=True)
    after = trial_table(out)
    assert [n for n, _, _ in after] == list(range(24))  # every trial once
    assert after[: len(before)] == before  # the trials done before the kill were kept, not repeated
    with tuning_objective.Evaluator(workers=0) as ev:
        tuning_study.optimise(spec, tmp_path / "straight", ev)
    assert after == trial_table(tmp_path / "straight")  # the same study as an uninterrupted run
    study = tuning_study.load_study(out, "tiny")
    assert all(t.state.name == "COMPLETE" for t in study.get_trials())


def test_gains_file_round_trips_into_offline_and_the_controller_node(tmp_path: Path, capsys) -> None:
    path = write_tuning(tmp_path, search={**TUNING["search"], "trials": 3})
    out = tmp_path / "run"
    assert tuning_cli.main([str(path), "--workers", "0", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    tuned = summary["tuned_gains"]
    text = (out / "gains.yaml").read_text()
    assert (out / "report.md").is_file() and (out / "plots" / "objective_history.png").is_file()

    # 1. the gains line, exactly as the file's sed one-liner extracts it, as a scenario's controller.gains
    found = re.search(r"^ *gains: (.*)$", text, re.M)
    assert found is not None, text
    line = found.group(1)
    scenario = tmp_path / "tiny_linear.yaml"
    capsys.readouterr()
    assert (
        offline_cli.main([str(scenario), "--set", "controller.type=iqv", "--set", f"controller.gains={line}", "--json"])
        == 0
    )
    offline = json.loads(capsys.readouterr().out)
    reference = run(load_scenario(scenario, [f"controller.gains={json.dumps(tuned)}"]))
    assert offline["RMS_e"] == reference.metrics["RMS_e"]
    # the report's scenario row is that same run
    rows = json.loads((out / "scenarios.json").read_text())
    assert next(r for r in rows if r["gains"] == "tuned")["RMS_e"] == reference.metrics["RMS_e"]

    # 2. the whole file as controller_node's params file, through the node's own parameter declarations
    import rclpy

    from iqv_controller.controller_node import ControllerNode
    from iqv_controller.factory import controller_from_config
    from iqv_controller.iqv import IqvGains

    ctx = rclpy.Context()
    rclpy.init(args=["controller_node", "--ros-args", "--params-file", str(out / "gains.yaml")], context=ctx)
    try:
        node = ControllerNode(context=ctx)
        try:
            assert node.get_parameter("controller_type").value == "iqv"
            assert node.get_parameter("W").value == 0.2
            assert node.get_parameter("sample_period").value == 0.03
            # the shipped vessel by its package URL: the params file works from any directory
            assert node.get_parameter("vessel_file").value == "package://iqv_vessel_sim/config/vessels/kambara.yaml"
            assert node.vessel == load_vessel(resolve_config_file("kambara.yaml", "vessels"))
            assert {k: node.get_parameter(f"gains.{k}").value for k in tuned} == tuned
            built = controller_from_config(
                node.vessel, {"type": node.controller_type, "W": node.W, "gains": node.gains}
            )
            assert built.gains == IqvGains(**tuned)
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


@pytest.mark.parametrize(
    "change, field",
    [
        ({"gains": {"k_foo": [1.0, 2.0]}}, "gains.k_foo: unknown gain of the iqv controller"),
        ({"gains": {"k_x": {"low": 10.0, "high": 5.0}}}, "gains.k_x.high: expected > low"),
        ({"gains": {"k_x": {"low": 0.0, "high": 5.0, "log": True}}}, "gains.k_x.low: expected > 0"),
        ({"gains": {"Gamma_1": {"low": -1.0, "high": 5.0}}}, "gains.Gamma_1.low: expected >= 0"),
        ({"gains": {"k_vx": [1.0, 2.0]}}, "gains.k_vx: unknown gain of the iqv controller"),
        ({"fixed": {"k_x": 3.0}}, "fixed.k_x: also a tuned gain"),
        ({"heldout": "tiny_conditions.yaml"}, "heldout.seed: expected a seed different"),
        ({"search": {"sampler": "grid"}}, "search.sampler"),
        ({"objective": {"statistic": "median"}}, "objective.statistic"),
        ({"colour": "red"}, "colour: unknown key"),
        ({"name": "two words"}, "name: expected a non-empty name without spaces or slashes"),
        ({"controller": {"type": "cl", "integral_init": 0.0}}, "controller.integral_init: unknown key"),
        ({"objective": {"percentile": 80.0}}, "objective.percentile: only with statistic: percentile"),
        ({"objective": {"diverged_penalty": 0.0}}, "objective.diverged_penalty: expected a number > 0"),
        ({"search": {"batch": 0}}, "search.batch: expected an integer >= 1"),
        ({"train": {"campaign": "tiny_conditions.yaml", "seed": -1}}, "train.seed: expected an integer >= 0"),
        ({"heldout": {"seed": 12}}, "heldout.campaign: required key is missing"),
        ({"baseline": "sirene_cl_eq78.yaml"}, "baseline: "),
    ],
)
def test_bad_tuning_file_is_exit_2_naming_the_field(tmp_path: Path, capsys, change: dict, field: str) -> None:
    path = write_tuning(tmp_path, **change)
    assert tuning_cli.main([str(path), "--workers", "0", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert field in err, err
    assert not (tmp_path / "o").exists()


def test_resume_takes_the_same_study_written_otherwise_and_refuses_another(tmp_path: Path) -> None:
    """DIR/tuning.yaml is compared with the tuning file by what decides the trials, not by text: the paper's
    gains inline and as their gains file (config/gains), a comment and a larger trial count resume; a moved
    range or another held-out seed is refused, naming the part."""
    paper = yaml.safe_load((ROOT / "config/gains/kambara_iqv_eq70.yaml").read_text())
    path = write_tuning(tmp_path, baseline=paper, search={**TUNING["search"], "trials": 3})
    out = tmp_path / "o"
    with tuning_objective.Evaluator(workers=0) as ev:
        tuning_study.optimise(tuning_spec.load_tuning(path), out, ev)
        first = trial_table(out)
        data = yaml.safe_load(path.read_text())
        data.update(baseline="kambara_iqv_eq70.yaml", search={**TUNING["search"], "trials": 4})
        path.write_text("# the same tuning, its baseline by name\n" + yaml.safe_dump(data, sort_keys=False))
        again = tuning_spec.load_tuning(path)
        assert again.baseline == paper and again.text != (out / "tuning.yaml").read_text()
        run = tuning_study.optimise(again, out, ev, resume=True)
    assert run.ran == 1 and trial_table(out)[:3] == first
    assert (out / "tuning.yaml").read_text() == again.text
    for change, part in (
        ({"gains": {**TUNING["gains"], "k_psi": [0.5, 4.0]}}, "gains"),
        ({"heldout": {**TUNING["heldout"], "seed": 13}}, "heldout"),
    ):
        other = tuning_spec.load_tuning(write_tuning(tmp_path, baseline="kambara_iqv_eq70.yaml", **change))
        with pytest.raises(ValueError, match=rf"holds the study of a different tuning file \({part} differ"):
            tuning_study.open_study(other, out, resume=True)


def test_diverging_trial_scores_the_penalty(tmp_path: Path) -> None:
    # k_x in [500, 2000] 1/s with dt = 0.03 s: the sampled loop blows up in the first second
    path = write_tuning(
        tmp_path,
        gains={"k_x": {"low": 500.0, "high": 2000.0, "log": True}},
        objective={"diverged_penalty": 7.5},
        search={**TUNING["search"], "trials": 3},
    )
    spec = tuning_spec.load_tuning(path)
    with tuning_objective.Evaluator(workers=0) as ev:
        result = tuning_study.optimise(spec, tmp_path / "o", ev)
    values = [v for _, _, v in trial_table(tmp_path / "o")]
    assert values == [7.5, 7.5, 7.5]
    assert result.best_value == 7.5
    study = tuning_study.load_study(tmp_path / "o", "tiny")
    assert all(t.user_attrs["diverged"] == 2 for t in study.trials)
    # a single diverged run among finite ones adds penalty / N to the mean
    rs = tuning_spec.run_set(spec.train)
    baseline = spec.controller_block(spec.baseline)
    ok = tuning_objective.evaluate_runs(rs, baseline, [0, 1], spec.objective)
    bad = tuning_objective.evaluate_runs(
        rs, spec.controller_block({**spec.baseline, "k_x": 1000.0}), [0], spec.objective
    )
    assert bad[0].diverged and bad[0].cost == 7.5 and not ok[0].diverged
    assert spec.objective.aggregate([ok[1].cost, bad[0].cost]) == (ok[1].cost + 7.5) / 2


def test_cl_gains_outside_routh_hurwitz_cost_the_penalty(tmp_path: Path) -> None:
    cl = {"k_vx": 20.0, "k_vy": 20.0, "k_px": 2.5, "k_py": 2.5, "k_Ix": 0.1, "k_Iy": 0.1, "hand_offset": 1.2}
    path = write_tuning(
        tmp_path,
        controller={"type": "cl", "W": 0.2},
        gains={"k_Ix": {"low": 0.01, "high": 100.0, "log": True}},
        fixed={k: v for k, v in cl.items() if k != "k_Ix"},
        baseline=cl,
    )
    spec = tuning_spec.load_tuning(path)
    rs = tuning_spec.run_set(spec.train)
    recs = tuning_objective.evaluate_runs(rs, spec.controller_block({**cl, "k_Ix": 80.0}), [0, 1], spec.objective)
    assert all(r.cost == spec.objective.diverged_penalty and "Routh-Hurwitz" in (r.rejected or "") for r in recs)


def test_robust_percentile_objective(tmp_path: Path) -> None:
    spec = tuning_spec.load_tuning(write_tuning(tmp_path, objective={"statistic": "percentile", "percentile": 90}))
    assert spec.objective.aggregate([1.0, 2.0, 3.0, 4.0, 11.0]) == pytest.approx(8.2)  # linear: 4 + 0.6 (11 - 4)
    assert "p90" in spec.objective.describe()


def test_cmaes_study_is_reproducible(tmp_path: Path) -> None:
    spec = tuning_spec.load_tuning(
        write_tuning(tmp_path, search={"sampler": "cmaes", "seed": 5, "trials": 6, "batch": 3})
    )
    with tuning_objective.Evaluator(workers=0) as ev:
        tuning_study.optimise(spec, tmp_path / "a", ev)
        tuning_study.optimise(spec, tmp_path / "b", ev)
    a, b = trial_table(tmp_path / "a"), trial_table(tmp_path / "b")
    assert a == b and len(a) == 6
    assert len({json.dumps(p, sort_keys=True) for _, p, _ in a}) == 6


@pytest.mark.parametrize("trial, after_params", [(4, 1), (0, 2)])
def test_resume_after_a_kill_inside_an_ask(tmp_path: Path, trial: int, after_params: int) -> None:
    """A journal cut between the parameter writes of an ask (trial 0 is the enqueued paper's gains)."""
    import shutil

    spec = tuning_spec.load_tuning(write_tuning(tmp_path, search={**TUNING["search"], "trials": 8}))
    with tuning_objective.Evaluator(workers=0) as ev:
        tuning_study.optimise(spec, tmp_path / "straight", ev)
    lines = (tmp_path / "straight" / tuning_spec.STUDY_FILE).read_text().splitlines(keepends=True)
    params = [
        k
        for k, line in enumerate(lines)
        if json.loads(line).get("trial_id") == trial and json.loads(line)["op_code"] == 5
    ]
    cut = tmp_path / "cut"
    cut.mkdir()
    shutil.copy(tmp_path / "straight" / "tuning.yaml", cut / "tuning.yaml")
    (cut / tuning_spec.STUDY_FILE).write_text("".join(lines[: params[after_params - 1] + 1]))
    with tuning_objective.Evaluator(workers=0) as ev:
        tuning_study.optimise(spec, cut, ev, resume=True)
    assert trial_table(cut) == trial_table(tmp_path / "straight")


def test_a_gains_file_is_usable_as_the_scenario_controller_gains(tmp_path):
    """controller.gains: PATH reads a tuned gains.yaml (a node parameter file) or a plain mapping."""
    import yaml

    from iqv_metrics.offline.engine import run
    from iqv_metrics.scenario import load_scenario

    gains = {"k_x": 12.0, "k_psi": 1.5}
    params = tmp_path / "gains.yaml"
    params.write_text(
        yaml.safe_dump(
            {
                "iqv_controller": {
                    "ros__parameters": {
                        "vessel_file": "kambara.yaml",
                        "controller_type": "iqv",
                        "W": 0.2,
                        "gains": gains,
                    }
                }
            }
        )
    )
    plain = tmp_path / "plain.yaml"
    plain.write_text(yaml.safe_dump(gains))
    inline = run(load_scenario("kambara_linear_const.yaml", ["duration=3", f"controller.gains={gains}"]))
    for path in (params, plain):
        sc = load_scenario("kambara_linear_const.yaml", ["duration=3", f"controller.gains={path}"])
        assert sc.raw["controller"]["gains"] == gains  # the manifest keeps the values, not the path
        assert run(sc).metrics == inline.metrics
    with pytest.raises(ValueError, match=r"gains: .*controller_type 'iqv', the scenario's controller is 'cl'"):
        load_scenario("kambara_linear_const.yaml", ["duration=3", "controller.type=cl", f"controller.gains={params}"])
    with pytest.raises(ValueError, match=r"controller\.gains: .*file not found"):
        load_scenario("kambara_linear_const.yaml", [f"controller.gains={tmp_path / 'none.yaml'}"])


def test_ctrl_c_keeps_the_finished_trials_and_names_the_resume_command(tmp_path: Path) -> None:
    """SIGINT during the search: exit 130, one line with the trials kept and the --resume command, no traceback."""
    path = write_tuning(tmp_path, search={**TUNING["search"], "trials": 40, "batch": 2})
    out = tmp_path / "interrupted"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(SRC_PATHS + [os.environ.get("PYTHONPATH", "")]))
    cmd = [sys.executable, "-m", "iqv_metrics.tuning.cli", str(path), "--workers", "0", "--out", str(out)]
    line = interrupted_line(
        cmd, env, lambda: _count_complete(out / tuning_spec.STUDY_FILE) >= 2, 60.0, "two completed trials"
    )
    kept = len(trial_table(out))
    assert f"interrupted: {kept} finished trials kept" in line and kept >= 2, line
    assert f"--out {out} --workers 0 --resume" in line, line
