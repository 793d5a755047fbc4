"""Helpers for the node-set tests: real DDS, nodes as separate processes.

Executables are the colcon install's, found through ament_index_python exactly
as ``ros2 run`` does (iqv_metrics.nodeset.processes.executable_path); each process
gets a clean copy of the environment with the run's ROS_DOMAIN_ID (fresh_domain: claimed
on the host for the run, iqv_metrics.nodeset.domains), ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and
ROS_PYTHON_CHECK_FIELDS=1, and is stopped with SIGINT.
"""

from __future__ import annotations

import os
import sys
import threading
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pytest

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT / "tests") not in sys.path:
    sys.path.insert(0, str(ROOT / "tests"))

rclpy = pytest.importorskip("rclpy")

from iqv_metrics.nodeset import domains, parameters, processes  # noqa: E402

if TYPE_CHECKING:
    from iqv_metrics.nodeset.experiment import Experiment


def fresh_domain() -> int:
    """The DDS domain for one test: the run's own, claimed on this host for the run.

    Every test stops its nodes before the next starts, so one domain per run is enough; what
    isolates the run from any other on the host is that no two live runs hold the same id
    (iqv_metrics.nodeset.domains: a run whose ROS_DOMAIN_ID another holds moves to a free one).
    """
    return domains.run_domain()


def node_env(domain: int) -> dict[str, str]:
    env = processes.node_environment(domain)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_PYTHON_CHECK_FIELDS"] = "1"
    return env


def start(
    key: str, params: Mapping[str, Any] | None, tmp: Path, domain: int, tag: str = "", extra_args: tuple[str, ...] = ()
) -> processes.NodeProcess:
    """Start node ``key`` (sim, trajectory, controller) from the install with a params file."""
    package, exe, node_name = processes.NODES[key]
    pfile = None
    if params is not None:
        pfile = parameters.write_params_file(tmp / f"{node_name}{tag}.yaml", node_name, params)
    return processes.start_node(key, package, exe, pfile, tmp / f"{node_name}{tag}.log", node_env(domain), extra_args)


def experiment_on(scenario_file: str | Path, sets: list[str], out: Path, **options: Any) -> Experiment:
    """iqv-experiment's Experiment of a scenario file with ``--set`` items, on this run's DDS domain."""
    from iqv_metrics.nodeset.experiment import Experiment
    from iqv_metrics.scenario import load_scenario_dict, scenario_from_dict

    data, base = load_scenario_dict(scenario_file, sets)
    return Experiment(scenario_from_dict(data, base), base, out, domain_id=fresh_domain(), **options)


def log_text(proc: processes.NodeProcess) -> str:
    try:
        return proc.log_path.read_text(errors="replace")
    except FileNotFoundError:
        return ""


def stop(proc: processes.NodeProcess) -> int | None:
    return processes.stop_process(proc)


class Probe:
    """An rclpy node in this test process (own context, executor thread) to publish and listen."""

    def __init__(self, domain: int) -> None:
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions

        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(f"probe_{os.getpid()}", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.received: dict[str, list[Any]] = {}
        self._subscriptions: dict[str, Any] = {}
        self.lock = threading.Lock()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except Exception:
            pass

    def listen(self, topic: str, msg_type: Any, qos: Any = None) -> list[Any]:
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        store: list[Any] = []
        self.received[topic] = store
        if qos is None:
            qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self._subscriptions[topic] = self.node.create_subscription(msg_type, topic, store.append, qos)
        return store

    def listen_reference(self, depth: int = 10) -> list[Any]:
        """trajectory_node's ``reference`` windows as a late joiner gets them (reliable, transient local)."""
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from trajectory_msgs.msg import MultiDOFJointTrajectory

        latched = QoSProfile(
            depth=depth, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
        )
        return self.listen("reference", MultiDOFJointTrajectory, latched)

    def matched(self, *topics: str) -> bool:
        """Every listened topic named has a matched publisher (a sample sent before the match is lost)."""
        return all(self._subscriptions[t].get_publisher_count() > 0 for t in topics)

    def publisher(self, topic: str, msg_type: Any, qos: Any = None) -> Any:
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        if qos is None:
            qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        return self.node.create_publisher(msg_type, topic, qos)

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=2.0)
        self.node.destroy_node()
        self.context.try_shutdown()
        self._thread.join(timeout=5.0)


def wait_for(cond: Callable[[], Any], timeout: float, what: str = "condition", poll: float = 0.02) -> Any:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = cond()
        if value:
            return value
        time.sleep(poll)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def publish_until(
    publish: Callable[[], None], cond: Callable[[], Any], timeout: float, what: str = "condition", every: float = 0.25
) -> Any:
    """publish() now and again every ``every`` s until cond() holds (its value), else AssertionError.

    For best-effort topics and a writer that may not have matched the reader yet: DDS drops a
    sample sent before the match, so a test that sends one message must send it again."""
    end = time.monotonic() + timeout
    while True:
        publish()
        try:
            return wait_for(cond, min(every, max(end - time.monotonic(), 0.0)), what)
        except AssertionError:
            if time.monotonic() >= end:
                raise AssertionError(f"timed out after {timeout} s waiting for {what}") from None


def wait_exit(proc: processes.NodeProcess, timeout: float) -> int:
    try:
        return proc.popen.wait(timeout)
    except Exception:
        stop(proc)
        raise AssertionError(f"{proc.key} did not exit within {timeout} s:\n{log_text(proc)}") from None
