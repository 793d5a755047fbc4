"""The series of a recorded experiment is read from recorder_node's file (Experiment.series_of_run): the
offline run written as the node set's messages reads back sample for sample, a file that stops short of t_n
makes the run incomplete, naming each stream and how far it goes, and an unreadable file says so."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from iqv_metrics.nodeset.experiment import Experiment
from iqv_metrics.offline.engine import run
from iqv_metrics.scenario import Scenario

from synth import short_scenario, write_run


def _experiment(tmp_path: Path, sc: Scenario) -> Experiment:
    return Experiment(sc, None, tmp_path, record=True)  # never opened: no process, no DDS


def test_the_series_is_the_recorded_runs(tmp_path: Path) -> None:
    sc = short_scenario(duration=3.0)
    exp = _experiment(tmp_path, sc)
    assert not exp.streams_in_process
    off = write_run(exp.recording_path, sc)
    series, completed, problem = exp.series_of_run(True, sc.steps * 30_000_000)
    assert completed and problem is None and series is not None
    assert series.check_grid(sc.dt, sc.steps) == []
    for name in ("t", "x", "y", "psi", "u", "r", "x_E", "y_E", "psi_e", "tau_u", "tau_r"):
        ref = off.series[name]
        assert np.max(np.abs(series.series[name] - ref)) <= 1e-12 * max(1.0, float(np.max(np.abs(ref)))), name


def test_a_file_short_of_the_end_makes_the_run_incomplete(tmp_path: Path) -> None:
    sc = short_scenario(duration=3.0)
    exp = _experiment(tmp_path, sc)
    result = run(sc)
    result.series = {k: v[:-10] for k, v in result.series.items()}  # the last 10 samples never written
    write_run(exp.recording_path, sc, result)
    series, completed, problem = exp.series_of_run(True, sc.steps * 30_000_000)
    assert not completed and series is not None and len(series.series["t"]) == sc.steps + 1 - 10
    last = (sc.steps - 10) * sc.dt
    assert problem is not None and "/odom (to t = " in problem and "/controller/internals (to t = " in problem
    assert f"to t = {last:.6g} s" in problem, problem
    # a diverged run is never complete, and its series is what the file holds
    series, completed, problem = exp.series_of_run(False, sc.steps * 30_000_000)
    assert not completed and problem is None and series is not None


def test_an_unreadable_file_says_so(tmp_path: Path) -> None:
    sc = short_scenario(duration=3.0)
    exp = _experiment(tmp_path, sc)
    exp.recording_path.write_bytes(b"not an MCAP file")
    series, completed, problem = exp.series_of_run(True, sc.steps * 30_000_000)
    assert series is None and not completed
    assert problem is not None and str(exp.recording_path) in problem and "cannot be read" in problem
