"""The nodes over real DDS, each in its own process started from the colcon install.

Bad parameter files make each node exit non-zero naming the parameter; the
controller rejects and counts NaN inputs (never publishes a NaN), refuses bad
runtime parameter changes with a reason, answers stale inputs with a zero
wrench and gives a flood of bad odometry no answers.
"""

from __future__ import annotations

import math
import time
from typing import Any

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory

from iqv_trajectory.reference import ReferenceGenerator
from iqv_trajectory.trajectories import Cycloid
from iqv_trajectory.trajectory_node import point_from_reference
from iqv_vessel_sim.ros import conversions as conv

from node_harness import Probe, fresh_domain, log_text, start, stop, wait_exit, wait_for

BAD_PARAMETERS = [
    ("sim", {"dt": -1.0}, "dt"),
    ("sim", {"dt": 1}, "dt"),  # an integer for a double
    ("sim", {"vessel_file": "no_such_vessel.yaml"}, "vessel_file"),
    ("sim", {"disturbance": "{type: wind}"}, "disturbance.type"),
    ("sim", {"start_pose": [0.0, 1.0]}, "start_pose"),
    ("sim", {"pacing": "fast"}, "pacing"),
    ("sim", {"dtt": 0.03}, "dtt"),  # not a parameter of the node
    ("controller", {"gains": {"k_x": -1.0}}, "gains.k_x"),
    ("controller", {"W": 0.99}, "W"),
    ("controller", {"vessel_overrides": "{m11: -5.0}"}, "vessel_overrides"),
    ("controller", {"frame_convention": "nwu"}, "frame_convention"),
    ("controller", {"error_rotation": "degrees"}, "error_rotation"),
    ("controller", {"controller_type": "cl", "error_rotation": "heading_degrees"}, "error_rotation"),  # IQV only
    ("trajectory", {"trajectory": "{type: spiral}"}, "trajectory.type"),
    ("trajectory", {"trajectory": "{type: cycloid, radius: -3.0}"}, "trajectory.radius"),
    ("trajectory", {"publish_every": 500}, "publish_every"),
]


#: The loop's imperfections (sensors, control_period, actuators): the simulator refuses them by name too.
BAD_IMPERFECTIONS = [
    ("sim", {"dt": 0.01, "control_period": 0.015}, "control_period"),  # not a whole number of steps
    ("sim", {"dt": 0.01, "control_period": 0.05, "duration": 1.02}, "duration"),
    ("sim", {"sensors": "{position_noise: -0.3}"}, "sensors.position_noise"),
    ("sim", {"dt": 0.01, "sensors": "{latency: 0.015}"}, "sensors.latency"),
    ("sim", {"deadband_tau_u": -1.0}, "deadband_tau_u"),
]


def _check_bad_parameters(tmp_path, bad: list[tuple[str, dict[str, Any], str]]) -> None:
    domain = fresh_domain()
    procs = [(start(key, params, tmp_path, domain, tag=f"_{i}"), name) for i, (key, params, name) in enumerate(bad)]
    failures = []
    for proc, name in procs:
        code = wait_exit(proc, 60.0)
        text = log_text(proc)
        if code == 0 or f"'{name}'" not in text and name not in text:
            failures.append(f"{proc.key} ({name}): exit {code}\n{text}")
        if f"'{name}'" not in text:
            failures.append(f"{proc.key}: the message does not quote '{name}':\n{text}")
    assert not failures, "\n".join(failures)


@pytest.mark.full  # one node start per bad file: the long tier; the default tier: the imperfection files below
@pytest.mark.timeout(300)
def test_bad_parameter_files_exit_nonzero_naming_the_parameter(tmp_path):
    _check_bad_parameters(tmp_path, BAD_PARAMETERS)


@pytest.mark.timeout(300)  # a batch of its own: every node start of one batch shares the two cores
def test_bad_imperfection_parameters_exit_nonzero_naming_the_parameter(tmp_path):
    _check_bad_parameters(tmp_path, BAD_IMPERFECTIONS)


DT = 0.03
DT_NS = 30_000_000


