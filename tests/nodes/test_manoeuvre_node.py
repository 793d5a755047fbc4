"""manoeuvre_node over real DDS in its own process: the plan's wrench on wrench_cmd, zero without odometry.

The expected wrench is the pure programme's (iqv_controller.manoeuvres), whose levels
tests/unit/test_identification.py checks against the definitions; here the node must publish them
in the body frame of its convention, start the plan at the first odometry, hold zero while
the odometry is stale, survive a non-finite message, and refuse a bad plan naming it.
"""

from __future__ import annotations

import math

import pytest

from iqv_metrics.nodeset import parameters, processes
from iqv_vessel_sim import frames
from iqv_vessel_sim.model import load_vessel
from iqv_vessel_sim.ros import conversions as conv

from node_harness import ROOT, Probe, fresh_domain, log_text, node_env, stop, wait_exit, wait_for

KAMBARA = load_vessel(ROOT / "config" / "vessels" / "kambara.yaml")
PLAN = "[{programme: speed_steps, duration: 2.0, surge: 0.5, period: 0.4}]"


def start_manoeuvre(tmp_path, domain, **params):
    pfile = parameters.write_params_file(
        tmp_path / "manoeuvre.yaml", "manoeuvre", {"vessel_file": "kambara.yaml", "plan": PLAN, **params}
    )
    return processes.start_node(
        "manoeuvre", "iqv_controller", "manoeuvre_node", pfile, tmp_path / "manoeuvre.log", node_env(domain)
    )


def odometry(convention: str = frames.ENU, psi: float = 0.0, u: float = 0.0):
    msg = conv.new_odometry(frames.DEFAULT_WORLD_FRAME[convention], frames.DEFAULT_BODY_FRAME[convention])
    return conv.fill_odometry(msg, 0, convention, 0.0, 0.0, psi, u, 0.0, 0.0)


def surge_of(msg) -> float:
    return conv.decode_wrench(msg).tau_u


@pytest.mark.full  # ~4 s; the manoeuvre programmes' tests stay in the default tier
def test_the_plan_runs_from_the_first_odometry_and_stops_without_it(tmp_path):
    from geometry_msgs.msg import WrenchStamped

    domain = fresh_domain()
    proc = start_manoeuvre(tmp_path, domain)
    probe = Probe(domain)
    try:
        got = probe.listen("wrench_cmd", WrenchStamped)
        wait_for(lambda: len(got) >= 5, 30.0, "wrench_cmd before any odometry")
        assert all(surge_of(m) == 0.0 and conv.decode_wrench(m).tau_r == 0.0 for m in got)
        assert got[-1].header.frame_id == "base_link"
        pub = probe.publisher("odom", type(odometry()))
        levels = {0.5 * KAMBARA.limits.tau_u_max * f for f in (0.25, 0.5, 0.75, 1.0)}
        seen: set[float] = set()

        def step() -> bool:
            pub.publish(odometry())
            seen.update(round(surge_of(m), 9) for m in got[-3:])
            return {round(v, 9) for v in levels} <= seen

        wait_for(step, 30.0, "every speed-step level on wrench_cmd", poll=0.05)
        assert seen <= {round(v, 9) for v in levels} | {0.0}  # nothing but the plan's levels (and zero)
        bad = odometry()
        bad.twist.twist.linear.x = math.nan
        pub.publish(bad)  # dropped and counted, the node goes on
        n = len(got)
        wait_for(lambda: len(got) > n + 40, 30.0, "wrench_cmd after the odometry stopped")
        assert surge_of(got[-1]) == 0.0  # stale odometry (0.5 s) or the plan done: zero
        assert proc.popen.poll() is None, log_text(proc)
    finally:
        probe.close()
        code = stop(proc)
    assert code == 0, log_text(proc)
    text = log_text(proc)
    assert "rejected_odometry 1" in text, text
    assert "plan done" in text or "odometry stale" in text, text


def test_a_bad_plan_stops_the_start_naming_it(tmp_path):
    """(Each key's rule: tests/unit/test_identification.py; here, that the node refuses to start on one.)"""
    proc = start_manoeuvre(tmp_path, fresh_domain(), plan="[{programme: prbs, surge: 2}]")
    assert wait_exit(proc, 30.0) == 1
    assert "plan[0].surge" in log_text(proc)
