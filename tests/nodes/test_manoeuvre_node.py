"""manoeuvre_node over real DDS in its own process: the plan's wrench on wrench_cmd, zero without odometry;
and ``iqv-experiment --no-sim --manoeuvre``: the plan against a driver (tests/nodes/fake_driver.py), recorded.

The expected wrench is the pure programme's (iqv_controller.manoeuvres), whose levels
tests/unit/test_identification.py checks against the definitions; here the node must publish them
in the body frame of its convention, start the plan at the first odometry, hold zero while
the odometry is stale, survive a non-finite message, and refuse a bad plan naming it.
"""

from __future__ import annotations

import math
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
import yaml

from iqv_controller.manoeuvres import Manoeuvre, plan_from_config
from iqv_metrics.bag.reader import read_recording
from iqv_metrics.identification import cli as identify_cli
from iqv_metrics.identification.data import load_record
from iqv_metrics.nodeset import cli as nodeset_cli
from iqv_metrics.nodeset import parameters, processes
from iqv_metrics.nodeset.driver import DriverExperiment
from iqv_metrics.scenario import load_scenario_dict, scenario_from_dict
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


# ---------------------------------------------------------------------------
# iqv-experiment --no-sim --manoeuvre: the plan against a driver, recorded for iqv-identify
# ---------------------------------------------------------------------------
CATAMARAN = load_vessel(ROOT / "config" / "vessels" / "catamaran_usv.yaml")
DRIVER_PLAN = (
    Manoeuvre("speed_steps", duration=3.0, surge=0.8, period=0.5),
    Manoeuvre("prbs", duration=3.0, surge=0.8, yaw=0.8, period=0.5, seed=2),
)


