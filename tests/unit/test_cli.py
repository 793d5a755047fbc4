"""iqv-offline and iqv-reproduce as a user runs them (in-process entry points); the checks of the
reproduction report are in the full tier (iqv-reproduce runs every paper scenario in both couplings,
both readings and Table 4)."""

from __future__ import annotations

import contextlib
import io
import json
import math
import re
from pathlib import Path

import pytest

from iqv_metrics.evaluation.metrics import METRIC_KEYS, METRIC_LABELS
from iqv_metrics.offline import cli as offline_cli
from iqv_metrics.offline.engine import run
from iqv_metrics.reproduction import reproduce
from iqv_metrics.reproduction.paper_tables import IQV_TABLES
from iqv_metrics.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]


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
    from iqv_metrics.nodeset import cli as nodeset_cli

    bad = ["kambara_linear_const.yaml", "--set", "controller.error_rotation=degrees"]
    assert offline_cli.main(bad) == 2
    assert "controller.error_rotation: expected one of heading, heading_degrees" in capsys.readouterr().err
    assert nodeset_cli.main(bad) == 2  # refused before any node starts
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


@pytest.fixture(scope="module")
def report(tmp_path_factory) -> tuple[str, str]:
    """(docs text written, stdout) of one iqv-reproduce run (about a minute of CPU)."""
    out = tmp_path_factory.mktemp("reproduce") / "reproduction.md"
    capture = io.StringIO()
    with contextlib.redirect_stdout(capture):
        assert reproduce.main(["--out", str(out)]) == 0
    return out.read_text(), capture.getvalue()


@pytest.mark.full  # iqv-reproduce runs every table: the long tier
@pytest.mark.timeout(900)
def test_reproduce_writes_report(report) -> None:
    text, printed = report
    assert "## Table 2: SIRENE" in text and "## Table 3: Kambara" in text
    assert "S(0) = 0" in text  # the documented departure from the text
    # Kambara MIAC tau_u reproduces to 1% in both readings (docs/interpretation.md)
    assert "| MIAC tau_u (N) | 64.65 / 64.67 (1.00) / 64.53 (1.00) / 64.77 (1.00) |" in text
    # the linearised loop: SIRENE's unstable yaw pair, Kambara's stable modes
    section = _section(text, "## Why SIRENE's cross-track and yaw cells")
    sirene, kambara = (r for r in _table_rows(section)[:2])
    assert sirene[0] == "SIRENE" and all(cell.startswith("+0.001") and "(yaw" in cell for cell in sirene[1:])
    assert kambara[0] == "Kambara" and all(cell.startswith("-0.00") for cell in kambara[1:])
    assert "## Table 4: the CL comparison controller" in text and "## IQV and CL side by side" in text
    assert "Table 3: Kambara" in printed


@pytest.mark.full  # iqv-reproduce runs every table: the long tier
@pytest.mark.timeout(900)
def test_committed_report_is_what_iqv_reproduce_writes(report) -> None:
    committed = (ROOT / "docs" / "reproduction.md").read_text()
    assert committed == report[0], "docs/reproduction.md is stale: run tools/ros-env iqv-reproduce"


def _section(text: str, title: str) -> str:
    start = text.index(title)
    end = text.find("\n## ", start + len(title))
    return text[start : end if end >= 0 else None]


def _table_rows(section: str) -> list[list[str]]:
    """The body rows of the first markdown table in a section, split into cells (escaped pipes kept)."""
    lines = section.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("|---")) + 1
    rows = []
    for line in lines[start:]:
        if not line.startswith("| "):
            break
        rows.append([c.strip() for c in re.split(r"(?<!\\)\|", line.strip().strip("|"))])
    return rows


def _cell_logs(rows: list[list[str]], vehicle: str, part: int) -> list[float]:
    """|ln(ours/paper)| of the printed cells (part 1: the first 'ours', 2: the second), not-scored ones out."""
    logs = []
    assert [r[0] for r in rows] == [
        f"{METRIC_LABELS[k][0]} {METRIC_LABELS[k][1].replace('|', chr(92) + '|')} ({METRIC_LABELS[k][2]})"
        for k in METRIC_KEYS
    ]
    for key, row in zip(METRIC_KEYS, rows, strict=True):
        for col, cell in zip(reproduce.COLUMNS, row[1:], strict=False):
            parts = cell.split(" / ")
            if "(not scored)" in parts[0]:
                continue
            ours = float(parts[part].split(" (")[0])
            logs.append(abs(math.log(ours / IQV_TABLES[f"{vehicle}_{col}"][key])))
    return logs


