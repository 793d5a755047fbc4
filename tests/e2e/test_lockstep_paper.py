"""Acceptance: a lockstep run through separate processes equals the offline sampled run to 1e-9
relative in every metric.

The default tier runs 20 s of two scenarios that between them cover both vessels, both
trajectories, both disturbance types and both frame conventions of the topics (ENU/FLU and
NED/FRD); the full tier (make test-full) adds the other vessel x trajectory families at 20 s and
runs all 8 paper scenarios at full length (200 s / 500 s).
"""

from __future__ import annotations

import time

import pytest

from e2e_util import PAPER_SCENARIOS, describe, max_rel_diff, offline_metrics, run_nodes

SHORT = ["duration=20"]
#: two scenarios that differ in vessel, trajectory, disturbance and frame convention; the first in the long
#: tier, since tests/e2e/test_lockstep_recorded.py runs SIRENE's linear path in enu against offline by default
FAMILIES = [
    pytest.param("sirene_linear_const", "enu", marks=pytest.mark.full, id="sirene_linear_const-enu"),
    pytest.param("kambara_cycloid_var", "ned", id="kambara_cycloid_var-ned"),
]
#: the other vessel x trajectory families (full tier)
MORE_FAMILIES = [
    ("sirene_cycloid_var", "ned"),
    ("kambara_linear_var", "ned"),
    ("kambara_cycloid_const", "enu"),
]
#: what the simulator and the controller log at start-up for each convention
FRAMES_LOGGED = {
    "enu": ("frames enu (odom/base_link)", "wrench in enu (base_link)"),
    "ned": ("frames ned (odom_ned/base_link_frd)", "wrench in ned (base_link_frd)"),
}


def _check_lockstep_equals_offline(name, tmp_path, record_property, sets=None, convention="enu") -> None:
    start = time.monotonic()
    res = run_nodes(name, tmp_path, sets, convention=convention)
    wall = time.monotonic() - start
    assert res.ok, describe(res)
    # the nodes really published in that convention
    sim_frames, controller_frames = FRAMES_LOGGED[convention]
    assert sim_frames in (tmp_path / "logs" / "vessel_sim.log").read_text()
    assert controller_frames in (tmp_path / "logs" / "iqv_controller.log").read_text()
    assert int(res.sim_stats["timeouts"]) == 0, describe(res)
    assert int(res.sim_stats["steps"]) == res.scenario.steps
    offline = offline_metrics(name, sets)
    worst, key = max_rel_diff(res.metrics, offline)
    record_property("max_rel_diff", worst)
    record_property("steps_per_s", res.sim_stats.get("steps_per_s"))
    print(
        f"{name}: max relative difference {worst:.3g} ({key}), {res.sim_stats.get('steps_per_s')} steps/s, "
        f"wall {wall:.1f} s"
    )
    assert worst <= 1e-9, f"{key}: node set {res.metrics[key]!r} vs offline {offline[key]!r}"


@pytest.mark.parametrize("name,convention", FAMILIES)
def test_lockstep_run_equals_offline_sampled(name, convention, tmp_path, record_property):
    _check_lockstep_equals_offline(name, tmp_path, record_property, SHORT, convention)


@pytest.mark.full
@pytest.mark.parametrize("name,convention", MORE_FAMILIES)
def test_more_families_lockstep_equals_offline_sampled(name, convention, tmp_path, record_property):
    _check_lockstep_equals_offline(name, tmp_path, record_property, SHORT, convention)


@pytest.mark.full
@pytest.mark.timeout(600)
@pytest.mark.parametrize("name", PAPER_SCENARIOS)
def test_full_length_lockstep_run_equals_offline_sampled(name, tmp_path, record_property):
    _check_lockstep_equals_offline(name, tmp_path, record_property)


@pytest.mark.full  # ~7 s
def test_plant_saturation_and_applied_wrench(tmp_path):
    """With thrust saturation the simulator clips, publishes wrench_applied, and MIAC uses it."""
    sets = ["duration=20", "plant_saturation=true"]
    res = run_nodes("kambara_cycloid_var", tmp_path, sets)
    assert res.ok, describe(res)
    s = res.series.series
    assert max(abs(s["tau_u_applied"])) <= 140.0 < max(abs(s["tau_u"]))  # clipped, the command was not
    worst, key = max_rel_diff(res.metrics, offline_metrics("kambara_cycloid_var", sets))
    assert worst <= 1e-9, key
