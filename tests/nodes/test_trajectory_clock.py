"""trajectory_node over real DDS: no /clock message stops it (negative, out-of-range, far-future), and its
time base cannot be changed at run time."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from rosgraph_msgs.msg import Clock

from iqv_metrics.nodeset.processes import NodeProcess
from iqv_vessel_sim.ros import conversions as conv

from node_harness import Probe, fresh_domain, log_text, start, stop, wait_for

DT_NS = 30_000_000
#: on sim time, 0.03 s samples, 20-sample windows every 10 samples from 2 before the sample
PARAMS = {"use_sim_time": True, "sample_period": 0.03, "preview_samples": 20, "publish_every": 10, "back_samples": 2}


def clocked_node(tmp_path: Path) -> tuple[NodeProcess, Probe, list[Any], Any]:
    """trajectory_node on sim time and a probe that listens to its windows and publishes /clock, once the
    first window (at the node's start, before any /clock) is in: (process, probe, windows, /clock publisher)."""
    domain = fresh_domain()
    proc = start("trajectory", PARAMS, tmp_path, domain)
    probe = Probe(domain)
    try:
        refs = probe.listen_reference()
        clock = probe.publisher("/clock", Clock)
        wait_for(lambda: refs, 30.0, "the first window")
    except BaseException:
        probe.close()
        stop(proc)
        raise
    return proc, probe, refs, clock


def clock_subscribed(probe: Probe) -> None:
    """Wait until the node subscribes /clock (a message sent before the match is lost), then a moment more."""
    wait_for(lambda: probe.node.count_subscribers("/clock") >= 1, 10.0, "the /clock subscription")
    time.sleep(0.3)


def window_at_one_second(refs: list[Any]) -> list[Any]:
    """The windows published for /clock at t = 1 s: k = 33, from sample 31 (back_samples 2)."""
    return wait_for(
        lambda: [m for m in list(refs) if conv.stamp_ns(m.header.stamp) == 31 * DT_NS], 5.0, "the window for t = 1 s"
    )


def test_bad_clock_messages_are_rejected_and_the_node_goes_on(tmp_path):
    proc, probe, refs, clock = clocked_node(tmp_path)
    try:
        clock_subscribed(probe)

        def send(sec: int, nanosec: int) -> None:
            msg = Clock()
            msg.clock.sec, msg.clock.nanosec = sec, nanosec
            clock.publish(msg)
            time.sleep(0.15)  # /clock is keep-last 1 at the node: one message at a time

        send(-1, 0)  # killed the node before
        send(0, 2_000_000_000)
        send(2**31 - 1, 999_999_999)  # its window would end past the largest stamp
        assert proc.alive(), log_text(proc)
        send(1, 0)  # a good time: k = 33, a new window from sample 31
        w = window_at_one_second(refs)
        assert len(w[0].points) == 20
        text = log_text(proc)
        assert "rejected /clock message" in text, text  # the next one is throttled, counted
        assert "past the largest ROS stamp" in text, text
    finally:
        probe.close()
        code = stop(proc)
    assert code == 0, log_text(proc)
    assert "rejected_clock 3" in log_text(proc)


def set_use_sim_time(probe: Probe, proc: NodeProcess, value: bool, node: str = "trajectory") -> tuple[bool, str]:
    """set_parameters use_sim_time := ``value`` on ``node`` (the process ``proc``): (successful, reason).

    No answer is a failure that says what the domain held: a request goes only to the servers the
    client has matched when it is sent, so a second ``node`` on the domain, or a process that died,
    shows there instead of as a bare time-out (waiting longer does not bring a lost answer)."""
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    service = f"/{node}/set_parameters"
    client = probe.node.create_client(SetParameters, service)
    assert client.wait_for_service(10.0), f"no {service} within 10 s:\n{log_text(proc)}"
    pv = ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=value)
    fut = client.call_async(SetParameters.Request(parameters=[Parameter(name="use_sim_time", value=pv)]))
    try:
        wait_for(fut.done, 20.0, f"the {service} answer")
    except AssertionError as exc:
        raise AssertionError(
            f"{exc}: {probe.node.count_services(service)} server(s) of it on the domain, nodes "
            f"{sorted(probe.node.get_node_names())}, {node} {'alive' if proc.alive() else 'exited'}:\n{log_text(proc)}"
        ) from None
    servers = probe.node.count_services(service)
    assert servers == 1, f"{servers} servers of {service} on the domain: another {node} answers there too"
    probe.node.destroy_client(client)
    res = fut.result().results[0]
    return res.successful, res.reason


def test_a_runtime_change_of_use_sim_time_is_refused(tmp_path):
    """Flipped to the system clock, the node would jump decades ahead of the /clock the others run on."""
    proc, probe, refs, clock = clocked_node(tmp_path)
    try:
        ok, reason = set_use_sim_time(probe, proc, False)
        assert not ok and "use_sim_time" in reason and "time base" in reason, reason
        ok, reason = set_use_sim_time(probe, proc, True)  # the value it has: fine
        assert ok, reason
        # still on sim time: /clock at t = 1 s gives the window from sample 31
        clock_subscribed(probe)
        msg = Clock()
        msg.clock.sec = 1
        clock.publish(msg)
        window_at_one_second(refs)
        assert proc.alive(), log_text(proc)
    finally:
        probe.close()
        code = stop(proc)
    assert code == 0, log_text(proc)


def test_the_simulator_refuses_a_runtime_change_of_use_sim_time_too(tmp_path):
    """The /clock source itself: on sim time it would wait for the clock it publishes."""
    domain = fresh_domain()
    proc = start("sim", {"dt": 0.03, "duration": 1.0}, tmp_path, domain)
    probe = Probe(domain)
    try:
        ok, reason = set_use_sim_time(probe, proc, True, node="vessel_sim")
        assert not ok and "use_sim_time" in reason and "time base" in reason, reason
        ok, reason = set_use_sim_time(probe, proc, False, node="vessel_sim")  # the value it has: fine
        assert ok, reason
    finally:
        probe.close()
        code = stop(proc)
    assert code == 0, log_text(proc)
