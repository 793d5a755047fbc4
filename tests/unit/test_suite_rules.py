"""The suite's own rules (tests/suite_rules.py), run on a small suite with pytester."""

from __future__ import annotations

import pytest

#: The inner runs see only this suite's rules: launch_testing's pytest plugins (installed with the ROS
#: tools) import every test module while collecting a directory, which reports a module-level skip as
#: the directory's collection error instead of the module's.
ISOLATED = ("-p", "no:launch_testing", "-p", "no:launch_pytest", "-p", "no:launch_ros")

SUITE = """
import pytest

def test_runs():
    pass

def test_skips_unexpectedly():
    pytest.skip("the workspace is not built")

@pytest.mark.expected_skip("needs a GPU; none on CI machines")
def test_skips_as_expected():
    pytest.skip("no GPU")

def test_skip_reason_says_expected():
    pytest.skip("expected skip: only on Windows")

@pytest.mark.expected_skip
def test_expected_skip_without_reason():
    pytest.skip("no reason given to the marker")

@pytest.mark.xfail(reason="a known bug", strict=True)
def test_known_bug():
    assert False

@pytest.mark.full
def test_long():
    pass
"""


@pytest.fixture
def suite(pytester: pytest.Pytester) -> pytest.Pytester:
    pytester.makeconftest('pytest_plugins = ("suite_rules",)\n')
    pytester.makepyfile(test_suite=SUITE)
    return pytester


@pytest.mark.parametrize("ci", ["true", "1"])
def test_in_ci_an_unexpected_skip_fails(suite: pytest.Pytester, monkeypatch: pytest.MonkeyPatch, ci: str) -> None:
    monkeypatch.setenv("CI", ci)
    result = suite.runpytest("-m", "not full", "-rA", *ISOLATED)
    result.assert_outcomes(passed=1, failed=2, skipped=2, xfailed=1, deselected=1)
    result.stdout.fnmatch_lines(
        [
            "*FAILED*test_skips_unexpectedly*",
            "*FAILED*test_expected_skip_without_reason*",
        ]
    )
    assert "skipped in CI: the workspace is not built" in result.stdout.str()
    assert "expected_skip needs a reason" in result.stdout.str()


@pytest.mark.parametrize("ci", [None, "", "false", "0"])
def test_outside_ci_a_skip_is_a_skip(suite: pytest.Pytester, monkeypatch: pytest.MonkeyPatch, ci: str | None) -> None:
    if ci is None:
        monkeypatch.delenv("CI", raising=False)
    else:
        monkeypatch.setenv("CI", ci)
    suite.runpytest("-m", "not full", *ISOLATED).assert_outcomes(passed=1, skipped=4, xfailed=1, deselected=1)


def test_in_ci_a_module_skipped_at_import_fails(pytester: pytest.Pytester, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("CI", "true")
    pytester.makeconftest('pytest_plugins = ("suite_rules",)\n')
    pytester.makepyfile(
        test_a='import pytest\npytest.importorskip("no_such_module_here")\n\ndef test_x():\n    pass\n',
        test_b='import pytest\npytest.skip("expected skip: a platform module", allow_module_level=True)\n',
    )
    result = pytester.runpytest(*ISOLATED)
    result.assert_outcomes(errors=1, skipped=1)
    assert "module skipped in CI" in result.stdout.str()


def test_the_full_marker_selects_the_long_tier(suite: pytest.Pytester, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("CI", raising=False)
    suite.runpytest("-m", "full", *ISOLATED).assert_outcomes(passed=1, deselected=6)


LEAKS = """
import subprocess, sys

def test_leaves_a_node_running():
    subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)", "--ros-args", "-r", "__node:=leaked"])
"""

STOPS = """
import subprocess, sys

def test_stops_its_node():
    p = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)", "--ros-args", "-r", "__node:=stopped"])
    p.kill()
    p.wait()

def test_starts_nothing():
    pass
"""


def test_a_module_that_leaves_a_node_running_fails_and_the_node_is_killed(
    pytester: pytest.Pytester, monkeypatch: pytest.MonkeyPatch
) -> None:
    import suite_rules

    monkeypatch.setattr(suite_rules, "LEFTOVER_GRACE_S", 0.5)
    pytester.makeconftest('pytest_plugins = ("suite_rules",)\n')
    pytester.makepyfile(test_leaks=LEAKS, test_stops=STOPS)
    result = pytester.runpytest("-p", "no:cacheprovider", *ISOLATED)
    result.assert_outcomes(passed=3, errors=1)
    result.stdout.fnmatch_lines(["*test_leaks left node processes running: pid *__node:=leaked*"])
    assert "__node:=stopped" not in result.stdout.str()
    assert not any("__node:=leaked" in argv for argv in suite_rules.node_children().values())  # killed
