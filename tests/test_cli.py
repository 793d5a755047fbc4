"""iqv-offline and iqv-reproduce as a user runs them (in-process entry points)."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from iqv_metrics.experiments import offline_cli

from iqv_metrics.experiments import reproduce
from iqv_metrics.evaluation.metrics import METRIC_KEYS

ROOT = Path(__file__).resolve().parents[1]


def test_offline_json_uses_reference_keys(capsys) -> None:
    rc = offline_cli.main([str(ROOT / "config/scenarios/kambara_linear_const.yaml"), "--set", "duration=5", "--json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert set(METRIC_KEYS) <= set(out)
    assert out["coupling"] == "sampled"


def test_offline_table_and_limit_report(capsys) -> None:
    assert offline_cli.main(["kambara_cycloid_const.yaml", "--set", "duration=3"]) == 0
    text = capsys.readouterr().out
    assert "MIAC   tau_u" in text and "time above" in text


def test_offline_bad_value_exit_2_names_field(capsys) -> None:
    assert offline_cli.main(["kambara_linear_const.yaml", "--set", "controller.gains.k_psi=0"]) == 2
    assert "controller.gains.k_psi: expected a number > 0" in capsys.readouterr().err


def test_bad_error_rotation_exit_2_names_field(capsys) -> None:
    from iqv_metrics.experiments import experiment

    bad = ["kambara_linear_const.yaml", "--set", "controller.error_rotation=degrees"]
    assert offline_cli.main(bad) == 2
    assert "controller.error_rotation: expected one of heading, heading_degrees" in capsys.readouterr().err
    assert experiment.main(bad) == 2  # refused before any node starts
    assert "controller.error_rotation: expected one of heading, heading_degrees" in capsys.readouterr().err


def test_offline_bad_set_syntax(capsys) -> None:
    assert offline_cli.main(["kambara_linear_const.yaml", "--set", "dt"]) == 2
    assert "expected dotted.key=value" in capsys.readouterr().err


def test_offline_missing_file(capsys) -> None:
    assert offline_cli.main(["no_such_scenario.yaml"]) == 2
    assert "not found" in capsys.readouterr().err


def test_offline_diverged_exit_3(capsys) -> None:
    rc = offline_cli.main(["sirene_linear_const.yaml", "--set", "start_pose=[2.0, -3.0, -0.5]"])
    assert rc == 3
    assert "diverged at t = " in capsys.readouterr().out


def test_reproduce_writes_report(tmp_path, capsys) -> None:
    out = tmp_path / "reproduction.md"
    assert reproduce.main(["--out", str(out)]) == 0
    text = out.read_text()
    assert "## Table 2: SIRENE" in text and "## Table 3: Kambara" in text
    assert "S(0) = 0" in text  # the documented departure from the text
    # Kambara MIAC tau_u reproduces to 1% (spec/interpretation.md)
    assert "| MIAC tau_u (N) | 64.65 / 64.67 / 1.00 |" in text
    assert "## Table 4: the CL comparison controller" in text and "## IQV and CL side by side" in text
    printed = capsys.readouterr().out
    assert "Table 3: Kambara" in printed
