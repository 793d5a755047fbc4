"""The per-step streams are volatile: a late joiner gets the samples from then on, and a recorded run
still has every step (the start-up handshake holds the first step until the recorders have matched).

Real DDS, the nodes in their own processes; the late joiner is this test's process.
"""

from __future__ import annotations

import pytest
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from iqv_vessel_sim.ros import conversions as conv

from node_harness import ROOT, Probe, fresh_domain, log_text, start, stop, wait_for

DT = 0.03
DT_NS = 30_000_000


def echo_qos(probe: Probe, topic: str) -> QoSProfile:
    """What ``ros2 topic echo`` asks for: the publishers' durability when they all offer the same."""
    offers = [i.qos_profile for i in probe.node.get_publishers_info_by_topic(topic)]
    latched = bool(offers) and all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offers)
    return QoSProfile(
        depth=1000,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
        history=HistoryPolicy.KEEP_LAST,
    )


def test_a_late_subscriber_is_handed_no_old_samples(tmp_path):
    """Joining odom and wrench_applied 1.5 s (50 steps) into a run, with the QoS the offer suggests, the
    first sample received is one published after joining; with transient-local publishers of depth
    1,000 it was the run's first (t = 0) and 50 old samples came at once."""
    domain = fresh_domain()
    sim = start(
        "sim",
        {
            "vessel_file": "kambara.yaml",
            "dt": DT,
            "pacing": "realtime",
            "real_time_factor": 2.0,
            "real_time_deadline": "hold",  # no controller here: the steps go on with zero thrust
            "wait_for_controller": False,
            "command_timeout": 0.1,
            "qos_depth": 1000,
        },
        tmp_path,
        domain,
    )
    probe = Probe(domain)
    try:
        clock = probe.listen("/clock", Clock)
        wait_for(lambda: clock and conv.stamp_ns(clock[-1].clock) >= 50 * DT_NS, 30.0, "50 steps of /clock")
        for topic in ("odom", "wrench_applied"):
            wait_for(lambda t=topic: probe.node.get_publishers_info_by_topic(t), 10.0, f"the {topic} publisher")
            offer = probe.node.get_publishers_info_by_topic(topic)[0].qos_profile
            assert offer.durability == DurabilityPolicy.VOLATILE, (topic, offer)
            assert offer.reliability == ReliabilityPolicy.RELIABLE, (topic, offer)
        joined_ns = conv.stamp_ns(clock[-1].clock)  # every sample stamped before this was published earlier
        odom = probe.listen("odom", Odometry, echo_qos(probe, "odom"))
        applied = probe.listen("wrench_applied", WrenchStamped, echo_qos(probe, "wrench_applied"))
        wait_for(lambda: len(odom) >= 10 and len(applied) >= 10, 30.0, "ten new samples of each")
        first_odom = min(conv.stamp_ns(m.header.stamp) for m in list(odom))
        first_applied = min(conv.stamp_ns(m.header.stamp) for m in list(applied))
        assert first_odom >= joined_ns and first_applied >= joined_ns, (first_odom, first_applied, joined_ns)
    finally:
        probe.close()
        code = stop(sim)
    assert code == 0, log_text(sim)


@pytest.mark.full  # long tier; default tier: tests/recording/test_lockstep_recording.py, the late subscriber
def test_a_recorded_lockstep_run_has_every_step(tmp_path):
    """recorder_node matches before the first step: the recording holds
    odometry and internals for every t_k, k = 0..n, and the applied wrench for every step."""
    from iqv_metrics.bag.reader import read_recording
    from iqv_metrics.nodeset.experiment import run_experiment
    from iqv_vessel_sim.ros.cdr import stamp_ns_from_cdr

    res = run_experiment(
        ROOT / "config" / "scenarios" / "kambara_cycloid_var.yaml",
        ["duration=1.5"],
        tmp_path,
        domain_id=fresh_domain(),
        command_timeout=10.0,  # a loaded machine slows lockstep down, never changes it
    )
    assert res.ok, (res.error, res.problems, res.recording_error, res.missing_samples)
    n = res.scenario.steps
    assert res.series is not None and len(res.series.series["t"]) == n + 1  # read from the recording
    assert res.recording is not None
    rec = read_recording(res.recording)
    assert rec.has_summary and not rec.truncated
    grid = {k * DT_NS for k in range(n + 1)}
    stamps: dict[str, set[int]] = {"/odom": set(), "/controller/internals": set(), "/wrench_applied": set()}
    for m in rec.messages:
        if m.topic in stamps:
            stamps[m.topic].add(stamp_ns_from_cdr(m.data))
    assert stamps["/odom"] == grid and stamps["/controller/internals"] == grid
    assert {k * DT_NS for k in range(n)} <= stamps["/wrench_applied"] <= grid


if __name__ == "__main__":  # pragma: no cover
    pytest.main([__file__, "-q"])
