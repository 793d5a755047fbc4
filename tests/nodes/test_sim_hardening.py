"""The simulator over real DDS (its own process) against hostile or unlucky commanders.

The test process plays the controller (a Probe answering every odometry
sample) and, in a second DDS participant, an intruder. Checked: the failsafe
(zero thrust after command_timeout, in lockstep and in real time, resuming on
fresh commands), one commander (refuse, zero thrust, ERROR, recover), bad
stamps and values (rejected and counted, the run goes on), and the warning
when the requested real-time factor is not kept.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from itertools import pairwise

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile, ReliabilityPolicy

from iqv_metrics.nodeset.processes import NodeProcess
from iqv_vessel_sim.ros import conversions as conv

from node_harness import Probe, fresh_domain, log_text, start, stop, wait_exit, wait_for

DT = 0.03
DT_NS = 30_000_000
TAU = (50.0, 2.0)  # the commander's wrench (tau_u N, tau_r N m), FRD


class Commander:
    """Answers every odometry sample with TAU at its stamp while ``answering`` is set."""

    def __init__(self, probe: Probe, stamp_offset_ns: int = 0) -> None:
        self.probe = probe
        self.answering = threading.Event()
        self.answering.set()
        self.offset = stamp_offset_ns
        self.pub = probe.publisher("wrench_cmd", WrenchStamped)
        self.odom: list[Odometry] = []
        self.applied = probe.listen("wrench_applied", WrenchStamped)
        self.diag = probe.listen("/diagnostics", DiagnosticArray)
        self._msg = conv.new_wrench("base_link")
        probe.node.create_subscription(
            Odometry, "odom", self._on_odom, QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        )

    def _on_odom(self, msg: Odometry) -> None:
        self.odom.append(msg)
        if self.answering.is_set():
            ns = conv.stamp_ns(msg.header.stamp) + self.offset
            self.pub.publish(conv.fill_wrench(self._msg, ns, "enu", *TAU))

    def sim(self) -> tuple[dict[str, str], int]:
        """The newest simulator statistics and their level."""
        for msg in reversed(list(self.diag)):
            for name, values in conv.decode_diagnostics(msg).items():
                if name.endswith("vessel_sim"):
                    return values, int(values["level"])
        return {}, -1

    def applied_after(self, ns: int) -> list[tuple[int, float, float]]:
        out = []
        for m in list(self.applied):
            w = conv.decode_wrench(m)
            if w.stamp_ns > ns:
                out.append((w.stamp_ns, w.tau_u, w.tau_r))
        return out

    def newest_odom_ns(self) -> int:
        return max((conv.stamp_ns(m.header.stamp) for m in list(self.odom)), default=-1)

    def stall(self, steps: int, what: str) -> int:
        """Stop answering and wait for ``steps`` more steps; the newest odometry stamp (ns) when it stopped."""
        self.answering.clear()
        stalled_at = self.newest_odom_ns()
        wait_for(lambda: self.newest_odom_ns() >= stalled_at + steps * DT_NS, 10.0, what)
        return stalled_at

    def wait_tau_steps(self, after_ns: int, n: int, timeout: float, what: str) -> None:
        """Wait for ``n`` steps after ``after_ns`` to have applied TAU (the commander steering)."""
        wait_for(lambda: len([w for w in self.applied_after(after_ns) if is_tau(w)]) >= n, timeout, what)

    def resume(self) -> None:
        """Answer again, until five steps have applied TAU."""
        self.answering.set()
        self.wait_tau_steps(self.newest_odom_ns(), 5, 10.0, "commands again")


def run_sim(tmp_path, **params):
    domain = fresh_domain()
    base = {
        "vessel_file": "kambara.yaml",
        "dt": DT,
        "diagnostics_period": 0.1,
        "start_pose": [-5.0, 12.0, 0.0],
        "startup_republish_period": 0.05,
    }
    base.update(params)
    proc = start("sim", base, tmp_path, domain)
    return proc, domain


def stopped(proc) -> None:
    code = stop(proc)
    assert code == 0, log_text(proc)


@contextmanager
def commanded_sim(tmp_path, **params) -> Iterator[tuple[NodeProcess, int, Commander]]:
    """The simulator with these parameters and a Commander answering it: (process, DDS domain, commander);
    afterwards the simulator must stop with exit code 0."""
    proc, domain = run_sim(tmp_path, **params)
    probe = Probe(domain)
    try:
        yield proc, domain, Commander(probe)
    finally:
        probe.close()
        stopped(proc)


def is_tau(w) -> bool:
    return abs(w[1] - TAU[0]) < 1e-9 and abs(w[2] - TAU[1]) < 1e-9


def test_lockstep_failsafe_zero_thrust_then_resumes(tmp_path):
    with commanded_sim(tmp_path, command_timeout=0.1) as (proc, _, c):
        wait_for(lambda: c.newest_odom_ns() >= 10 * DT_NS, 30.0, "ten lockstep steps")
        stalled_at = c.stall(4, "steps on the watchdog")
        lost = [w for w in c.applied_after(stalled_at + DT_NS)]
        assert lost and all(w[1:] == (0.0, 0.0) for w in lost), lost  # today: the last command held
        wait_for(lambda: c.sim()[0].get("failsafe") == "True", 5.0, "failsafe in /diagnostics")
        assert c.sim()[1] == conv.DIAG_WARN
        c.resume()
        wait_for(lambda: c.sim()[0].get("failsafe") == "False", 5.0, "failsafe off")
        assert int(c.sim()[0]["failsafe_steps"]) >= 3
        assert "failsafe" in log_text(proc) and "failsafe off" in log_text(proc)


@pytest.mark.parametrize("deadline", ["hold", pytest.param("wait", marks=pytest.mark.full)])  # wait: ~4 s
def test_realtime_failsafe_zero_thrust_then_resumes(tmp_path, deadline):
    with commanded_sim(tmp_path, pacing="realtime", command_timeout=0.15, real_time_deadline=deadline) as (_, _, c):
        wait_for(lambda: c.newest_odom_ns() >= 15 * DT_NS, 30.0, "real-time steps")
        stalled_at = c.stall(15, "steps without commands")
        late = c.applied_after(stalled_at + 8 * DT_NS)  # 0.15 s = 5 steps after the last command
        assert late and all(w[1:] == (0.0, 0.0) for w in late), late  # today: held for good
        c.resume()


def test_bad_stamps_and_values_are_rejected_and_the_run_goes_on(tmp_path):
    with commanded_sim(tmp_path, command_timeout=5.0) as (proc, _, c):
        wait_for(lambda: c.newest_odom_ns() >= 5 * DT_NS, 30.0, "steps")
        c.answering.clear()
        time.sleep(0.2)
        k_ns = c.newest_odom_ns()
        msg = conv.new_wrench("base_link")
        conv.fill_wrench(msg, 0, "enu", *TAU)
        msg.header.stamp.sec = -1  # sec = -1: a negative time
        c.pub.publish(msg)
        msg.header.stamp.sec, msg.header.stamp.nanosec = 0, 2_000_000_000  # nanosec out of range
        c.pub.publish(msg)
        c.pub.publish(conv.fill_wrench(conv.new_wrench("base_link"), k_ns, "enu", math.nan, 0.0))
        c.pub.publish(conv.fill_wrench(conv.new_wrench("base_link"), k_ns, "enu", 0.0, math.inf))
        c.pub.publish(conv.fill_wrench(conv.new_wrench("base_link"), k_ns + 10 * DT_NS, "enu", *TAU))  # ahead
        msg.header.stamp.sec, msg.header.stamp.nanosec = 2**31 - 1, 999_999_999  # far future
        c.pub.publish(msg)
        wait_for(lambda: int(c.sim()[0].get("rejected_commands", 0)) >= 4, 5.0, "four rejections counted")
        wait_for(lambda: int(c.sim()[0].get("unexpected_stamps", 0)) >= 2, 5.0, "two commands ahead ignored")
        assert c.newest_odom_ns() == k_ns, "no bad command may advance the plant"
        c.pub.publish(conv.fill_wrench(conv.new_wrench("base_link"), k_ns, "enu", *TAU))
        wait_for(lambda: c.newest_odom_ns() > k_ns, 5.0, "the good command steps")
        assert proc.alive()
        assert "rejected command" in log_text(proc)


def test_a_second_commander_is_refused_with_an_error_and_the_simulator_recovers(tmp_path):
    with commanded_sim(tmp_path, command_timeout=0.1, graph_check_period=0.05) as (proc, domain, c):
        intruder = None
        try:
            wait_for(lambda: c.newest_odom_ns() >= 10 * DT_NS, 30.0, "lockstep steps")
            wait_for(lambda: c.sim()[0].get("commander", "").startswith("/probe_"), 5.0, "the commander named")
            intruder = Probe(domain)  # a second participant, publishing competing commands
            ipub = intruder.publisher("wrench_cmd", WrenchStamped)
            imsg = conv.new_wrench("base_link")
            joined = c.newest_odom_ns()

            def on_odom(msg: Odometry) -> None:
                ipub.publish(conv.fill_wrench(imsg, conv.stamp_ns(msg.header.stamp), "enu", -77.0, -7.0))

            intruder.node.create_subscription(
                Odometry, "odom", on_odom, QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
            )
            wait_for(lambda: c.sim()[1] == conv.DIAG_ERROR, 10.0, "ERROR in /diagnostics")
            values = c.sim()[0]
            assert values["contested"] == "True" and "refusing commands" in values["message"], values
            refused_from = c.newest_odom_ns()  # the step in flight may still be the commander's
            wait_for(lambda: c.newest_odom_ns() >= refused_from + 5 * DT_NS, 10.0, "steps on the watchdog, contested")
            contested = c.applied_after(refused_from)
            assert contested and all(w[1:] == (0.0, 0.0) for w in contested), contested  # nobody steers
            assert c.newest_odom_ns() > joined
            assert "refusing every command" in log_text(proc)
            intruder.close()
            intruder = None
            gone = c.newest_odom_ns()
            c.wait_tau_steps(gone, 10, 30.0, "the commander again")
            wait_for(
                lambda: c.sim()[0].get("contested") == "False" and c.sim()[1] != conv.DIAG_ERROR,
                5.0,
                "the error cleared",
            )
            assert all(w[1] != -77.0 for w in c.applied_after(0)), "the intruder never steered"
            assert "accepting commands" in log_text(proc)
        finally:
            if intruder is not None:
                intruder.close()


@pytest.mark.parametrize(
    "pacing, joins",
    [("lockstep", "first"), pytest.param("realtime", "first", marks=pytest.mark.full), ("realtime", "later")],
)
def test_a_silent_second_publisher_does_not_stop_the_run(tmp_path, pacing, joins):
    """A matched publisher on wrench_cmd that never publishes: before, every command was refused for its
    mere presence (there before the controller: the run never started; joining a real-time run: one step
    per command_timeout on zero thrust)."""
    params = {"pacing": pacing, "command_timeout": 1.0} if pacing == "realtime" else {}
    proc, domain = run_sim(tmp_path, **params)
    silent = Probe(domain)
    probe = Probe(domain)
    try:
        c = None
        if joins == "later":
            c = Commander(probe)
            c.wait_tau_steps(0, 10, 30.0, "ten steps")
        spub = silent.publisher("wrench_cmd", WrenchStamped)
        wait_for(lambda: spub.get_subscription_count() > 0, 30.0, "the silent publisher matched")
        if c is None:
            c = Commander(probe)
        joined = c.newest_odom_ns()
        c.wait_tau_steps(joined, 30, 30.0, f"30 steps with TAU after the silent publisher matched\n{log_text(proc)}")
        wait_for(lambda: int(c.sim()[0].get("publishers", 0)) == 2, 10.0, "two publishers in /diagnostics")
        seen_at = c.newest_odom_ns()  # the simulator has seen both publishers in the graph by now
        c.wait_tau_steps(seen_at, 10, 30.0, "ten steps more")
        values, level = c.sim()
        assert values["contested"] == "False" and int(values["refused_commands"]) == 0, values
        assert level != conv.DIAG_ERROR, values
    finally:
        probe.close()
        silent.close()
        stopped(proc)


def test_a_real_time_factor_the_machine_cannot_keep_is_warned_about(tmp_path):
    # 1 ms steps at x50: a step every 20 us, far beyond one Python process and a DDS round trip
    params = {"pacing": "realtime", "dt": 0.001, "real_time_factor": 50.0, "command_timeout": 10.0}
    with commanded_sim(tmp_path, **params) as (proc, _, c):
        wait_for(
            lambda: c.sim()[1] == conv.DIAG_WARN and "real-time factor" in c.sim()[0].get("message", ""),
            20.0,
            "the factor warning in /diagnostics",
        )
        s = c.sim()[0]
        assert float(s["recent_real_time_factor"]) < 50.0 * 0.95, s
        assert "real-time factor not kept" in log_text(proc)
        # sim time stays tied to steps: every odometry stamp is k * 1 ms, consecutive, no interval skipped
        stamps = sorted({conv.stamp_ns(m.header.stamp) for m in list(c.odom)})
        assert stamps and all(ns % 1_000_000 == 0 for ns in stamps)
        assert all(b - a == 1_000_000 for a, b in pairwise(stamps)), "a step longer than dt"


def test_plant_thrusters_without_a_thruster_layout_is_refused_naming_the_parameter(tmp_path):
    proc = start("sim", {"vessel_file": "kambara.yaml", "plant_thrusters": True}, tmp_path, fresh_domain())
    assert wait_exit(proc, 30.0) == 1
    text = log_text(proc)
    assert "parameter 'plant_thrusters'" in text and "has no 'thrusters' layout" in text
