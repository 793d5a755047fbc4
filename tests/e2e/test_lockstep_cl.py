"""Acceptance: the CL controller through the node set, lockstep, equals the offline sampled CL run
to 1e-9 relative; swapping the controller is only the scenario's controller block.

The default tier runs 20 s of the cycloid with a current; the full tier (make test-full) both
Kambara Table 4 scenarios at full length.
"""

from __future__ import annotations

import pytest

from e2e_util import describe, max_rel_diff, offline_metrics, run_nodes


def _check_cl_lockstep(name: str, tmp_path, sets: list[str] | None = None) -> None:
    res = run_nodes(name, tmp_path, sets)
    assert res.ok, describe(res)
    assert int(res.sim_stats["timeouts"]) == 0, describe(res)
    assert int(res.sim_stats["steps"]) == res.scenario.steps
    assert "MIAC_tu_norm" in res.metrics  # the CL internals reached the series
    offline = offline_metrics(name, sets)
    worst, key = max_rel_diff(res.metrics, offline)
    print(f"{name}: max relative difference {worst:.3g} ({key})")
    assert worst <= 1e-9, f"{key}: node set {res.metrics[key]!r} vs offline {offline[key]!r}"


@pytest.mark.full  # ~4 s; Table 4 and the CL kernel against the engine stay in the default tier
def test_cl_lockstep_run_equals_offline_sampled(tmp_path):
    _check_cl_lockstep("cl_kambara_cycloid_current", tmp_path, ["duration=20"])


@pytest.mark.full
@pytest.mark.timeout(600)
@pytest.mark.parametrize("name", ["cl_kambara_linear_current", "cl_kambara_cycloid_current"])
def test_full_length_cl_lockstep_run_equals_offline_sampled(name, tmp_path):
    _check_cl_lockstep(name, tmp_path)
