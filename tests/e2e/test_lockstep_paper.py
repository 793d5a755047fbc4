"""Acceptance: each of the 8 paper scenarios, lockstep through separate processes, equals the
offline sampled run to 1e-9 relative in every metric (full scenarios: 200 s / 500 s)."""
from __future__ import annotations

import pytest

from e2e_util import PAPER_SCENARIOS, describe, max_rel_diff, offline_metrics, run_nodes


@pytest.mark.parametrize("name", PAPER_SCENARIOS)
def test_lockstep_run_equals_offline_sampled(name, tmp_path, record_property):
    res = run_nodes(name, tmp_path)
    assert res.ok, describe(res)
    assert int(res.sim_stats["timeouts"]) == 0, describe(res)
    assert int(res.sim_stats["steps"]) == res.scenario.steps
    offline = offline_metrics(name)
    worst, key = max_rel_diff(res.metrics, offline)
    record_property("max_rel_diff", worst)
    record_property("steps_per_s", res.sim_stats.get("steps_per_s"))
    print(f"{name}: max relative difference {worst:.3g} ({key}), {res.sim_stats.get('steps_per_s')} steps/s, "
          f"wall {res.test_wall_s:.1f} s")
    assert worst <= 1e-9, f"{key}: node set {res.metrics[key]!r} vs offline {offline[key]!r}"


def test_plant_saturation_and_applied_wrench(tmp_path):
    """With thrust saturation the simulator clips, publishes wrench_applied, and MIAC uses it."""
    sets = ["duration=20", "plant_saturation=true"]
    res = run_nodes("kambara_cycloid_var", tmp_path, sets)
    assert res.ok, describe(res)
    s = res.series.series
    assert max(abs(s["tau_u_applied"])) <= 140.0 < max(abs(s["tau_u"]))  # clipped, the command was not
    worst, key = max_rel_diff(res.metrics, offline_metrics("kambara_cycloid_var", sets))
    assert worst <= 1e-9, key
