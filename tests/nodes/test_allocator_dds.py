"""thrust_allocator_node over real DDS, in its own process, with the example catamaran.

Closed form (body FRD, propellers at y = -+b/2, b = 0.79 m): f_port = X/2 + N/b,
f_starboard = X/2 - N/b within [-133, 239] N. The probe publishes wrench_cmd in
ENU/FLU (torque.z = -N) and listens to thrusters/<name>/cmd and wrench_applied.
"""

from __future__ import annotations

import math
import time

import pytest

from node_harness import Probe, fresh_domain, log_text, publish_until, start, stop, wait_exit, wait_for

B = 0.79  # m
PARAMS = {
    "vessel_file": "catamaran_usv.yaml",
    "command_timeout": 0.3,
    "diagnostics_period": 0.2,
}
FWD, REV = 239.0, 133.0  # N, the catamaran's limits
TEN_YEARS_NS = 10 * 365 * 86_400 * 1_000_000_000


def wrench(msg_type, ns: int, X: float, N_frd: float, frame: str = "base_link"):
    msg = msg_type()
    msg.header.frame_id = frame
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
    msg.wrench.force.x = float(X)
    msg.wrench.torque.z = float(-N_frd if frame == "base_link" else N_frd)
    return msg


@pytest.fixture()
def allocator(tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import WrenchStamped
    from std_msgs.msg import Float64

    domain = fresh_domain()
    proc = start("allocator", PARAMS, tmp_path, domain)
    probe = Probe(domain)
    port = probe.listen("thrusters/port/cmd", Float64)
    stbd = probe.listen("thrusters/starboard/cmd", Float64)
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    applied = probe.listen(
        "wrench_applied",
        WrenchStamped,
        QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE),
    )  # volatile, as offered: matched below before the first command
    diag = probe.listen("/diagnostics", DiagnosticArray)
    pub = probe.publisher("wrench_cmd", WrenchStamped)
    try:
        wait_for(
            lambda: pub.get_subscription_count() > 0
            and probe.matched("thrusters/port/cmd", "thrusters/starboard/cmd", "wrench_applied"),
            30.0,
            f"the allocator's topics\n{log_text(proc)}",
        )
        yield proc, pub, port, stbd, applied, diag, WrenchStamped
    finally:
        probe.close()
        stop(proc)


def allocator_stats(diag) -> dict[str, str]:
    from iqv_vessel_sim.ros.conversions import decode_diagnostics

    for msg in reversed(list(diag)):
        for name, values in decode_diagnostics(msg).items():
            if name.endswith("thrust_allocator"):
                return values
    return {}


def seen(values: list, value: float, since: int = 0) -> int:
    """How many of values[since:] carry ``value`` (N)."""
    return sum(1 for m in list(values)[since:] if m.data == pytest.approx(value, abs=1e-6))


def test_commands_are_allocated_and_bad_ones_rejected(allocator):
    from iqv_vessel_sim.ros.conversions import decode_diagnostics, decode_wrench

    proc, pub, port, stbd, applied, diag, W = allocator
    cases = [(1_000_000_000, 100.0, 20.0), (1_050_000_000, 500.0, 0.0), (1_100_000_000, -80.0, -30.0)]
    expected = [(X / 2 + N / B, X / 2 - N / B) for _, X, N in cases]
    expected[1] = (239.0, 239.0)  # 500 N ahead: both propellers at their forward limit

    def arrived(values: list, n: int, value: float) -> bool:
        # the watchdog's zeros (command_timeout 0.3 s, wall) may come in between on a loaded machine
        return any(m.data == pytest.approx(value, abs=1e-6) for m in list(values)[n:])

    for (ns, X, N), (e_port, e_stbd) in zip(cases, expected, strict=True):
        n_port, n_stbd = len(port), len(stbd)
        pub.publish(wrench(W, ns, X, N))
        wait_for(
            lambda n_port=n_port, n_stbd=n_stbd, e_port=e_port, e_stbd=e_stbd: arrived(port, n_port, e_port)
            and arrived(stbd, n_stbd, e_stbd),
            10.0,
            f"thrust ({e_port}, {e_stbd}) for {X}, {N}\n{log_text(proc)}",
        )
    # every command thrust the propellers saw is one of the expected ones, or a watchdog zero
    allowed = {0.0} | {v for pair in expected for v in pair}
    assert all(any(m.data == pytest.approx(a, abs=1e-6) for a in allowed) for m in list(port) + list(stbd))

    def achieved() -> dict[int, object]:
        return {w.stamp_ns: w for w in (decode_wrench(m) for m in list(applied))}

    wait_for(lambda: all(c[0] in achieved() for c in cases), 10.0, "wrench_applied of the three commands")
    got = achieved()
    assert (got[cases[1][0]].tau_u, got[cases[1][0]].tau_r) == pytest.approx((478.0, 0.0), abs=1e-6)
    assert (got[cases[2][0]].tau_u, got[cases[2][0]].tau_r) == pytest.approx((-80.0, -30.0), abs=1e-6)

    n = len(port)
    bad_nan = wrench(W, 1_200_000_000, math.nan, 0.0)
    bad_stamp = wrench(W, 0, 10.0, 0.0)
    bad_stamp.header.stamp.sec = -5
    old = wrench(W, 900_000_000, 10.0, 0.0)  # older than the last accepted command: out of order
    for msg in (bad_nan, bad_stamp, old):
        pub.publish(msg)
    pub.publish(wrench(W, 1_300_000_000, 50.0, 0.0))  # still serving after the bad ones
    wait_for(lambda: arrived(port, n, 25.0), 10.0, f"thrust after the bad commands\n{log_text(proc)}")
    # none of the bad commands reached the propellers (10 N would be 5 N each; NaN never): only the
    # good command's 25 N, and watchdog zeros
    after = [m.data for m in list(port)[n:]]
    assert all(v == pytest.approx(25.0, abs=1e-6) or v == 0.0 for v in after), after

    def stats():
        for msg in reversed(diag):
            for name, values in decode_diagnostics(msg).items():
                if name.endswith("thrust_allocator"):
                    return values
        return None

    wait_for(lambda: (stats() or {}).get("rejected_commands") == "3", 10.0, "3 rejected commands in /diagnostics")
    assert stats()["out_of_order"] == "1"
    assert proc.alive()
    assert "rejected wrench_cmd" in log_text(proc)


