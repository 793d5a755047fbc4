"""The paper-compatibility rotation of (17)-(18) through the node set: iqv-experiment passes
controller.error_rotation to controller_node, and lockstep still equals the offline sampled run."""

from __future__ import annotations

import pytest

from e2e_util import describe, max_rel_diff, offline_metrics, run_nodes

SETS = ["duration=20", "controller.error_rotation=heading_degrees"]


@pytest.mark.full  # the default tier proves lockstep == offline on the four families; this option in the long tier
def test_degrees_rotation_lockstep_equals_offline_sampled(tmp_path):
    # SIRENE on the linear path: psi ~ 0.46 rad, where the two rotations differ
    res = run_nodes("sirene_linear_const", tmp_path, SETS)
    assert res.ok, describe(res)
    assert int(res.sim_stats["steps"]) == res.scenario.steps
    offline = offline_metrics("sirene_linear_const", SETS)
    worst, key = max_rel_diff(res.metrics, offline)
    assert worst <= 1e-9, f"{key}: node set {res.metrics[key]!r} vs offline {offline[key]!r}"
    # the node did use the option: the body-frame run is farther from it than 1e-9 by orders of magnitude
    body_worst, body_key = max_rel_diff(res.metrics, offline_metrics("sirene_linear_const", SETS[:1]))
    assert body_worst > 1e-4, body_key
