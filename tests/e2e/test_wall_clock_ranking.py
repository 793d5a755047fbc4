"""The tools' ranking of gain sets against the node set on the wall clock (iqv-tune --check-wall-clock),
reduced: five gain sets of the example catamaran, one held-out run each, 25 s (scored from 15 s on).

Each gain set is scored by the tuning objective offline (the held-out runs of
config/tuning/catamaran_iqv.yaml, the boat's noise, latency, 20 Hz control and thrusters) and
by the node set in separate processes paced by the wall clock (late commands held), recorded
to MCAP and scored from the file. The test asserts what a working prediction gives and a broken
one would not: the wall clock ranks the gain sets as the tools do (Spearman rho >= 0.7, Kendall's
tau significant at 10 %: at most one swapped pair of five), and better than the ideal loop's
prediction does (the same runs without the sensor model and the thrusters, under which the paper's
Kambara gains and the gains searched on the ideal loop look good and are not: a tool that stopped
modelling the boat's loop would rank like that). The deadline misses and the load are printed,
not asserted: they measure the machine. The full measurement is docs/tuning/catamaran_wall_clock/.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from iqv_metrics.tuning import cli as tuning_cli

ROOT = Path(__file__).resolve().parents[2]
GAIN_SETS = [
    "catamaran_iqv_shipped.yaml",
    "catamaran_iqv_tuned.yaml",
    "catamaran_iqv_ideal_tuned.yaml",
    "catamaran_iqv_sluggish.yaml",
    "kambara_iqv_eq70.yaml",
]


@pytest.mark.full  # five wall-clock runs of 25 s and a lockstep control, with start-ups: 6 min at load 18
@pytest.mark.timeout(1200)
def test_wall_clock_ranks_gain_sets_as_the_tools_predict(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "check"
    args = [str(ROOT / "config/tuning/catamaran_iqv.yaml"), "--check-wall-clock", *GAIN_SETS]
    args += ["--check-runs", "1", "--check-duration", "25", "--out", str(out), "--check-runs-dir", str(tmp_path)]
    load = os.getloadavg()[0]
    assert tuning_cli.main(args) == 0
    printed = capsys.readouterr()
    result = json.loads((out / "wall_clock.json").read_text())
    assert (out / "report.md").is_file() and (out / "plots" / "ranking.png").stat().st_size > 10_000
    rows = {r["label"]: r for r in result["rows"]}
    for label, r in rows.items():
        (run,) = r["water_runs"]
        assert run["cost"] is not None, (label, run["error"])
        assert (tmp_path / f"{label}_run000" / "run.mcap").is_file()  # scored from the recording
        print(
            f"{label}: tools {r['tools_same_runs']:.4f}, ideal {r['ideal']:.4f}, wall clock {r['water']:.4f}; "
            f"deadline misses {run['stats'].get('sim_deadline_misses')} of {run['stats'].get('ctrl_samples')}"
        )
    print(printed.out, f"load average at the start {load:.1f}")
    tools, ideal = result["agreement"]["tools_same_runs"], result["agreement"]["ideal"]
    assert tools is not None and tools["n"] == len(GAIN_SETS)
    assert tools["rho"] >= 0.7 and tools["tau_p"] <= 0.1, result["agreement"]
    assert ideal is None or ideal["rho"] < tools["rho"], result["agreement"]