def test_watchdog_zeroes_the_thrusters_and_fresh_commands_resume(allocator):
    proc, pub, port, stbd, applied, diag, W = allocator
    pub.publish(wrench(W, 2_000_000_000, 200.0, 10.0))
    wait_for(lambda: port and port[-1].data > 0.0, 10.0, "thrust")
    n = len(port)
    wait_for(
        lambda: len(port) > n and port[-1].data == 0.0 and stbd[-1].data == 0.0,
        10.0,
        f"the watchdog's zero thrust\n{log_text(proc)}",
    )
    assert "all thrusters commanded to 0 N" in log_text(proc)
    n = len(port)
    pub.publish(wrench(W, 3_000_000_000, 100.0, 0.0))
    wait_for(lambda: len(port) > n and port[-1].data == pytest.approx(50.0), 10.0, "thrust after resuming")
    wait_for(lambda: "wrench_cmd resumed" in log_text(proc), 10.0, "the resume message")


def test_vessel_without_thrusters_is_refused_naming_the_parameter(tmp_path):
    proc = start("allocator", {"vessel_file": "kambara.yaml"}, tmp_path, fresh_domain())
    assert wait_exit(proc, 30.0) == 1
    assert "parameter 'vessel_file'" in log_text(proc) and "has no 'thrusters' layout" in log_text(proc)


def test_p_with_a_yaml_mapping_names_the_parameter_and_the_quoted_form_works(tmp_path):
    """-p 'trajectory:={...}' made rclpy.init fail with rcl's 'Unknown YAML event'."""
    domain = fresh_domain()
    bad = start(
        "trajectory", None, tmp_path, domain, "_bad", ("-p", "trajectory:={type: circle, radius: 5.0, omega: 0.1}")
    )
    assert wait_exit(bad, 30.0) == 1
    text = log_text(bad)
    assert "parameter 'trajectory'" in text and "Unknown YAML event" not in text
    assert """-p 'trajectory:="{type: circle, radius: 5.0, omega: 0.1}"'""" in text
    good = start(
        "trajectory",
        None,
        tmp_path,
        domain,
        "_good",
        ("-p", 'trajectory:="{type: circle, radius: 5.0, omega: 0.1}"', "-p", "use_sim_time:=false"),
    )
    try:
        wait_for(lambda: "trajectory circle" in log_text(good), 30.0, f"the quoted form\n{log_text(good)}")
        assert good.alive()
    finally:
        assert stop(good) == 0


def test_parameter_override_check_accepts_scalars_lists_and_quoted_blocks():
    from iqv_vessel_sim.ros.node_support import check_parameter_overrides

    check_parameter_overrides(
        [
            "prog",
            "--ros-args",
            "-p",
            "dt:=0.05",
            "-p",
            "start_pose:=[1.0, 2.0, 0.0]",
            "-p",
            'trajectory:="{type: circle}"',
            "--params-file",
            "x.yaml",
        ]
    )
    check_parameter_overrides(["prog", "-p", "x:={a: 1}"])  # not a ROS argument: the program's own
    with pytest.raises(ValueError, match=r"parameter 'disturbance': -p disturbance:=\{type: constant\}"):
        check_parameter_overrides(["prog", "--ros-args", "--param", "disturbance:={type: constant}"])
    with pytest.raises(ValueError, match="parameter 'points'"):
        check_parameter_overrides(["prog", "--ros-args", "-p", "points:=[{x: 1}]"])


