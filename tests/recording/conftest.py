"""Fixtures for the recording tests: a DDS domain for the session, an rclpy context per test."""

from __future__ import annotations

import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from procs import ensure_ros_env

ensure_ros_env()


@pytest.fixture
def ros_node(request: pytest.FixtureRequest) -> Iterator[object]:
    """An rclpy node in its own context (publishers/subscribers of the test), and its executor."""
    rclpy = pytest.importorskip("rclpy")
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = Node(f"test_{request.node.name}"[:60].replace("[", "_").replace("]", "_").replace("-", "_"), context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    node.test_executor = executor  # type: ignore[attr-defined]
    try:
        yield node
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
