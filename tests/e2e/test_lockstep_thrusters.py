"""The simulator with plant_thrusters (allocation + thruster lag in the plant), lockstep over DDS, equals the
offline sampled run with the option on: the catamaran USV example, 15 s."""
from __future__ import annotations

import numpy as np

from e2e_util import SCENARIOS, describe, max_rel_diff, offline_metrics, run_nodes

from iqv_metrics.experiments import engine
from iqv_metrics.experiments.scenario import load_scenario

SETS = ["duration=15", "plant_thrusters={yaw_weight: 2.0}", "plant_saturation=false"]


def test_catamaran_with_thrusters_lockstep_equals_offline_sampled(tmp_path):
    res = run_nodes("catamaran_circle", tmp_path, SETS)
    assert res.ok, describe(res)
    assert int(res.sim_stats["timeouts"]) == 0, describe(res)
    assert int(res.sim_stats["steps"]) == res.scenario.steps
    assert "saturated_port" in res.sim_stats and "saturated_starboard" in res.sim_stats
    offline = offline_metrics("catamaran_circle", SETS)
    worst, key = max_rel_diff(res.metrics, offline)
    print(f"catamaran_circle with plant_thrusters: max relative difference {worst:.3g} ({key})")
    assert worst <= 1e-9, f"{key}: node set {res.metrics[key]!r} vs offline {offline[key]!r}"
    # wrench_applied carried the achieved wrench of the allocation, sample for sample
    off = engine.run(load_scenario(SCENARIOS / "catamaran_circle.yaml", SETS)).series
    got = res.series.series
    for name in ("tau_u_applied", "tau_r_applied", "x", "y", "psi"):
        assert np.max(np.abs(got[name] - off[name])) <= 1e-9 * max(1.0, float(np.max(np.abs(off[name])))), name
    # ... which is not the plain command once the lag has acted (the plant really ran through the thrusters)
    plain = engine.run(load_scenario(SCENARIOS / "catamaran_circle.yaml", ["duration=15", "plant_saturation=false"]))
    assert abs(plain.metrics["RMS_e"] - offline["RMS_e"]) > 1e-4 * offline["RMS_e"]
