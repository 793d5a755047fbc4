"""Rules of the test suite, as a pytest plugin (loaded by tests/conftest.py).

- Markers: ``full`` (the long tier, deselected by default, run by
  ``make test-full``) and ``expected_skip(reason)``.
- In CI (the environment variable ``CI`` set to anything but ``""``, ``0``,
  ``false`` or ``no``) a skipped test is a failure: a test that CI cannot run
  means CI lacks something the suite needs. A skip is accepted only when it
  is expected: the test carries ``@pytest.mark.expected_skip("why")``, or the
  skip reason starts with ``EXPECTED_SKIP_PREFIX`` (for module-level skips,
  which no marker reaches).
- A test module leaves no ROS node behind. Once its last test and its module-scoped
  fixtures are torn down, the garbage collector runs (an in-process node kept by a
  reference cycle stays on the DDS domain after destroy_node and its context's
  shutdown until collected), and a child process of the test run whose argv holds
  ``--ros-args`` that is still alive ``LEFTOVER_GRACE_S`` later is killed, and that
  teardown fails naming it. The workers of a parallel run each keep one DDS domain
  for all their tests, so a node left running would meet the next module's nodes.
"""

from __future__ import annotations

import gc
import os
import signal
import time
from collections.abc import Generator
from typing import Any

import pytest

EXPECTED_SKIP_PREFIX = "expected skip:"
#: Seconds a test module's node processes may take to end after its last teardown (a stop under load).
LEFTOVER_GRACE_S = 10.0


def in_ci() -> bool:
    return os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no")


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers", "full: a full-length check (minutes); deselected by default, run by make test-full (-m full)"
    )
    config.addinivalue_line("markers", "expected_skip(reason): this test may skip in CI for the stated reason")


def _skip_reason(longrepr: Any) -> str:
    if isinstance(longrepr, tuple) and len(longrepr) == 3:
        return str(longrepr[2]).removeprefix("Skipped: ")
    return str(longrepr)


def _unexpected(reason: str, marker: pytest.Mark | None) -> bool:
    if marker is not None:
        return False
    return not reason.lower().startswith(EXPECTED_SKIP_PREFIX)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[None]) -> Generator[None, Any, None]:
    outcome = yield
    report = outcome.get_result()
    if not (report.skipped and in_ci()) or hasattr(report, "wasxfail"):
        return
    marker = item.get_closest_marker("expected_skip")
    if marker is not None and not (marker.args or marker.kwargs.get("reason")):
        report.outcome = "failed"
        report.longrepr = f"{item.nodeid}: expected_skip needs a reason, e.g. expected_skip('no GPU here')"
        return
    reason = _skip_reason(report.longrepr)
    if _unexpected(reason, marker):
        report.outcome = "failed"
        report.longrepr = (
            f"skipped in CI: {reason}\n(a test CI cannot run fails it; mark the test "
            f"expected_skip('why') if this skip is intended)"
        )


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector: pytest.Collector) -> Generator[None, Any, None]:
    """A whole module skipped at import (``pytest.importorskip`` at module level)."""
    outcome = yield
    report = outcome.get_result()
    if not (report.skipped and in_ci()):
        return
    reason = _skip_reason(report.longrepr)
    if _unexpected(reason, None):
        report.outcome = "failed"
        report.longrepr = f"module skipped in CI: {reason}"


def node_children() -> dict[int, str]:
    """This process's live child processes that are ROS nodes (``--ros-args`` in their argv): pid -> argv."""
    me, found = os.getpid(), {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            if int(fields[1]) != me or fields[0] == "Z":  # field 4 is the parent; a zombie has ended
                continue
            with open(f"/proc/{entry}/cmdline", "rb") as f:
                argv = f.read().split(b"\0")
        except (OSError, IndexError, ValueError):
            continue  # gone in between, or not ours to read
        if b"--ros-args" in argv:
            found[int(entry)] = " ".join(a.decode(errors="replace") for a in argv if a)
    return found


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_teardown(item: pytest.Item, nextitem: pytest.Item | None) -> Generator[None, Any, None]:
    yield
    module = getattr(item, "module", None)  # a pytest.Function's; other items have none
    if nextitem is not None and getattr(nextitem, "module", None) is module:
        return
    # An in-process node that a reference cycle keeps (ControllerNode does) stays on the domain, its DDS
    # participant with it, after destroy_node and the context's shutdown, until the cycle is collected.
    gc.collect()
    if not os.path.isdir("/proc"):
        return  # no process table to read (not Linux)
    left = node_children()
    end = time.monotonic() + LEFTOVER_GRACE_S
    while left and time.monotonic() < end:
        time.sleep(0.1)
        left = node_children()
    for pid in left:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    if left:
        names = "; ".join(f"pid {pid}: {argv[:200]}" for pid, argv in sorted(left.items()))
        where = module.__name__ if module is not None else item.nodeid
        raise AssertionError(f"{where} left node processes running: {names}")
