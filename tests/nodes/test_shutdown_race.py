"""A SIGINT that shuts the context down between rclpy's check and its shutdown is a clean stop."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
import rclpy.node

from iqv_vessel_sim.ros import node_support

ROOT = Path(__file__).resolve().parents[2]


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


def test_a_sigint_between_construction_and_spin_is_a_clean_stop(monkeypatch: pytest.MonkeyPatch) -> None:
    """The node is built and has logged its start-up, and SIGINT lands while the executor is made."""
    destroyed: list[str] = []

    class Built(rclpy.node.Node):
        def __init__(self) -> None:
            super().__init__("built_then_interrupted")

        def destroy_node(self) -> None:
            destroyed.append(self.get_name())
            super().destroy_node()

    def interrupted(*_args: object, **_kwargs: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(node_support, "SingleThreadedExecutor", interrupted)
    assert node_support.run_node(Built, "built_then_interrupted", []) == 0
    assert destroyed == ["built_then_interrupted"]
    assert not rclpy.ok()


def test_a_sigint_turned_into_a_pybind_error_in_a_callback_is_a_clean_stop(monkeypatch: pytest.MonkeyPatch) -> None:
    """SIGINT landing while a callback is inside rclpy: pybind turns the KeyboardInterrupt raised there into
    RuntimeError("Unable to convert call argument ..."), and the context can still be up. Exit 0, not 2."""
    previous = signal.getsignal(signal.SIGINT)
    monkeypatch.setattr(node_support, "_INTERRUPTED", [])

    class Publishing(rclpy.node.Node):
        def __init__(self) -> None:
            super().__init__("interrupted_while_publishing")
            self.create_timer(0.01, self.tick)

        def tick(self) -> None:
            try:
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(1.0)  # the handler runs here, in this thread
            except KeyboardInterrupt:
                raise RuntimeError("Unable to convert call argument '0' of type 'object' to Python object") from None

    try:
        assert node_support.run_node(Publishing, "interrupted_while_publishing", []) == 0
    finally:
        signal.signal(signal.SIGINT, previous)
    assert not rclpy.ok()


def test_an_error_without_a_sigint_is_still_exit_2(monkeypatch: pytest.MonkeyPatch) -> None:
    previous = signal.getsignal(signal.SIGINT)
    monkeypatch.setattr(node_support, "_INTERRUPTED", [])

    class Failing(rclpy.node.Node):
        def __init__(self) -> None:
            super().__init__("fails_in_a_callback")
            self.create_timer(0.01, self.tick)

        def tick(self) -> None:
            raise RuntimeError("a real bug")

    try:
        assert node_support.run_node(Failing, "fails_in_a_callback", []) == 2
    finally:
        signal.signal(signal.SIGINT, previous)


def test_start_up_objects_are_frozen_for_the_spin_and_given_back_at_the_clean_up(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """run_node freezes what start-up built (gc.freeze: no later collection scans it) just before the spin,
    and gives it back at the clean-up, where the node, a reference cycle (its timer holds its method), is
    then collected: its DDS participant ends inside the watched clean-up, not at the interpreter's exit."""
    import gc
    import weakref

    previous = signal.getsignal(signal.SIGINT)
    monkeypatch.setattr(node_support, "_INTERRUPTED", [])
    frozen_in_spin: list[int] = []
    made: list[weakref.ref[rclpy.node.Node]] = []

    class Spinning(rclpy.node.Node):
        def __init__(self) -> None:
            super().__init__("frozen_while_spinning")
            made.append(weakref.ref(self))
            self.create_timer(0.01, self.tick)

        def tick(self) -> None:
            if not frozen_in_spin:
                frozen_in_spin.append(gc.get_freeze_count())
                os.kill(os.getpid(), signal.SIGINT)  # rclpy's handler: the spin ends, a clean stop

    try:
        assert node_support.run_node(Spinning, "frozen_while_spinning", []) == 0
    finally:
        signal.signal(signal.SIGINT, previous)
    assert frozen_in_spin and frozen_in_spin[0] > 1000, frozen_in_spin  # the interpreter's objects, at least
    assert gc.get_freeze_count() == 0
    assert made and made[0]() is None, "the node outlived run_node's clean-up"


STUCK_NODE = """
import sys, time
import rclpy.node
from iqv_vessel_sim.ros import node_support

node_support.CLEANUP_WATCHDOG_S = 1.0


class Stuck(rclpy.node.Node):
    def __init__(self):
        super().__init__("stuck_in_clean_up")
        self.create_timer(0.05, lambda: print("spinning", flush=True))

    def destroy_node(self):
        time.sleep(60.0)  # a clean-up that does not end


sys.exit(node_support.run_node(Stuck, "stuck", []))
"""


def test_a_clean_up_that_hangs_dumps_the_stacks_and_exits_1(tmp_path: Path) -> None:
    """A node process whose clean-up hangs after SIGINT says where and ends, instead of waiting for a SIGKILL."""
    from node_harness import fresh_domain, node_env

    env = node_env(fresh_domain())
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src" / "iqv_vessel_sim"), env.get("PYTHONPATH", "")])
    script = tmp_path / "stuck_node.py"
    script.write_text(STUCK_NODE)
    proc = subprocess.Popen(
        [sys.executable, str(script)], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == "spinning"
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=40.0)  # the clean-up alone would take 60 s
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 1, err
    assert "Timeout (0:00:01)!" in err and "in destroy_node" in err, err
