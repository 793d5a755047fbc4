"""A /clock subscription that survives a bad message.

rclpy's ``TimeSource`` converts every /clock message with ``Time.from_msg``,
which raises ``ValueError`` for a negative time (``sec = -1``) inside the
executor: one such message from anyone on the domain stops the node. The
guarded time source checks the stamp first (sec >= 0, nanosec < 1e9), rejects
and counts a bad one with a throttled warning, and passes every other message
to rclpy's own handling, so the node's clock, ``use_sim_time`` and jump
callbacks behave as before.
"""
from __future__ import annotations

from typing import Any

from rclpy.node import Node
from rclpy.time_source import TimeSource

NS_PER_S = 1_000_000_000
WARN_THROTTLE_S = 2.0


class GuardedTimeSource(TimeSource):
    """rclpy's TimeSource with the /clock stamp validated before use."""

    def __init__(self, node: Node) -> None:
        self.rejected = 0
        self._logger = node.get_logger()
        super().__init__(node=node)

    def clock_callback(self, msg: Any) -> None:
        clock = msg.clock
        if clock.sec < 0 or clock.nanosec >= NS_PER_S:
            self.rejected += 1
            self._logger.warning(
                f"rejected /clock message with sec = {clock.sec}, nanosec = {clock.nanosec} (expected sec >= 0, "
                f"nanosec < 1e9); {self.rejected} rejected so far", throttle_duration_sec=WARN_THROTTLE_S)
            return
        super().clock_callback(msg)


def install_guarded_time_source(node: Node) -> GuardedTimeSource:
    """Replace the node's time source (created by rclpy.Node) with a GuardedTimeSource; returns it."""
    old: TimeSource = node._time_source  # noqa: SLF001 - rclpy keeps it private and offers no setter
    node.remove_on_set_parameters_callback(old._on_parameter_event)  # noqa: SLF001
    old.detach_node()  # destroys its /clock subscription
    guarded = GuardedTimeSource(node)
    guarded.attach_clock(node.get_clock())
    node._time_source = guarded  # noqa: SLF001
    return guarded
