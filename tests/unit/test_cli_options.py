"""The options the lab's commands share (iqv_metrics.evaluation.cli_options): one declaration, the same
refusals in every command that takes them."""

from __future__ import annotations

from pathlib import Path

import pytest

from iqv_metrics.analysis import cli as analysis_cli
from iqv_metrics.campaigns import cli as campaign_cli
from iqv_metrics.evaluation import evaluate_cli
from iqv_metrics.evaluation.cli_options import check_cluster_options
from iqv_metrics.nodeset import cli as nodeset_cli
from iqv_metrics.offline import cli as offline_cli
from iqv_metrics.tuning import cli as tuning_cli


@pytest.mark.parametrize(
    "parser", [analysis_cli.build_parser, evaluate_cli.build_parser, offline_cli.build_parser, nodeset_cli.build_parser]
)
def test_set_is_repeatable_in_command_line_order(parser) -> None:
    args = parser().parse_args(["x.yaml", "--set", "duration=5", "--set", "dt=0.1"])
    assert args.sets == ["duration=5", "dt=0.1"]
    assert parser().parse_args(["x.yaml"]).sets == []


def test_analyze_applies_its_set_overrides(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """iqv-analyze reads the same args.sets as the other commands: a bad override is refused naming it."""
    assert analysis_cli.main(["kambara_linear_const.yaml", "--set", "controller.gains.k_x=-1"]) == 2
    assert "controller.gains.k_x" in capsys.readouterr().err


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--workers", "-1"], "--workers: expected >= 0, got -1"),
        (["--scheduler", " "], "--scheduler: expected an address such as tcp://HOST:8786"),
    ],
)
def test_campaign_and_tune_refuse_the_same_cluster_options(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str], message: str
) -> None:
    out = tmp_path / "o"
    assert campaign_cli.main(["run", "start_pose_spread.yaml", "--out", str(out), *extra]) == 2
    assert message in capsys.readouterr().err
    assert tuning_cli.main(["sirene_iqv.yaml", "--out", str(out), *extra]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_where_the_runs_go_in_words() -> None:
    parser = tuning_cli.build_parser()
    assert check_cluster_options(parser.parse_args(["t.yaml", "--workers", "0"])) == "1 process (no Dask)"
    assert check_cluster_options(parser.parse_args(["t.yaml", "--workers", "3"])) == "3 Dask worker processes"
    words = check_cluster_options(parser.parse_args(["t.yaml", "--scheduler", "tcp://h:8786"]))
    assert words == "the Dask scheduler tcp://h:8786"


@pytest.mark.parametrize("module", ["iqv_metrics.campaigns.cli", "iqv_metrics.tuning.cli"])
def test_the_programs_exit_with_the_collector_frozen_and_their_status(module: str) -> None:
    """The entry points (command) hand main's status on, with the objects alive moved out of the
    collector's reach (the interpreter's collections at exit then skip numba's and Dask's); main itself,
    called by a caller that goes on, leaves the collector as it was."""
    import subprocess
    import sys

    code = (
        "import gc, sys\n"
        f"from {module} import command, main\n"
        "sys.argv = ['prog', '--help-not-an-option']\n"
        "try:\n"
        "    main(['--help-not-an-option'])\n"
        "except SystemExit as exc:\n"
        "    print('main', exc.code, gc.get_freeze_count())\n"
        "import unittest.mock as mock\n"
        f"with mock.patch('{module}.main', return_value=3):\n"
        "    print('command', command(), gc.get_freeze_count() > 0)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    assert out.stdout.split() == ["main", "2", "0", "command", "3", "True"], out.stdout + out.stderr
