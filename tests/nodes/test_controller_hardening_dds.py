"""The controller over real DDS (its own process) against hostile or misconfigured inputs.

A controller on sim time with best-effort odometry: no /clock at all is named
as a misconfiguration in /diagnostics; a /clock and an odometry message with
sec = -1 are rejected and counted and the node goes on; a runtime change of
use_sim_time is refused with the reason; best-effort odometry is answered.
"""

from __future__ import annotations

import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from trajectory_msgs.msg import MultiDOFJointTrajectory

from iqv_vessel_sim.ros import conversions as conv

from node_harness import Probe, fresh_domain, log_text, publish_until, start, stop, wait_for

DT_NS = 30_000_000


def stats(diag: list) -> dict[str, str]:
    for msg in reversed(list(diag)):
        for name, values in conv.decode_diagnostics(msg).items():
            if name.endswith("iqv_controller"):
                return values
    return {}


def odometry(ns: int, sec: int | None = None) -> Odometry:
    msg = conv.fill_odometry(conv.new_odometry("odom", "base_link"), max(ns, 0), "enu", 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    if sec is not None:
        msg.header.stamp.sec = sec
    return msg


def clock(sec: int) -> Clock:
    msg = Clock()
    msg.clock.sec = sec
    return msg


@pytest.fixture()
def setup(tmp_path):
    domain = fresh_domain()
    params = {"use_sim_time": True, "odom_reliability": "best_effort", "diagnostics_period": 0.2, "sample_period": 0.03}
    proc = start("controller", params, tmp_path, domain)
    probe = Probe(domain)
    best_effort = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    env = {
        "proc": proc,
        "probe": probe,
        "odom": probe.publisher("odom", Odometry, best_effort),
        "clock": probe.publisher("/clock", Clock),
        "ref": probe.publisher("reference", MultiDOFJointTrajectory, latched),
        "wrench": probe.listen("wrench_cmd", WrenchStamped),
        "diag": probe.listen("/diagnostics", DiagnosticArray),
    }
    wait_for(
        lambda: probe.node.count_subscribers("odom") >= 1 and probe.node.count_subscribers("/clock") >= 1,
        30.0,
        "the controller's subscriptions",
    )
    time.sleep(0.3)
    yield env
    alive = proc.popen.poll() is None
    code = stop(proc)
    probe.close()
    assert alive, "the controller died:\n" + log_text(proc)
    assert code == 0, log_text(proc)


def set_use_sim_time(env, value: bool) -> tuple[bool, str]:
    node = env["probe"].node
    client = node.create_client(SetParameters, "/iqv_controller/set_parameters")
    assert client.wait_for_service(10.0)
    pv = ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=value)
    fut = client.call_async(SetParameters.Request(parameters=[Parameter(name="use_sim_time", value=pv)]))
    wait_for(fut.done, 10.0, "the set_parameters answer")
    node.destroy_client(client)
    res = fut.result().results[0]
    return res.successful, res.reason


def test_bad_stamps_and_missing_clock_do_not_kill_the_controller(setup):
    env = setup
    # sim time on, no /clock: named once odometry has come for a while (best effort: each message
    # is sent until its effect shows, since one sent before the DDS match is lost)
    diag = publish_until(
        lambda: env["odom"].publish(odometry(300_000_000)),
        lambda: "no /clock" in stats(env["diag"]).get("misconfiguration", "") and stats(env["diag"]),
        15.0,
        "the missing /clock named in /diagnostics",
    )
    assert diag["message"].startswith("misconfigured")
    assert "use_sim_time is true but no /clock" in log_text(env["proc"])
    # one odometry with sec = -1: rejected, counted
    publish_until(
        lambda: env["odom"].publish(odometry(0, sec=-1)),
        lambda: int(stats(env["diag"]).get("rejected_inputs", 0)) >= 1,
        10.0,
        "the negative odometry counted",
    )
    # one /clock with sec = -1: rejected, counted; the node lives on
    publish_until(
        lambda: env["clock"].publish(clock(-1)),
        lambda: int(stats(env["diag"]).get("rejected_clock", 0)) >= 1,
        10.0,
        "the negative /clock counted",
    )
    assert env["proc"].popen.poll() is None, log_text(env["proc"])
    # a good /clock clears the misconfiguration; best-effort odometry is answered
    publish_until(
        lambda: env["clock"].publish(clock(5)),
        lambda: "misconfiguration" not in stats(env["diag"]) and stats(env["diag"]).get("message") == "waiting",
        10.0,
        "the misconfiguration cleared",
    )
    t0 = 5 * 10**9
    pts = [
        conv.ReferencePoint(t0 + j * DT_NS, 0.5 * j * 0.03, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0) for j in range(100)
    ]
    env["ref"].publish(conv.encode_reference_window(pts, "ned", "odom_ned"))
    time.sleep(0.2)
    publish_until(
        lambda: env["odom"].publish(odometry(t0 + DT_NS)),
        lambda: any(conv.stamp_ns(w.header.stamp) == t0 + DT_NS for w in list(env["wrench"])),
        10.0,
        "the answer to best-effort odometry",
    )
    # the time base cannot be flipped at run time
    ok, reason = set_use_sim_time(env, False)
    assert not ok and "use_sim_time" in reason, reason
    ok, reason = set_use_sim_time(env, True)  # the same value is fine
    assert ok, reason
