"""The managed controller over real DDS, driven through the standard lifecycle_msgs services.

autostart false: the node waits unconfigured; a configure whose vessel file has
gone fails and names it (still unconfigured); configure -> inactive (no answers);
activate -> answers, the first one the idle vessel's zero thrust (bumpless), then
a gradual command; deactivate -> one zero wrench, then silence; cleanup ->
unconfigured.
"""

from __future__ import annotations

import math
import shutil
import time

from geometry_msgs.msg import WrenchStamped
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState
from nav_msgs.msg import Odometry
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from trajectory_msgs.msg import MultiDOFJointTrajectory

from iqv_vessel_sim.ros import conversions as conv

from node_harness import ROOT, Probe, fresh_domain, log_text, start, stop, wait_for

DT_NS = 30_000_000
SPEED = 0.5  # m/s, straight north from EPOCH


def grid_now() -> int:
    return (time.time_ns() // DT_NS) * DT_NS


def call(probe: Probe, srv_type, name: str, request):
    client = probe.node.create_client(srv_type, name)
    assert client.wait_for_service(10.0), name
    fut = client.call_async(request)
    wait_for(fut.done, 10.0, f"the answer of {name}")
    probe.node.destroy_client(client)
    return fut.result()


def state(probe: Probe) -> int:
    return call(probe, GetState, "/iqv_controller/get_state", GetState.Request()).current_state.id


def transition(probe: Probe, tid: int) -> bool:
    return call(
        probe, ChangeState, "/iqv_controller/change_state", ChangeState.Request(transition=Transition(id=tid))
    ).success


def test_lifecycle_transitions_zero_wrench_and_bumpless_activation(tmp_path):
    vessel = tmp_path / "boat.yaml"
    shutil.copy(ROOT / "config" / "vessels" / "kambara.yaml", vessel)
    domain = fresh_domain()
    params = {
        "use_sim_time": False,
        "autostart": False,
        "vessel_file": str(vessel),
        "sample_period": 0.03,
        "odom_timeout": 5.0,
        "reference_timeout": 5.0,
    }
    proc = start("controller", params, tmp_path, domain)
    probe = Probe(domain)
    try:
        latched = QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
        )
        ref_pub = probe.publisher("reference", MultiDOFJointTrajectory, latched)
        odom_pub = probe.publisher("odom", Odometry)
        wrenches = probe.listen("wrench_cmd", WrenchStamped)
        epoch = grid_now()

        def send_odom(ns: int) -> None:
            x = SPEED * (ns - epoch) * 1e-9 - 2.0  # 2 m behind the reference
            odom_pub.publish(
                conv.fill_odometry(
                    conv.new_odometry("odom_ned", "base_link_frd"), ns, "ned", x, 0.0, 0.0, SPEED, 0.0, 0.0
                )
            )

        def answer(ns: int, timeout: float = 5.0):
            return wait_for(
                lambda: next((w for w in list(wrenches) if conv.stamp_ns(w.header.stamp) == ns), None),
                timeout,
                f"the answer to {ns}",
            )

        wait_for(lambda: probe.matched("wrench_cmd"), 30.0, "the controller")
        assert state(probe) == State.PRIMARY_STATE_UNCONFIGURED

        # configure fails while the vessel file is missing, naming it
        vessel.rename(tmp_path / "away.yaml")
        assert not transition(probe, Transition.TRANSITION_CONFIGURE)
        assert state(probe) == State.PRIMARY_STATE_UNCONFIGURED
        assert "vessel_file" in wait_for(
            lambda: "configure failed" in log_text(proc) and log_text(proc), 5.0, "the configure failure logged"
        )
        (tmp_path / "away.yaml").rename(vessel)
        assert transition(probe, Transition.TRANSITION_CONFIGURE)
        assert state(probe) == State.PRIMARY_STATE_INACTIVE

        pts = [
            conv.ReferencePoint(epoch + j * DT_NS, SPEED * j * 0.03, 0.0, SPEED, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
            for j in range(2000)
        ]
        ref_pub.publish(conv.encode_reference_window(pts, "ned", "odom_ned"))
        time.sleep(0.3)
        inactive = grid_now()
        send_odom(inactive)
        time.sleep(0.5)
        assert not wrenches, "an inactive controller answered"

        assert transition(probe, Transition.TRANSITION_ACTIVATE)
        assert state(probe) == State.PRIMARY_STATE_ACTIVE
        first = grid_now()
        stamps = [first + k * DT_NS for k in range(10)]
        answers = []
        for ns in stamps:
            send_odom(ns)
            answers.append(answer(ns))
        taus = [(w.wrench.force.x, w.wrench.torque.z) for w in answers]
        assert all(math.isfinite(a) and math.isfinite(b) for a, b in taus)
        assert abs(taus[0][0]) < 1e-6 and abs(taus[0][1]) < 1e-6, taus[0]  # bumpless: the idle vessel's zero
        assert 0.0 < abs(taus[-1][0]) < 50.0, taus  # then gradually (a first start commands ~1 kN here)

        assert transition(probe, Transition.TRANSITION_DEACTIVATE)
        assert state(probe) == State.PRIMARY_STATE_INACTIVE
        zero = wait_for(lambda: [w for w in list(wrenches)[len(answers) :]], 5.0, "the zero wrench on deactivate")
        assert (zero[0].wrench.force.x, zero[0].wrench.torque.z) == (0.0, 0.0)
        assert conv.stamp_ns(zero[0].header.stamp) >= stamps[-1]
        count = len(wrenches)
        send_odom(stamps[-1] + DT_NS)
        time.sleep(0.5)
        assert len(wrenches) == count, "a deactivated controller answered"

        assert transition(probe, Transition.TRANSITION_CLEANUP)
        assert state(probe) == State.PRIMARY_STATE_UNCONFIGURED
    finally:
        alive = proc.popen.poll() is None
        code = stop(proc)
        probe.close()
    assert alive and code == 0, log_text(proc)


def test_an_unexpected_error_while_active_goes_through_error_processing(tmp_path):
    """In-process (the state machine is rclpy's): a failing step publishes a zero wrench, then unconfigured."""
    import rclpy

    from iqv_controller.controller_node import ControllerNode

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=fresh_domain())
    try:
        node = ControllerNode(context=context)
        assert node.lifecycle_state() == "active"  # autostart
        sent = []
        node.pub_cmd.publish = lambda msg: sent.append((msg.wrench.force.x, msg.wrench.torque.z))

        def broken(*_args, **_kwargs):
            raise RuntimeError("a bug in the step")

        node.runtime.on_odometry = broken
        node._on_odom(
            serialize_message(
                conv.fill_odometry(conv.new_odometry("odom", "base_link"), 0, "enu", 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
            )
        )  # a raw subscription's bytes
        assert sent == [(0.0, 0.0)]
        assert node.lifecycle_state() == "unconfigured" and node.runtime is None
        node.destroy_node()
    finally:
        context.try_shutdown()
