"""trajectory_node with anchor_to_vessel over real DDS: nothing is published before the first odometry, bad
odometry is ignored and counted, and the windows then start at the vessel and join the path."""

from __future__ import annotations

import math
import time

from nav_msgs.msg import Odometry

from iqv_trajectory.trajectories import trajectory_from_config
from iqv_vessel_sim.ros import conversions as conv

from node_harness import Probe, fresh_domain, log_text, start, stop, wait_exit, wait_for

DT = 0.1  # s, sample period
PATH = {"type": "linear", "start": [0.0, 0.0], "velocity": [1.0, 0.0]}  # north at 1 m/s along y = 0
JOIN = 3.0  # s
STAMP_NS = 1_000_000_000  # the odometry's stamp: sample 10
X, Y, PSI, U, V = -5.0, 7.0, 1.0, 0.5, 0.1  # NED pose and body velocity, off the path
START_S = 0.5  # s, the trajectory's t = 0: samples at 0.5 + j DT


def odometry(x: float, stamp_ns: int = STAMP_NS) -> Odometry:
    msg = conv.new_odometry("odom", "base_link")  # ENU on the wire: the node must convert
    return conv.fill_odometry(msg, stamp_ns, "enu", x, Y, PSI, U, V, 0.0)


def test_the_first_window_starts_at_the_vessel_and_joins_the_path(tmp_path):
    domain = fresh_domain()
    proc = start(
        "trajectory",
        {
            "use_sim_time": True,
            "sample_period": DT,
            "preview_samples": 80,
            "publish_every": 40,
            "back_samples": 2,
            "trajectory": str(PATH).replace("'", ""),
            "anchor_to_vessel": True,
            "join_duration": JOIN,
            "start_time": START_S,
        },
        tmp_path,
        domain,
    )
    probe = Probe(domain)
    try:
        refs = probe.listen_reference()
        odom = probe.publisher("odom", Odometry)
        wait_for(lambda: odom.get_subscription_count() >= 1, 30.0, "the node's odom subscription")
        wait_for(lambda: probe.node.count_publishers("reference") >= 1, 10.0, "the reference publisher")
        time.sleep(0.5)  # a latched window would have arrived by now
        assert refs == [], "published before any odometry"

        odom.publish(odometry(float("nan")))  # ignored and counted
        time.sleep(0.3)
        assert refs == [], "published on non-finite odometry"
        odom.publish(odometry(X + 1.0, 200_000_000))  # before the trajectory's t = 0: passed over
        time.sleep(0.3)
        assert refs == [], "anchored before the trajectory's t = 0"
        odom.publish(odometry(X))
        wait_for(lambda: refs, 10.0, "the first anchored window")
        window = conv.ReferenceWindow(refs[0])
        assert window.first_ns == STAMP_NS - 2 * int(DT * 1e9)  # back_samples before the stamp

        # at the stamp: the vessel's position and earth-frame velocity R(psi) [u, v]
        vx, vy = U * math.cos(PSI) - V * math.sin(PSI), U * math.sin(PSI) + V * math.cos(PSI)
        at = window.exact(STAMP_NS)
        assert at is not None
        for got, want in (
            (at.x, X),
            (at.y, Y),
            (at.x1, vx),
            (at.y1, vy),
            (at.x2, 0.0),
            (at.y2, 0.0),
            (at.psi, math.atan2(vy, vx)),
        ):  # (16): the course, psi + beta
            assert abs(got - want) < 1e-6, (got, want)
        first = window.point(0)  # before the stamp: the vessel's constant-velocity motion
        assert abs(first.x - (X - 2 * DT * vx)) < 1e-6 and abs(first.y - (Y - 2 * DT * vy)) < 1e-6

        # from the end of the join on: the path itself (and in between neither the vessel nor the path)
        path = trajectory_from_config(PATH, "trajectory")
        for i, ns in enumerate(window.stamps):
            p = path.sample(ns * 1e-9 - START_S)
            pt = window.point(i)
            gap = math.hypot(pt.x - p.x, pt.y - p.y)
            if ns >= STAMP_NS + JOIN * 1e9:
                assert gap < 1e-6 and abs(pt.x1 - p.x1) < 1e-6 and abs(pt.psi) < 1e-6, (ns, pt, p)
            elif ns == STAMP_NS + JOIN * 1e9 / 2:
                assert gap > 1.0, (ns, pt, p)
        assert window.last_ns > STAMP_NS + JOIN * 1e9
        assert proc.alive(), log_text(proc)
    finally:
        probe.close()
        code = stop(proc)
    text = log_text(proc)
    assert code == 0, text
    assert "ignored odometry for anchoring" in text and "before the trajectory's t = 0" in text, text
    assert "anchored True" in text and "rejected_odometry 1" in text, text


def test_a_join_duration_out_of_range_stops_the_start_naming_it(tmp_path):
    proc = start("trajectory", {"anchor_to_vessel": True, "join_duration": 0.0}, tmp_path, fresh_domain())
    code = wait_exit(proc, 60.0)
    text = log_text(proc)
    assert code == 1, text
    assert "cannot start: parameter 'join_duration'" in text and "Traceback" not in text, text
