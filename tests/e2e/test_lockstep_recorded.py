"""A recorded lockstep run has recorder_node as the only recorder of the node set's streams: the
experiment's process reads /diagnostics during the run and the series from recorder_node's file after it,
and that series equals the offline sampled run sample for sample (1e-12), its metrics too.

The readers are the graph's, seen from this test's process while the run goes on in a thread.
"""

from __future__ import annotations

import threading
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from iqv_metrics.nodeset import experiment
from iqv_metrics.offline import engine

from e2e_util import SCENARIOS, describe, max_rel_diff
from node_harness import experiment_on

STREAMS = ("/odom", "/controller/internals", "/wrench_applied")
#: the name of an endpoint whose participant is not yet (or no longer) known to the graph
UNKNOWN = "_NODE_NAME_UNKNOWN_"


def test_a_recorded_run_has_one_recorder_and_the_offline_series(tmp_path: Path) -> None:
    exp = experiment_on(SCENARIOS / "sirene_linear_const.yaml", ["duration=5"], tmp_path, command_timeout=10.0)
    sc = exp.scenario
    out: dict[str, experiment.ExperimentResult] = {}
    readers: dict[str, set[str]] = {t: set() for t in (*STREAMS, "/diagnostics")}
    exp.open()
    try:
        thread = threading.Thread(target=lambda: out.setdefault("res", exp.run()), daemon=True)
        thread.start()
        node = exp._ros_node
        assert node is not None
        while thread.is_alive():  # every reader seen while the run lasts
            for topic, seen in readers.items():
                seen |= {i.node_name for i in node.get_subscriptions_info_by_topic(topic)} - {UNKNOWN}
            time.sleep(0.02)
        thread.join()
    finally:
        exp.close()
    res = out["res"]
    assert res.ok, describe(res)
    assert readers["/odom"] == {"iqv_controller", "recorder"}, readers
    assert readers["/controller/internals"] == {"recorder"}, readers
    assert "iqv_experiment" not in readers["/wrench_applied"] and "recorder" in readers["/wrench_applied"], readers
    assert "iqv_experiment" in readers["/diagnostics"], readers
    # the series, read from run.mcap: the offline sampled run's, sample for sample
    off = engine.run(replace(sc, coupling="sampled"))
    assert res.series is not None and res.recording is not None
    got = res.series.series
    assert len(got["t"]) == len(off.series["t"]) == sc.steps + 1
    for name in ("t", "x", "y", "psi", "u", "v", "r", "x_E", "y_E", "psi_e", "tau_u", "tau_r"):
        ref = off.series[name]
        assert np.max(np.abs(got[name] - ref)) <= 1e-12 * max(1.0, float(np.max(np.abs(ref)))), name
    worst, key = max_rel_diff(res.metrics, off.metrics)
    assert worst <= 1e-12, f"{key}: node set {res.metrics[key]!r} vs offline {off.metrics[key]!r}"
    assert res.recording_metrics == res.metrics  # iqv-metrics on the same file
