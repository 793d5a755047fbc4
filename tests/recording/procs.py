"""Starting node processes for the recording tests (real DDS, separate processes).

Nodes run as ``python -m iqv_metrics.<node>`` with the checkout's source
directories first on PYTHONPATH (the files under test, like tests/conftest.py),
with the venv's own interpreter and a copy of this environment (DESIGN.md:
the wheels' set-up mark is then valid). Every test run uses one DDS domain
(``ROS_DOMAIN_ID`` from the environment, or a random one) kept on localhost.
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("iqv_vessel_sim", "iqv_trajectory", "iqv_controller", "iqv_metrics")


def ensure_ros_env() -> None:
    """One domain for this test process and its children, traffic kept on this host."""
    os.environ.setdefault("ROS_DOMAIN_ID", str(random.Random().randint(150, 230)))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_PYTHON_CHECK_FIELDS", "1")


def child_env(extra: dict[str, str] | None = None) -> dict[str, str]:
    ensure_ros_env()
    env = dict(os.environ)
    paths = [str(ROOT / "src" / p) for p in PACKAGES]
    if env.get("PYTHONPATH"):
        paths.append(env["PYTHONPATH"])
    env["PYTHONPATH"] = os.pathsep.join(paths)
    env["PYTHONUNBUFFERED"] = "1"
    env.setdefault("RCUTILS_LOGGING_BUFFERED_STREAM", "0")
    if extra:
        env.update(extra)
    return env


class NodeProcess:
    """A node in its own process; stdout+stderr collected; stop by signal."""

    def __init__(
        self,
        module: str,
        params: dict[str, object] | None = None,
        args: Sequence[str] = (),
        cwd: Path | None = None,
        extra_env: dict[str, str] | None = None,
    ) -> None:
        cmd = [sys.executable, "-m", module, *args]
        if params:
            cmd.append("--ros-args")
            for k, v in params.items():
                cmd += ["-p", f"{k}:={ros_value(v)}"]
        self.cmd = cmd
        self.proc = subprocess.Popen(
            cmd,
            cwd=cwd,
            env=child_env(extra_env),
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            start_new_session=True,
        )
        self._lines: list[str] = []
        self._lock = threading.Lock()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            with self._lock:
                self._lines.append(line)

    @property
    def output(self) -> str:
        with self._lock:
            return "".join(self._lines)

    def wait_for(self, text: str, timeout: float = 15.0) -> None:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if text in self.output:
                return
            if self.proc.poll() is not None:
                self._reader.join(timeout=2.0)
                if text in self.output:
                    return
                raise AssertionError(
                    f"{self.cmd} exited ({self.proc.returncode}) before printing {text!r}:\n{self.output}"
                )
            time.sleep(0.02)
        raise AssertionError(f"{self.cmd}: no {text!r} within {timeout} s:\n{self.output}")

    def stop(self, sig: int = signal.SIGINT, timeout: float = 15.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        try:
            rc = self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            rc = self.proc.wait(timeout=5.0)
            raise AssertionError(f"{self.cmd} did not stop on {sig} within {timeout} s:\n{self.output}") from None
        self._reader.join(timeout=2.0)
        return rc

    def wait(self, timeout: float = 20.0) -> int:
        try:
            rc = self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.send_signal(signal.SIGINT)
            self.proc.wait(timeout=5.0)
            raise AssertionError(f"{self.cmd} still running after {timeout} s:\n{self.output}") from None
        self._reader.join(timeout=2.0)
        return rc

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=5.0)


def ros_value(v: object) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (list, tuple)):
        return "[" + ",".join("'" + x + "'" if isinstance(x, str) else ros_value(x) for x in v) + "]"
    if isinstance(v, str):
        return v if v else "''"
    return repr(v)


def wait_until(
    cond: Callable[[], bool], timeout: float, spin: Callable[[], None] | None = None, what: str = "condition"
) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return
        if spin is not None:
            spin()
        else:
            time.sleep(0.02)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")