# Before the controller tests: every test of a run shares the run's domain, and the module-scoped
# controller below, once started, would be a second publisher on wrench_cmd (refused by the simulator).
def test_simulator_rejects_nonfinite_commands_and_steps_on_a_good_one(tmp_path):
    domain = fresh_domain()
    proc = start(
        "sim",
        {
            "vessel_file": "kambara.yaml",
            "dt": DT,
            "duration": 0.3,
            "diagnostics_period": 0.1,
            "start_pose": [-5.0, 12.0, 0.0],
        },
        tmp_path,
        domain,
    )
    probe = Probe(domain)
    try:
        odom = probe.listen("odom", Odometry)
        diag = probe.listen("/diagnostics", DiagnosticArray)
        cmd = probe.publisher("wrench_cmd", WrenchStamped)
        wait_for(lambda: odom, 30.0, "t_0 (re-published during the handshake)")
        wait_for(lambda: probe.node.count_subscribers("wrench_cmd") >= 1, 30.0, "the command subscription")
        time.sleep(0.3)

        def sim_stats():
            for msg in reversed(list(diag)):
                for name, values in conv.decode_diagnostics(msg).items():
                    if name.endswith("vessel_sim"):
                        return values
            return {}

        cmd.publish(conv.fill_wrench(conv.new_wrench("base_link"), 0, "enu", math.nan, 0.0))
        wait_for(lambda: int(sim_stats().get("rejected_commands", 0)) >= 1, 5.0, "rejected_commands counted")
        assert all(conv.stamp_ns(m.header.stamp) == 0 for m in odom), "a NaN command must not advance the plant"
        for k in range(11):  # answer every step: 0.3 s = 10 steps, then done
            ns = k * DT_NS
            wait_for(lambda ns=ns: any(conv.stamp_ns(m.header.stamp) == ns for m in list(odom)), 10.0, f"odom {k}")
            cmd.publish(conv.fill_wrench(conv.new_wrench("base_link"), ns, "enu", 50.0, 1.0))
        wait_for(lambda: sim_stats().get("done") == "True", 10.0, "the run done")
        s = sim_stats()
        assert s["steps"] == "10" and s["timeouts"] == "0", s
        last = conv.decode_odometry(list(odom)[-1])
        assert all(math.isfinite(v) for v in last[1:]) and last.u > 0.0  # pushed forward by tau_u = 50 N
    finally:
        code = stop(proc)
        probe.close()
    assert code == 0, log_text(proc)


@pytest.fixture(scope="module")
def controller(tmp_path_factory):
    """A controller on wall time (a 'real vessel' set-up), the probe playing driver and trajectory."""
    tmp = tmp_path_factory.mktemp("ctrl")
    domain = fresh_domain()
    params = {
        "use_sim_time": False,
        "vessel_file": "kambara.yaml",
        "sample_period": DT,
        "odom_timeout": 0.4,
        "reference_timeout": 0.4,
        "diagnostics_period": 0.2,
    }
    proc = start("controller", params, tmp, domain)
    probe = Probe(domain)
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    env = {
        "proc": proc,
        "probe": probe,
        "odom": probe.publisher("odom", Odometry),
        "ref": probe.publisher("reference", MultiDOFJointTrajectory, latched),
        "wrench": probe.listen("wrench_cmd", WrenchStamped),
        "internals": probe.listen("controller/internals", JointState),
        "diag": probe.listen("/diagnostics", DiagnosticArray),
        "node": probe.node,
        "epoch_ns": grid_now() - 1000 * DT_NS,  # the probe's trajectory started 30 s ago
    }
    wait_for(
        lambda: env["odom"].get_subscription_count() >= 1 and probe.matched("wrench_cmd"),
        30.0,
        "the controller's topics",
    )
    time.sleep(0.5)
    yield env
    code = stop(proc)
    probe.close()
    assert code == 0, log_text(proc)


