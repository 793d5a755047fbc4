"""A SIGINT that shuts the context down between rclpy's check and its shutdown is a clean stop."""

from __future__ import annotations

import pytest
import rclpy

from iqv_vessel_sim.ros import node_support


def test_a_context_shut_down_in_between_is_tolerated(monkeypatch: pytest.MonkeyPatch) -> None:
    context = rclpy.Context()
    context.init()
    context.shutdown()

    def raced() -> None:  # what rclpy's try_shutdown does when the signal handler won the race
        context.shutdown()

    with pytest.raises(Exception, match="already called"):
        raced()
    monkeypatch.setattr(rclpy, "try_shutdown", raced)
    node_support.try_shutdown_quietly()  # no error


def test_other_shutdown_errors_are_not_hidden(monkeypatch: pytest.MonkeyPatch) -> None:
    def broken() -> None:
        raise RuntimeError("rcl: something else went wrong")

    monkeypatch.setattr(rclpy, "try_shutdown", broken)
    with pytest.raises(RuntimeError, match="something else"):
        node_support.try_shutdown_quietly()
