"""A perturbed plant through the node set: ``vessel.plant_scale`` reaches the simulator as factors
(its ``plant_scale.<key>`` parameters), the controller keeps the design vessel, and lockstep equals
the offline sampled run of the same scenario to 1e-9 relative in every metric.

Independent check that the factors acted: the unperturbed scenario's offline metrics differ.
"""

from __future__ import annotations

import pytest

from e2e_util import describe, max_rel_diff, offline_metrics, run_nodes

#: inertia, linear and quadratic damping, on a nonlinear-damping vessel (Kambara)
SCALE = "vessel.plant_scale={m11: 1.3, m33: 0.85, N_r: 0.8, X_abs_u_u: 1.2}"
SETS = ["duration=5", SCALE]


@pytest.mark.full  # ~7 s; its default-tier sibling: the vessel pipeline's factors (tests/unit/test_vessel_setup.py)
def test_plant_scale_lockstep_equals_offline(tmp_path):
    res = run_nodes("kambara_cycloid_var", tmp_path, SETS)
    assert res.ok, describe(res)
    assert int(res.sim_stats["timeouts"]) == 0, describe(res)
    assert int(res.sim_stats["steps"]) == res.scenario.steps
    offline = offline_metrics("kambara_cycloid_var", SETS)
    worst, key = max_rel_diff(res.metrics, offline)
    assert worst <= 1e-9, f"{key}: node set {res.metrics[key]!r} vs offline {offline[key]!r}"
    nominal = offline_metrics("kambara_cycloid_var", ["duration=5"])
    assert abs(nominal["RMS_e"] - offline["RMS_e"]) > 1e-6 * nominal["RMS_e"]