@pytest.mark.full  # long tier; default tier: the simulator's second-commander test, tests/unit/test_commander.py
def test_a_second_publisher_interleaving_commands_is_refused_and_the_commander_recovers(allocator):
    """Before the one-commander rule, an intruder's 20 commands, interleaved with the commander's, were
    all applied (20 of 20)."""
    from geometry_msgs.msg import WrenchStamped

    proc, pub, port, stbd, applied, diag, W = allocator
    mine, theirs = (100.0, 0.0), (-60.0, 0.0)  # port thrust 50 N (commander) and -30 N (intruder)
    t0 = time.time_ns()
    for i in range(5):
        pub.publish(wrench(W, t0 + i * 10_000_000, *mine))
    wait_for(lambda: seen(port, 50.0) >= 1, 10.0, f"the commander's thrust\n{log_text(proc)}")
    intruder = Probe(fresh_domain())  # the run's domain: a second participant
    try:
        ipub = intruder.publisher("wrench_cmd", WrenchStamped)
        wait_for(lambda: ipub.get_subscription_count() > 0, 10.0, "the intruder matched")
        n = len(port)

        def handled() -> int:  # commands the allocator has counted, whatever it did with them
            st = allocator_stats(diag)
            return sum(int(st.get(k, 0)) for k in ("commands", "refused_commands", "rejected_commands"))

        for i in range(20):  # one round at a time: a burst could overflow the keep-last 10 reader
            before = handled()
            ns = time.time_ns()
            pub.publish(wrench(W, ns, *mine))
            ipub.publish(wrench(W, ns + 1_000_000, *theirs))  # newer stamps: only the commander rule can refuse
            wait_for(lambda before=before: handled() >= before + 2, 10.0, f"round {i} counted\n{log_text(proc)}")
        assert seen(port, -30.0, n) == 0, f"intruder commands applied: {seen(port, -30.0, n)} of 20"
        assert int(allocator_stats(diag)["refused_commands"]) >= 20
        stats = allocator_stats(diag)
        assert stats["contested"] == "True" and stats["level"] == "2", stats
        assert "refusing every command" in log_text(proc)
    finally:
        intruder.close()
    n = len(port)
    publish_until(
        lambda: pub.publish(wrench(W, time.time_ns(), *mine)),
        lambda: seen(port, 50.0, n) >= 1,
        30.0,
        f"the commander's thrust after the intruder left\n{log_text(proc)}",
    )
    wait_for(lambda: allocator_stats(diag).get("contested") == "False", 10.0, "the contest over")


def test_a_future_stamped_command_is_dropped_and_cannot_lock_out_the_commander(allocator):
    """Before: a command stamped ten years ahead was accepted and every later command dropped as out of
    order (the thrusters at 0 N on the watchdog)."""
    proc, pub, port, stbd, applied, diag, W = allocator
    t0 = time.time_ns()
    pub.publish(wrench(W, t0 + TEN_YEARS_NS, 200.0, 0.0))  # 100 N a side if it were applied
    n = len(port)
    for i in range(20):  # one at a time: a burst could overflow the keep-last 10 reader
        pub.publish(wrench(W, t0 + i * 10_000_000, 2.0 * (10 + i), 0.0))  # port thrust 10 + i N
        try:
            wait_for(lambda i=i: seen(port, 10.0 + i, n) >= 1, 5.0, f"command {i}")
        except AssertionError:
            raise AssertionError(f"command {i} of 20 not applied\n{log_text(proc)}") from None
    assert seen(port, 100.0) == 0
    wait_for(lambda: allocator_stats(diag).get("future_commands") == "1", 10.0, "the future command counted")
    assert "after the node clock" in log_text(proc)


#: (X N, N N m FRD, expected (port, starboard) N): torque.z = 1e308 in ENU/FLU (the first) sent NaN to both
EXTREME_WRENCHES = [
    (0.0, -1e308, (-REV, FWD)),
    (-1e308, 1e308, (FWD, -REV)),  # yaw outweighs surge: max (f_p - f_s) / a - (f_p + f_s)
    (1.7976931348623157e308, 0.0, (FWD, FWD)),
    (0.0, 1e308, (FWD, -REV)),
]


def test_an_extreme_wrench_gives_finite_saturated_thrust(allocator):
    from iqv_vessel_sim.ros.conversions import decode_wrench

    proc, pub, port, stbd, applied, diag, W = allocator
    for X, N_frd, (e_port, e_stbd) in EXTREME_WRENCHES:
        n_port, n_stbd = len(port), len(stbd)
        pub.publish(wrench(W, time.time_ns(), X, N_frd))
        wait_for(
            lambda n_port=n_port, n_stbd=n_stbd, e_port=e_port, e_stbd=e_stbd: len(port) > n_port
            and len(stbd) > n_stbd
            and (seen(port, e_port, n_port) and seen(stbd, e_stbd, n_stbd) or not math.isfinite(port[-1].data)),
            10.0,
            f"thrust ({e_port}, {e_stbd}) N for ({X}, {N_frd})\n{log_text(proc)}",
        )
        values = [m.data for m in list(port)[n_port:] + list(stbd)[n_stbd:]]
        assert all(math.isfinite(v) for v in values), (X, N_frd, values)
    assert all(math.isfinite(w.tau_u) and math.isfinite(w.tau_r) for w in map(decode_wrench, list(applied)))
    assert proc.alive()
