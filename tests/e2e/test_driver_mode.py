"""Driver mode on the wall clock: the node set without the simulator against an external driver process.

The driver (tests/nodes/fake_driver.py) is the project's plant model of the
example catamaran stepping at 20 Hz of the wall clock, with 100 ms command
latency, the propellers' 0.2 s lag and limits, and 5 cm (1 sigma) GNSS-like
position noise on the odometry it publishes. ``iqv-experiment --no-sim``'s
runner starts the thrust allocator, the controller (config/real_vessel gains)
and the trajectory against it. The score is the *true* position error (the
driver's noiseless state at each odometry stamp against the reference sample
the controller used at that stamp): it must stay bounded and shrink from the
1.4 m start offset. No timing is asserted; the figures are printed.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from iqv_metrics.nodeset import cli as nodeset_cli
from iqv_metrics.nodeset import processes
from iqv_metrics.nodeset.driver import DriverExperiment
from iqv_metrics.scenario import load_scenario_dict, scenario_from_dict
from iqv_vessel_sim.ros.conversions import decode_named_scalars, stamp_ns

from node_harness import ROOT, fresh_domain, node_env

GAINS = ("k_x", "k_psi", "lambda_1", "lambda_2", "Gamma_1", "Gamma_2", "beta_1", "beta_2", "gamma")


def real_vessel_gains() -> dict[str, float]:
    import yaml

    doc = yaml.safe_load((ROOT / "config" / "real_vessel" / "catamaran_controller.yaml").read_text())
    return doc["iqv_controller"]["ros__parameters"]["gains"]


def test_scenario_gains_are_the_real_vessel_files():
    data, _ = load_scenario_dict("catamaran_circle.yaml")
    assert {k: float(v) for k, v in data["controller"]["gains"].items()} == real_vessel_gains()


@pytest.mark.full  # 12 s of wall clock and a 20 Hz driver process: the long tier
def test_wall_clock_run_against_a_20_hz_driver_keeps_tracking(tmp_path: Path):
    domain = fresh_domain()
    truth_file = tmp_path / "truth.jsonl"
    driver_cmd = [
        sys.executable,
        str(ROOT / "tests" / "nodes" / "fake_driver.py"),
        "--vessel",
        "catamaran_usv.yaml",
        "--start",
        "9.0",
        "-1.0",
        "1.5708",
        "--rate",
        "20",
        "--latency",
        "0.1",
        "--noise",
        "0.05",
        "--truth",
        str(truth_file),
    ]
    log = open(tmp_path / "driver.log", "wb")
    driver = processes.NodeProcess(
        "driver",
        driver_cmd,
        tmp_path / "driver.log",
        subprocess.Popen(
            driver_cmd, env=node_env(domain), stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL
        ),
    )
    log.close()
    data, base = load_scenario_dict("catamaran_circle.yaml", ["duration=12"])
    scenario = scenario_from_dict(data, base)
    exp = DriverExperiment(scenario, base, tmp_path / "run", domain_id=domain, record=False)
    try:
        exp.open()
        result = exp.run()
        assert exp.recorder is not None
        internals = exp.recorder.messages("internals")
    finally:
        exp.close()
        processes.stop_process(driver)
    logs = "\n".join(p.log_path.read_text(errors="replace")[-2000:] for p in result.processes)
    assert result.error is None and result.completed and not result.problems, (result.error, result.problems, logs)
    assert driver.exit_code == 0, (tmp_path / "driver.log").read_text()

    truth = {row["ns"]: row for row in map(json.loads, truth_file.read_text().splitlines())}
    t, err = [], []
    for msg in internals:
        ns = stamp_ns(msg.header.stamp)
        row = truth.get(ns)
        if row is None:
            continue
        s = decode_named_scalars(msg)
        t.append(ns * 1e-9)
        err.append(math.hypot(row["x"] - s["x_d"], row["y"] - s["y_d"]))
    t_arr, e = np.array(t) - t[0], np.array(err)
    assert len(e) > 150, f"only {len(e)} controller samples matched the driver's states"
    last = e[t_arr >= t_arr[-1] - 4.0]
    alloc = result.sim_stats  # the allocator's statistics in driver mode
    print(
        f"driver mode: {len(e)} samples, true error start {e[0]:.3f} m, max {e.max():.3f} m, "
        f"RMS {np.sqrt(np.mean(e * e)):.3f} m, RMS of the last 4 s {np.sqrt(np.mean(last * last)):.3f} m; "
        f"controller {result.controller_stats.get('samples')} samples, zero wrenches "
        f"{result.controller_stats.get('zero_wrenches')}; allocator {alloc}"
    )
    assert np.all(np.isfinite(e))
    # Bounded: the vessel starts at rest, 1.4 m off a path moving at 1 m/s, and more when a loaded machine
    # delays the controller's first window (the path moves on meanwhile); it never falls far behind that start.
    assert e.max() < e[0] + 2.0
    assert np.sqrt(np.mean(last * last)) < 0.6 * e[0]  # and it closes in on the path
    assert int(alloc.get("rejected_commands", "1")) == 0 and int(alloc.get("commands", "0")) > 100


def test_no_sim_without_a_driver_says_so(tmp_path: Path, capsys):
    code = nodeset_cli.main(
        [
            "catamaran_circle.yaml",
            "--no-sim",
            "--driver-timeout",
            "1",
            "--no-record",
            "--domain-id",
            str(fresh_domain()),
            "--out",
            str(tmp_path),
        ]
    )
    out = capsys.readouterr().out
    assert code == 1
    assert "no vessel driver: nothing published odom within 1.0 s" in out
    assert not list((tmp_path / "logs").glob("*.log"))  # no node was started