def start_driver(tmp_path, domain: int) -> processes.NodeProcess:
    """tests/nodes/fake_driver.py: the catamaran's plant at 20 Hz of the wall clock, 0.1 s command latency."""
    cmd = [sys.executable, str(ROOT / "tests" / "nodes" / "fake_driver.py"), "--vessel", "catamaran_usv.yaml"]
    cmd += ["--rate", "20", "--latency", "0.1", "--noise", "0.05", "--truth", str(tmp_path / "truth.jsonl")]
    log = open(tmp_path / "driver.log", "wb")
    popen = subprocess.Popen(cmd, env=node_env(domain), stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
    log.close()
    return processes.NodeProcess("driver", cmd, tmp_path / "driver.log", popen)


def test_manoeuvre_mode_puts_manoeuvre_node_in_place_of_the_controller(tmp_path):
    """The node set of --no-sim --manoeuvre: recorder, allocator and manoeuvre_node with the plan and the vessel."""
    data, base = load_scenario_dict("catamaran_circle.yaml")
    scenario = scenario_from_dict(data, base)
    exp = DriverExperiment(scenario, base, tmp_path, record=True, manoeuvres=DRIVER_PLAN)
    assert set(exp.params) == {"recorder", "allocator", "manoeuvre"}
    m = exp.params["manoeuvre"]
    assert m["use_sim_time"] is False and m["vessel_file"].endswith("catamaran_usv.yaml")
    assert plan_from_config(yaml.safe_load(m["plan"]), "plan") == DRIVER_PLAN
    assert m["sample_period"] == scenario.control_period
    assert exp.params["recorder"]["all_topics"] is True  # the thruster commands too
    assert set(DriverExperiment(scenario, base, tmp_path).params) >= {"controller", "trajectory"}


def test_manoeuvre_option_errors_name_it(tmp_path, capsys):
    bad = tmp_path / "plan.yaml"
    bad.write_text("manoeuvres: [{programme: loop}]\n")
    common = ["catamaran_circle.yaml", "--no-record", "--out", str(tmp_path / "o")]
    assert nodeset_cli.main([*common, "--manoeuvre", str(bad)]) == 2  # without --no-sim
    assert "--manoeuvre: only with --no-sim" in capsys.readouterr().err
    assert nodeset_cli.main([*common, "--no-sim", "--manoeuvre", str(bad)]) == 2
    assert "--manoeuvre: " in (err := capsys.readouterr().err) and "manoeuvres[0].programme" in err
    assert nodeset_cli.main([*common, "--no-sim", "--manoeuvre", str(tmp_path / "none.yaml")]) == 2
    assert "--manoeuvre: " in capsys.readouterr().err
    assert not (tmp_path / "o" / "logs").exists() or not list((tmp_path / "o" / "logs").glob("*.log"))


@pytest.mark.full  # a 6 s plan against a 20 Hz driver process: 30-70 s with the nodes' start, stop and the fit
@pytest.mark.timeout(300)
def test_no_sim_manoeuvres_against_a_driver_record_what_iqv_identify_reads(tmp_path, capsys):
    """docs/from-your-boat.md steps 1 and 2 as commands: iqv-experiment --no-sim --manoeuvre, then iqv-identify."""
    domain = fresh_domain()
    driver = start_driver(tmp_path, domain)
    plan = tmp_path / "plan.yaml"
    plan.write_text(yaml.safe_dump({"manoeuvres": [m.to_dict() for m in DRIVER_PLAN]}))
    recording = tmp_path / "run.mcap"
    argv = ["catamaran_circle.yaml", "--no-sim", "--manoeuvre", str(plan), "--set", "vessel.file=catamaran_usv.yaml"]
    argv += ["--record", str(recording), "--domain-id", str(domain), "--out", str(tmp_path / "run")]
    try:
        code = nodeset_cli.main(argv)
    finally:
        processes.stop_process(driver)
    report = capsys.readouterr().out
    logs = "\n".join(p.read_text(errors="replace")[-1500:] for p in (tmp_path / "run" / "logs").glob("*.log"))
    assert code == 0, report + logs
    assert "a 6 s manoeuvre plan" in report and f"iqv-identify {recording}" in report, report
    assert "manoeuvre: plan_s 6.00" in report, report
    rec = read_recording(recording)
    assert (rec.manifest() or {}).get("manoeuvres") == [m.to_dict() for m in DRIVER_PLAN]
    counts = rec.message_counts()
    for topic in ("odom", "wrench_cmd", "wrench_applied", "thrusters/port/cmd", "thrusters/starboard/cmd"):
        found = rec.find_topic(topic)
        assert found is not None and counts[found] > 30, (topic, counts)  # 6 s at 20 Hz, on a loaded machine less
    # the commands: the plan's wrench, inside the limits box, nonzero while the plan ran
    lim = CATAMARAN.limits
    cmds = [conv.decode_wrench(m) for _, m in rec.decoded(rec.find_topic("wrench_cmd") or "")]
    assert all(abs(w.tau_u) <= lim.tau_u_max + 1e-9 and abs(w.tau_r) <= lim.tau_r_max + 1e-9 for w in cmds)
    assert sum(1 for w in cmds if w.tau_u != 0.0) > 30  # 5.5 s of nonzero surge at 20 Hz, fewer when loaded
    # ready for iqv-identify: from the recorded wrench, and from the per-thruster commands
    applied = load_record(recording)
    rebuilt = load_record(recording, thrusters=tuple(replace(t, time_constant=0.0) for t in CATAMARAN.thrusters))
    assert len(applied) > 60 and rebuilt.delivered
    n = min(len(applied), len(rebuilt))
    # without the lag the rebuilt wrench is the allocated one: the same but where a level changes (a grid step)
    diff = np.abs(applied.tau[-n:] - rebuilt.tau[-n:])
    assert np.median(diff[:, 0]) < 1e-6 * lim.tau_u_max and np.median(diff[:, 1]) < 1e-6 * lim.tau_r_max
    out = tmp_path / "my_boat.yaml"
    fit = ["--prior", "catamaran_usv.yaml", "--thrusters", "catamaran_usv.yaml", "--latency", "0.1", "--horizon", "2"]
    assert identify_cli.main([str(recording), "--out", str(out), *fit]) == 0, capsys.readouterr().err
    assert load_vessel(out).thrusters == CATAMARAN.thrusters
