"""Killing the controller mid-run (SIGKILL, a crash): the simulator times out per design, goes to
zero thrust (its failsafe) and says so; a restarted controller resumes control; nothing crashes.

Until DDS drops the killed controller's endpoint (its participant lease) the
restarted one is a second publisher on wrench_cmd, and the simulator refuses
both (one commander only). The lease is shortened to 2 s here with a Fast DDS
profile (docs/simulator.md); Fast DDS's default is 20 s."""

from __future__ import annotations

import shutil
import signal
import subprocess
import time

import pytest

from iqv_metrics.nodeset import processes

from e2e_util import SCENARIOS
from node_harness import experiment_on, log_text, wait_for

LEASE_PROFILE = """<?xml version="1.0" encoding="UTF-8"?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="short_lease" is_default_profile="true">
    <rtps><builtin><discovery_config>
      <leaseDuration><sec>2</sec></leaseDuration>
      <leaseAnnouncement><sec>0</sec><nanosec>500000000</nanosec></leaseAnnouncement>
    </discovery_config></builtin></rtps>
  </participant>
</profiles>
"""


@pytest.mark.full  # ~10 s
@pytest.mark.timeout(300)  # its own waits add up to 250 s on a stalled machine
def test_kill_and_restart_the_controller(tmp_path, monkeypatch):
    profile = tmp_path / "short_lease.xml"
    profile.write_text(LEASE_PROFILE)
    monkeypatch.setenv("FASTRTPS_DEFAULT_PROFILES_FILE", str(profile))
    exp = experiment_on(
        SCENARIOS / "kambara_cycloid_var.yaml",
        ["duration=60"],
        tmp_path,
        command_timeout=0.25,
        param_overrides={"sim": {"diagnostics_period": 0.2}, "controller": {"diagnostics_period": 0.2}},
        record=False,
    )
    exp.open()
    rec = exp.recorder
    dt_ns = 30_000_000
    try:
        sim = exp.start("sim")
        traj = exp.start("trajectory")
        assert exp.wait_for_publishers("odom") and exp.wait_for_publishers("wrench_applied")
        wait_for(lambda: rec.last_ns["odom"] >= 0, 30.0, "t_0 at the recorder")
        first = exp.start("controller")
        wait_for(lambda: rec.last_ns["odom"] >= 5 * 10**9, 60.0, "t = 5 s")
        first.popen.send_signal(signal.SIGKILL)
        first.popen.wait(10.0)
        killed_at = rec.last_ns["odom"]
        killed_wall = time.monotonic()
        # Wait for the timeouts to show in /diagnostics (published on wall time; on a loaded machine
        # DDS may take a moment to notice the dead reader, so poll rather than sleep a fixed time).
        wait_for(
            lambda: (d := rec.diagnostics_of("vessel_sim")) and int(d.get("timeouts", "0")) >= 3 and d,
            30.0,
            "three lockstep timeouts in the simulator's /diagnostics",
        )
        assert "no command for t" in log_text(sim) and "zero thrust" in log_text(sim)
        during = rec.last_ns["odom"]
        elapsed = time.monotonic() - killed_wall
        assert during > killed_at, "the simulator must keep advancing on its timeouts"
        # ... but only one step per timeout of 0.25 s (plus the step in flight at the kill)
        assert during - killed_at <= (elapsed / 0.25 + 2) * dt_ns, (during - killed_at, elapsed)
        assert sim.alive() and traj.alive()
        # restart: control resumes, at full lockstep speed again
        second = exp.start("controller")
        # one commander again once the killed controller's endpoint is gone (lease 2 s)
        resumed = wait_for(
            lambda: (d := rec.diagnostics_of("vessel_sim"))
            and d.get("commander") == "/iqv_controller"
            and d.get("contested") == "False"
            and d.get("failsafe") == "False"
            and rec.last_ns["odom"] > during + 10 * dt_ns
            and d,
            60.0,
            "the restarted commander",
        )
        end_ns = exp.scenario.steps * dt_ns
        wait_for(lambda: rec.last_ns["internals"] >= end_ns, 120.0, "the end of the run after the restart")
        timeouts_end = int(
            wait_for(
                lambda: rec.diagnostics_of("vessel_sim").get("done") == "True" and rec.diagnostics_of("vessel_sim"),
                10.0,
                "final statistics",
            )["timeouts"]
        )
        # the restarted controller answered every step after it joined (a few timeouts while it started)
        series = rec.series()
        after = [ns for ns in series.stamps_ns if ns > during]
        assert len(after) > 1000 and after[-1] == end_ns
        assert timeouts_end < int(resumed["timeouts"]) + 40, (resumed, timeouts_end)
        ctrl_log = log_text(second)
        assert "IQV controller" in ctrl_log
    finally:
        codes = {}
        for key in ("controller", "trajectory", "sim"):
            if key in exp.processes:
                codes[key] = processes.stop_process(exp.processes[key])
        exp.close()
        if shutil.which("fastdds"):  # the killed process left its shared-memory files
            subprocess.run(["fastdds", "shm", "clean"], capture_output=True, timeout=30)
    assert codes == {"controller": 0, "trajectory": 0, "sim": 0}, codes
