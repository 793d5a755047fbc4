"""iqv-experiment refuses what a node would refuse before starting anything, and names a node that
exits at start-up at once, with its log's last lines."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

from iqv_metrics.experiments import experiment
from iqv_metrics.experiments.scenario import load_scenario_dict, scenario_from_dict

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "config" / "scenarios" / "sirene_linear_const.yaml"


def _domain() -> int:
    return int(os.environ.get("ROS_DOMAIN_ID", "123"))


def test_a_gain_the_controller_node_refuses_is_refused_up_front(tmp_path: Path, capsys) -> None:
    # the scenario schema takes any positive gain; the controller node's parameter range ends at 1e9
    data, base = load_scenario_dict(SCENARIO, ["controller.gains.k_x=1e12", "duration=3"])
    scenario_from_dict(data, base)
    rc = experiment.main([str(SCENARIO), "--set", "controller.gains.k_x=1e12", "--set", "duration=3",
                          "--out", str(tmp_path), "--domain-id", str(_domain())])
    err = capsys.readouterr().err
    assert rc == 2
    assert "controller_node would refuse the scenario" in err and "gains.k_x" in err
    assert not (tmp_path / "logs").exists()  # no node was started


def test_node_exiting_at_start_up_is_reported_with_its_log(tmp_path: Path) -> None:
    data, base = load_scenario_dict(SCENARIO, ["duration=3"])
    sc = scenario_from_dict(data, base)
    # a parameter the simulator refuses, given past the up-front check
    exp = experiment.Experiment(sc, base, tmp_path, domain_id=_domain(), record=False,
                                param_overrides={"sim": {"real_time_factor": 1e9}})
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
