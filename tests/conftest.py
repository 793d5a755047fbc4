"""Make the four packages importable from the source tree, and load the suite's rules.

Under ``tools/ros-env`` the colcon install space is on ``sys.path`` already;
the source directories go first so that the tests always exercise the files
in this checkout, and plain ``pytest`` (no ROS environment) works for the
pure modules too.
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("iqv_vessel_sim", "iqv_trajectory", "iqv_controller", "iqv_metrics")

# Markers (full, expected_skip) and "a skip in CI is a failure unless expected": tests/suite_rules.py.
pytest_plugins = ("suite_rules", "pytester")

for _pkg in reversed(PACKAGES):
    _src = str(ROOT / "src" / _pkg)
    if _src not in sys.path:
        sys.path.insert(0, _src)

# This run's DDS domain, claimed for the whole run before any test reads ROS_DOMAIN_ID (a concurrent
# run on this host holding it makes this one move to a free id); iqv_metrics.nodeset.domains.
from iqv_metrics.nodeset import domains  # noqa: E402

domains.run_domain()


def pytest_report_header(config: object) -> str:
    note = domains.moved()
    text = f"ROS_DOMAIN_ID {domains.run_domain()}, claimed in {domains.LOCK_DIR}"
    return text + (f" ({note})" if note else "")
