"""The simulator with plant_thrusters (allocation + thruster lag in the plant), lockstep over DDS, equals the
offline sampled run with the option on: the catamaran USV example, 10 s, recorded by recorder_node; iqv-metrics'
per-thruster report of the recording equals the engine's."""

from __future__ import annotations

import numpy as np
import pytest

from iqv_metrics.evaluation.evaluate_cli import evaluate_recording
from iqv_metrics.offline import engine
from iqv_metrics.scenario import load_scenario

from e2e_util import SCENARIOS, describe, max_rel_diff, offline_metrics, run_nodes

#: started 20 m off the circle without anti-windup, so that the propellers saturate ahead and astern
SETS = [
    "duration=10",
    "plant_thrusters={yaw_weight: 2.0}",
    "plant_saturation=false",
    "controller.anti_windup=false",
    "start_pose=[20.0, 5.0, 0.0]",
]


@pytest.mark.full  # lockstep with the thruster plant: the long tier (tests/unit/test_thruster_plant.py: the plant)
def test_catamaran_with_thrusters_lockstep_equals_offline_sampled(tmp_path):
    res = run_nodes("catamaran_circle", tmp_path, SETS, record=True)
    assert res.ok, describe(res)
    assert int(res.sim_stats["timeouts"]) == 0, describe(res)
    assert int(res.sim_stats["steps"]) == res.scenario.steps
    assert "saturated_port" in res.sim_stats and "saturated_starboard" in res.sim_stats
    offline = offline_metrics("catamaran_circle", SETS)
    worst, key = max_rel_diff(res.metrics, offline)
    print(f"catamaran_circle with plant_thrusters: max relative difference {worst:.3g} ({key})")
    assert worst <= 1e-9, f"{key}: node set {res.metrics[key]!r} vs offline {offline[key]!r}"
    # wrench_applied carried the achieved wrench of the allocation, sample for sample
    offline_run = engine.run(load_scenario(SCENARIOS / "catamaran_circle.yaml", SETS))
    off = offline_run.series
    got = res.series.series
    for name in ("tau_u_applied", "tau_r_applied", "x", "y", "psi"):
        assert np.max(np.abs(got[name] - off[name])) <= 1e-9 * max(1.0, float(np.max(np.abs(off[name])))), name
    # ... which is not the plain command once the lag has acted (the plant really ran through the thrusters)
    plain = engine.run(load_scenario(SCENARIOS / "catamaran_circle.yaml", SETS[:1] + SETS[2:]))
    assert abs(plain.metrics["RMS_e"] - offline["RMS_e"]) > 1e-4 * offline["RMS_e"]
    # the recording (the simulator's wrench_applied and the controller's internals) gives the engine's report
    assert res.recording is not None and res.recording_error is None, res.recording_error
    ev = evaluate_recording(res.recording)
    assert ev.thruster_source == "reallocated"
    assert not [w for w in ev.warnings if "wrench_applied differs" in w], ev.warnings
    assert any(e.time_forward > 0 for e in offline_run.thruster_limits)
    assert any(e.time_reverse > 0 for e in offline_run.thruster_limits)
    for a, b in zip(ev.thruster_limits, offline_run.thruster_limits, strict=True):
        assert a.name == b.name
        assert abs(a.time_forward - b.time_forward) < 1e-9 and abs(a.time_reverse - b.time_reverse) < 1e-9
    steps_at_limit = sum(int(res.sim_stats[f"saturated_{e.name}"]) for e in offline_run.thruster_limits)
    assert steps_at_limit > 0
