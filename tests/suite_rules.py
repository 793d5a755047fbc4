"""Rules of the test suite, as a pytest plugin (loaded by tests/conftest.py).

- Markers: ``full`` (the long tier, deselected by default, run by
  ``make test-full``) and ``expected_skip(reason)``.
- In CI (the environment variable ``CI`` set to anything but ``""``, ``0``,
  ``false`` or ``no``) a skipped test is a failure: a test that CI cannot run
  means CI lacks something the suite needs. A skip is accepted only when it
  is expected: the test carries ``@pytest.mark.expected_skip("why")``, or the
  skip reason starts with ``EXPECTED_SKIP_PREFIX`` (for module-level skips,
  which no marker reaches).
"""

from __future__ import annotations

import os
from collections.abc import Generator
from typing import Any

import pytest

EXPECTED_SKIP_PREFIX = "expected skip:"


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
