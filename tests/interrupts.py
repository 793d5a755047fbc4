"""A long command of the lab interrupted with Ctrl-C (SIGINT), for the tests of iqv-campaign and iqv-tune.

The command runs as a child process; once the test's condition shows that it is under way (runs or trials
on disk), it gets SIGINT. What every such command owes then: exit status 130, no traceback, and one line
that says what was kept (the line with "interrupted", returned for the test to read further).
"""

from __future__ import annotations

import signal
import subprocess
import time
from collections.abc import Callable, Mapping, Sequence


def interrupted_line(
    cmd: Sequence[str], env: Mapping[str, str], under_way: Callable[[], bool], timeout: float, what: str
) -> str:
    """Run ``cmd``, SIGINT it once ``under_way()`` holds (within ``timeout`` s, the child still running),
    check that it ended as an interrupted command should, and return its one "interrupted" line."""
    proc = subprocess.Popen(list(cmd), env=dict(env), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + timeout
        while not under_way():
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, f"no {what} within {timeout} s"
            time.sleep(0.02)
        proc.send_signal(signal.SIGINT)
        _, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr, stderr
    (line,) = [ln for ln in stderr.splitlines() if "interrupted" in ln]
    return line
