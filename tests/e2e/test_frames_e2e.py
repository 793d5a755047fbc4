"""The same run with the topics in ENU/FLU (REP-103/105) and in NED/FRD (draft REP-156).

In the full tier: the default tier's lockstep runs already cover both conventions, each equal to
the offline run (test_lockstep_paper.py)."""

from __future__ import annotations

import pytest

from e2e_util import describe, max_rel_diff, offline_metrics, run_nodes

SETS = ["duration=20"]


@pytest.mark.full
def test_enu_and_ned_topics_give_the_same_metrics(tmp_path):
    enu = run_nodes("kambara_cycloid_var", tmp_path / "enu", SETS, convention="enu")
    ned = run_nodes("kambara_cycloid_var", tmp_path / "ned", SETS, convention="ned")
    assert enu.ok, describe(enu)
    assert ned.ok, describe(ned)
    # the nodes really published in the two conventions
    assert "frames ned (odom_ned/base_link_frd)" in (tmp_path / "ned" / "logs" / "vessel_sim.log").read_text()
    assert "wrench in ned (base_link_frd)" in (tmp_path / "ned" / "logs" / "iqv_controller.log").read_text()
    assert "frames enu (odom/base_link)" in (tmp_path / "enu" / "logs" / "vessel_sim.log").read_text()
    worst, key = max_rel_diff(enu.metrics, ned.metrics)
    assert worst <= 1e-9, key
    offline = offline_metrics("kambara_cycloid_var", SETS)
    for res in (enu, ned):
        worst, key = max_rel_diff(res.metrics, offline)
        assert worst <= 1e-9, key
