"""node_support.poll_clock over real DDS: /clock never wakes the executor, a take moves the node's clock,
a bad message is refused; the subscription's QoS-event handlers are out of the wait set too (left in, an
event of a subscription that is not there woke the executor again and again: a busy loop)."""

from __future__ import annotations

import time
from typing import Any

import pytest
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock

from node_harness import Probe, fresh_domain, publish_until, wait_for


def clock_msg(sec: int, nanosec: int = 0) -> Clock:
    msg = Clock()
    msg.clock.sec, msg.clock.nanosec = sec, nanosec
    return msg


@pytest.fixture
def polled() -> Any:
    """(probe, node, executor, take, calls, wait-set additions): a sim-time node whose /clock is polled."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from iqv_vessel_sim.ros.node_support import poll_clock

    domain = fresh_domain()
    probe = Probe(domain)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(
        "polled_clock", context=context, parameter_overrides=[Parameter("use_sim_time", value=True)]
    )
    calls: list[bool] = []
    take = poll_clock(node, calls.append)
    assert take is not None
    sub: Any = node._time_source._clock_sub
    added: list[int] = []
    for handler in sub.event_handlers:  # counts every time the executor puts one in its wait set
        inner = handler.add_to_wait_set

        def counting(wait_set: Any, _inner: Any = inner) -> None:
            added.append(1)
            _inner(wait_set)

        handler.add_to_wait_set = counting
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        yield probe, node, executor, take, calls, added
    finally:
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        context.try_shutdown()
        probe.close()


def test_the_executor_never_takes_clock_and_a_take_moves_the_clock(polled):
    probe, node, executor, take, calls, added = polled
    pub = probe.publisher("/clock", Clock)
    wait_for(lambda: pub.get_subscription_count() >= 1, 10.0, "the /clock subscription matched")
    for sec in range(1, 21):
        pub.publish(clock_msg(sec))
        executor.spin_once(timeout_sec=0.01)
    end = time.monotonic() + 0.3
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)
    assert calls == [], "the executor handed /clock to the node"
    assert added == [], "the /clock subscription's event handlers were in the executor's wait set"
    assert node.get_clock().now().nanoseconds == 0  # nothing taken yet: the clock has not moved
    # keep-last 1: the take gets the newest message only
    wait_for(take, 5.0, "a /clock message to take")
    assert calls == [True]
    assert node.get_clock().now().nanoseconds == 20 * 10**9
    assert take() is False  # nothing new since


def test_a_negative_clock_is_refused_and_the_clock_keeps_its_time(polled):
    probe, node, executor, take, calls, added = polled
    pub = probe.publisher("/clock", Clock)
    publish_until(lambda: pub.publish(clock_msg(7)), take, 10.0, "the first /clock taken")
    assert node.get_clock().now().nanoseconds == 7 * 10**9
    publish_until(lambda: pub.publish(clock_msg(-1)), take, 10.0, "the negative /clock taken")
    assert calls[-1] is False
    assert node.get_clock().now().nanoseconds == 7 * 10**9


def test_no_clock_subscription_without_sim_time():
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from iqv_vessel_sim.ros.node_support import poll_clock

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=fresh_domain(), signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("wall_clock", context=context)
    try:
        assert poll_clock(node) is None
    finally:
        node.destroy_node()
        context.try_shutdown()