def _mean(xs: list[float]) -> float:
    return sum(xs) / len(xs)


@pytest.mark.full  # iqv-reproduce runs every table: the long tier
@pytest.mark.timeout(900)
def test_printed_scores_match_the_table_cells(report) -> None:
    """Each score line and the score table recomputed from the printed cells (4 digits: within 1e-3)."""
    text, printed = report
    logs = {}
    for vehicle, title in (("sirene", "## Table 2: SIRENE"), ("kambara", "## Table 3: Kambara")):
        section = _section(text, title)
        rows = _table_rows(section)
        logs[vehicle, "body"], logs[vehicle, "degrees"] = _cell_logs(rows, vehicle, 1), _cell_logs(rows, vehicle, 2)
        logs[vehicle, "sample"] = _cell_logs(rows, vehicle, 3)
        line = re.search(
            r"Score \(mean \|ln\(ours/paper\)\| over (\d+) cells.*body frame \*\*([\d.]+)\*\*, "
            r"degrees reading \*\*([\d.]+)\*\*, degrees \+ sample mean \*\*([\d.]+)\*\*",
            section,
        )
        assert line, section
        assert int(line.group(1)) == len(logs[vehicle, "body"]) == (43 if vehicle == "sirene" else 44)
        assert float(line.group(2)) == pytest.approx(_mean(logs[vehicle, "body"]), abs=1e-3)
        assert float(line.group(3)) == pytest.approx(_mean(logs[vehicle, "degrees"]), abs=1e-3)
        assert float(line.group(4)) == pytest.approx(_mean(logs[vehicle, "sample"]), abs=1e-3)
        assert line.group(0) in printed  # stdout shows the same line
    what_if = _table_rows(_section(text, "## What-if: the SIRENE yaw loop"))
    expected = {
        "body frame (the default)": (logs["sirene", "body"], logs["kambara", "body"]),
        "degrees in (17)-(18)": (logs["sirene", "degrees"], logs["kambara", "degrees"]),
        "degrees + sample mean": (logs["sirene", "sample"], logs["kambara", "sample"]),
    }
    for i, label in enumerate(reproduce.WHAT_IFS, start=1):
        expected[f"what-if: degrees + SIRENE {label}"] = (_cell_logs(what_if, "sirene", i), logs["kambara", "degrees"])
    rows = _table_rows(_section(text, "## Scores"))
    assert len(rows) == len(expected)
    for row, (label, (sirene, kambara)) in zip(rows, expected.items(), strict=True):
        assert row[0].startswith(label)
        assert float(row[1]) == pytest.approx(_mean(sirene), abs=1e-3), label
        assert float(row[2]) == pytest.approx(_mean(kambara), abs=1e-3), label
        assert float(row[3]) == pytest.approx(_mean(sirene + kambara), abs=1e-3), label
    # the pinned reading and the degrees reading give the addendum's figures (docs/interpretation.md)
    assert [row[1:4] for row in rows[:3]] == [
        ["0.389", "0.126", "0.256"],
        ["0.351", "0.113", "0.231"],
        ["0.341", "0.113", "0.226"],
    ]


@pytest.mark.full  # ~4 s
def test_gamma_55_what_if_with_bounds_w_times_nominal_gives_the_addendum_score(monkeypatch) -> None:
    """Why the Gamma_2-by-(55) what-if differs from the addendum (report notes): its bounds W x nominal."""
    from iqv_controller.iqv import IqvController

    # the law takes W/(1 - W) (the exact error of the (1 - W) model) from _ratio: give it W instead
    monkeypatch.setattr(IqvController, "_ratio", lambda self: 0.2)
    sets = ["coupling=continuous"] + reproduce.WHAT_IFS["Gamma_2 by (55), Gamma_1 = 0.1"]
    runs = {f"sirene_{c}": run(load_scenario(f"sirene_{c}.yaml", sets)) for c in reproduce.COLUMNS}
    assert f"{reproduce.score(('sirene',), runs):.3f}" == "0.210"
