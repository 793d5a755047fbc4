"""iqv-experiment refuses what a node would refuse before starting anything, and names a node that
exits at start-up at once, with its log's last lines."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from iqv_metrics.nodeset import cli as nodeset_cli
from iqv_metrics.nodeset import experiment
from iqv_metrics.scenario import load_scenario_dict, scenario_from_dict

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "config" / "scenarios" / "sirene_linear_const.yaml"


def _domain() -> int:
    return int(os.environ.get("ROS_DOMAIN_ID", "123"))


def test_a_setting_a_node_refuses_is_refused_up_front(tmp_path: Path, capsys) -> None:
    # the scenario is valid; the simulator node's own range for real_time_factor ends below 1e9
    rc = nodeset_cli.main(
        [
            str(SCENARIO),
            "--set",
            "duration=3",
            "--pacing",
            "realtime",
            "--real-time-factor",
            "1e9",
            "--out",
            str(tmp_path),
            "--domain-id",
            str(_domain()),
        ]
    )
    err = capsys.readouterr().err
    assert rc == 2
    assert "vessel_sim_node would refuse the scenario" in err and "real_time_factor" in err
    assert not (tmp_path / "logs").exists()  # no node was started


def test_an_absurd_gain_is_refused_by_the_scenario_and_the_node_alike(tmp_path: Path, capsys) -> None:
    # one declaration of the gains serves both: no gain the scenario takes is one the node refuses
    rc = nodeset_cli.main(
        [
            str(SCENARIO),
            "--set",
            "controller.gains.k_x=1e12",
            "--set",
            "duration=3",
            "--out",
            str(tmp_path),
            "--domain-id",
            str(_domain()),
        ]
    )
    assert rc == 2
    assert "controller.gains.k_x: expected a number <= 1000000000.0" in capsys.readouterr().err
    assert not (tmp_path / "logs").exists()


def test_node_exiting_at_start_up_is_reported_with_its_log(tmp_path: Path) -> None:
    data, base = load_scenario_dict(SCENARIO, ["duration=3"])
    sc = scenario_from_dict(data, base)
    # a parameter the simulator refuses, given past the up-front check
    exp = experiment.Experiment(
        sc, base, tmp_path, domain_id=_domain(), record=False, param_overrides={"sim": {"real_time_factor": 1e9}}
    )
    with pytest.raises(ValueError, match="vessel_sim_node would refuse the scenario: .*real_time_factor"):
        exp.validate()
    exp.open()
    try:
        result = exp.run()
    finally:
        exp.close()
    assert not result.ok and not result.completed and result.error is not None
    assert result.error.startswith("sim (vessel_sim_node) exited at start-up with code 1")
    assert "did not appear" not in result.error
    assert "cannot start" in result.error and "real_time_factor" in result.error  # the log's last lines