def grid_now() -> int:
    return (time.time_ns() // DT_NS) * DT_NS


def send_reference(env, t0_ns: int, n: int = 400) -> None:
    """A window of the probe's trajectory from t0 on: every window samples the one trajectory, started at
    the fixture's epoch (the controller refuses a window that disagrees with the current one where they
    overlap). An epoch taken at the module's import instead put the reference thousands of metres away once
    a long suite reached these tests 20 minutes later, and the command past max_command_ratio (a zero wrench)."""
    gen = ReferenceGenerator(Cycloid())
    k0 = (t0_ns - env["epoch_ns"]) // DT_NS
    pts = [point_from_reference(t0_ns + j * DT_NS, gen((k0 + j) * DT)) for j in range(n)]
    env["ref"].publish(conv.encode_reference_window(pts, "enu", "odom"))


def send_odom(env, ns: int, x: float = -5.0, y: float = 12.0, psi: float = 0.0) -> None:
    msg = conv.fill_odometry(conv.new_odometry("odom", "base_link"), ns, "enu", x, y, psi, 0.1, 0.0, 0.0)
    env["odom"].publish(msg)


def wrench_at(env, ns: int):
    for w in list(env["wrench"]):
        if conv.stamp_ns(w.header.stamp) == ns:
            return w
    return None


def controller_stats(env) -> dict[str, str]:
    for msg in reversed(list(env["diag"])):
        for name, values in conv.decode_diagnostics(msg).items():
            if name.endswith("iqv_controller"):
                return values
    return {}


def test_controller_answers_and_rejects_nonfinite_inputs(controller):
    env = controller
    t0 = grid_now()
    send_reference(env, t0)
    time.sleep(0.3)
    stamps = []
    for _ in range(3):
        ns = grid_now()
        if stamps and ns <= stamps[-1]:
            ns = stamps[-1] + DT_NS
        stamps.append(ns)
        send_odom(env, ns)
        wait_for(lambda ns=ns: wrench_at(env, ns), 5.0, f"the wrench for {ns}")
    bad = stamps[-1] + DT_NS
    send_odom(env, bad, x=math.nan)
    good = bad + DT_NS
    send_odom(env, good)
    wait_for(lambda: wrench_at(env, good), 5.0, "the wrench after the NaN odometry")
    assert wrench_at(env, bad) is None  # the NaN sample got no answer
    wait_for(lambda: int(controller_stats(env).get("rejected_inputs", 0)) >= 1, 5.0, "rejected_inputs counted")
    # a reference window with a NaN sample is rejected as a whole
    bad_ref = grid_now()
    gen = ReferenceGenerator(Cycloid())
    pts = [point_from_reference(bad_ref + j * DT_NS, gen(j * DT)) for j in range(10)]
    msg = conv.encode_reference_window(pts, "enu", "odom")
    msg.points[3].accelerations[0].angular.z = math.inf
    env["ref"].publish(msg)
    wait_for(lambda: int(controller_stats(env).get("rejected_inputs", 0)) >= 2, 5.0, "the NaN reference rejected")
    for w in env["wrench"]:
        assert math.isfinite(w.wrench.force.x) and math.isfinite(w.wrench.torque.z)
    for m in env["internals"]:
        assert all(math.isfinite(v) for v in m.position)
    assert "rejected odometry" in log_text(env["proc"])


def _set(env, name: str, value) -> tuple[bool, str]:
    client = env["node"].create_client(SetParameters, "/iqv_controller/set_parameters")
    assert client.wait_for_service(10.0)
    pv = ParameterValue()
    if isinstance(value, float):
        pv.type, pv.double_value = ParameterType.PARAMETER_DOUBLE, value
    elif isinstance(value, str):
        pv.type, pv.string_value = ParameterType.PARAMETER_STRING, value
    fut = client.call_async(SetParameters.Request(parameters=[Parameter(name=name, value=pv)]))
    wait_for(fut.done, 10.0, "the set_parameters answer")
    env["node"].destroy_client(client)
    res = fut.result().results[0]
    return res.successful, res.reason


def test_runtime_parameter_changes_are_validated(controller):
    ok, reason = _set(controller, "gains.k_x", -2.0)
    assert not ok and "gains.k_x" in reason, reason
    ok, reason = _set(controller, "gains.beta_1", 0.0)
    assert not ok and "beta_1" in reason, reason
    ok, reason = _set(controller, "W", 0.1)  # structural: read-only
    assert not ok and "read-only" in reason.lower().replace("read only", "read-only"), reason
    ok, reason = _set(controller, "odom_timeout", -1.0)
    assert not ok, reason
    ok, reason = _set(controller, "gains.k_x", 30.0)
    assert ok, reason
    assert "gains changed" in wait_for(
        lambda: "gains changed" in log_text(controller["proc"]) and log_text(controller["proc"]),
        5.0,
        "the change logged",
    )
    ok, reason = _set(controller, "gains.k_x", 25.0)
    assert ok, reason


def test_stale_odometry_gives_a_zero_wrench(controller):
    env = controller
    send_reference(env, grid_now())
    time.sleep(0.2)
    ns = grid_now()
    send_odom(env, ns)
    w = wait_for(lambda: wrench_at(env, ns), 5.0, "a command")
    assert w.wrench.force.x != 0.0
    before = len(env["wrench"])
    # no more odometry: after odom_timeout (0.4 s) a zero wrench follows
    zero = wait_for(
        lambda: [m for m in list(env["wrench"])[before:] if m.wrench.force.x == 0.0 and m.wrench.torque.z == 0.0],
        5.0,
        "a zero wrench",
    )
    assert conv.stamp_ns(zero[0].header.stamp) > ns
    wait_for(lambda: int(controller_stats(env).get("stale_odometry", 0)) >= 1, 5.0, "stale_odometry counted")
    assert "odom_timeout" in log_text(env["proc"])
    # odometry already older than odom_timeout when it arrives, newer than the last answer: zero wrench at
    # its stamp; older than the last answer: dropped, no answer (it would override a fresher command)
    old = ns + 7  # off the grid: no earlier answer has this stamp
    wait_for(lambda: time.time_ns() - old > int(0.6e9), 5.0, "the sample to be older than odom_timeout")
    send_odom(env, old)
    w = wait_for(lambda: wrench_at(env, old), 5.0, "the answer to old odometry")
    assert (w.wrench.force.x, w.wrench.torque.z) == (0.0, 0.0)
    older = ns - 5 * DT_NS + 11
    send_odom(env, older)
    wait_for(lambda: int(controller_stats(env).get("late_odometry", 0)) >= 1, 5.0, "late_odometry counted")
    assert wrench_at(env, older) is None


def test_a_flood_of_bad_odometry_gets_no_answers_and_every_real_sample_is_answered(controller):
    """Between real samples, bursts of NaN, old and far-future odometry (what a flooder sends): each real
    sample is answered, no bad one is (an old one used to get a zero wrench each), nothing resets."""
    env = controller
    send_reference(env, grid_now())
    time.sleep(0.3)
    before = controller_stats(env)
    real: list[int] = []
    bad: set[int] = set()
    for k in range(8):
        ns = max(grid_now(), real[-1] + DT_NS if real else 0)
        real.append(ns)
        send_odom(env, ns)
        for j in range(100):
            old = ns - 100 * DT_NS + 3 * j + 1  # > odom_timeout ago, before the answers
            future = ns + 3600 * 10**9 + 3 * j + 2  # beyond max_future_stamp (60 s)
            nan = ns + 3 * j + 3
            bad.update((old, future, nan))
            send_odom(env, old)
            send_odom(env, future)
            send_odom(env, nan, x=math.nan)
        wait_for(lambda ns=ns: wrench_at(env, ns), 5.0, f"the answer to real sample {k}")
    wait_for(
        lambda: int(controller_stats(env).get("future_odometry", 0)) > int(before.get("future_odometry", 0)),
        5.0,
        "future_odometry counted",
    )
    after = controller_stats(env)
    for key in ("late_odometry", "rejected_inputs"):
        assert int(after[key]) > int(before.get(key, 0)), (key, before, after)
    assert after["resets"] == before["resets"] and after["outlier_odometry"] == before["outlier_odometry"]
    answered = {conv.stamp_ns(w.header.stamp) for w in list(env["wrench"])}
    assert not answered & bad, sorted(answered & bad)[:5]


def test_stale_reference_gives_a_zero_wrench(controller):
    env = controller
    # two short windows newer than every earlier one (an older-stamped window would be refused)
    t0 = grid_now() + DT_NS
    send_reference(env, t0, n=10)
    time.sleep(0.05)
    send_reference(env, t0 + 10 * DT_NS, n=10)
    wait_for(lambda: time.time_ns() > t0 + 20 * DT_NS + int(0.6e9), 5.0, "the windows to end 0.6 s ago")
    ns = grid_now()
    send_odom(env, ns)
    w = wait_for(lambda: wrench_at(env, ns), 5.0, "the answer without a covering reference")
    assert (w.wrench.force.x, w.wrench.torque.z) == (0.0, 0.0)
    wait_for(lambda: int(controller_stats(env).get("stale_reference", 0)) >= 1, 5.0, "stale_reference counted")
    assert "reference_timeout" in log_text(env["proc"])
