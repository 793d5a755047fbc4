"""Concurrent runs never share a DDS domain: test runs (processes) started with the same, different or
no ROS_DOMAIN_ID, and `iqv-experiment --domain-id auto`, each hold a distinct valid id while they
live, and free it when they end."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parents[1]
SRC = TESTS.parent / "src" / "iqv_metrics"

# A "run": takes its tests' domain through the node harness, as the tests do, reports it and the
# environment its nodes get, and holds it until told to stop (stdin closed).
RUN = """
import json, os, sys
sys.path[:0] = [sys.argv[2], sys.argv[1], sys.argv[1] + "/nodes"]
from iqv_metrics.nodeset import domains
from node_harness import fresh_domain, node_env
d = fresh_domain()
print(json.dumps({"domain": d, "again": fresh_domain(), "env": node_env(d)["ROS_DOMAIN_ID"],
                  "exported": os.environ["ROS_DOMAIN_ID"], "moved": domains.moved()}), flush=True)
sys.stdin.read()
"""


def start_run(domain: str | None, lock_dir: Path) -> subprocess.Popen[str]:
    env = dict(os.environ, IQV_DOMAIN_LOCK_DIR=str(lock_dir))
    env.pop("ROS_DOMAIN_ID", None)
    if domain is not None:
        env["ROS_DOMAIN_ID"] = domain
    return subprocess.Popen(
        [sys.executable, "-c", RUN, str(TESTS), str(SRC)],
        env=env,
        text=True,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
    )


def report(proc: subprocess.Popen[str]) -> dict:
    assert proc.stdout is not None
    line = proc.stdout.readline()
    assert line, "the run process failed"
    return json.loads(line)


def finish(runs: list[subprocess.Popen[str]]) -> None:
    for p in runs:
        assert p.stdin is not None
        p.stdin.close()
        p.wait(30)


@pytest.mark.full  # ~3 s
def test_concurrent_runs_hold_distinct_domains(tmp_path):
    runs: list[subprocess.Popen[str]] = []
    got = []
    try:
        for domain in ("150", "151", "150", None, "150", "999"):  # one after the other, all alive at the end
            runs.append(start_run(domain, tmp_path))
            got.append(report(runs[-1]))
    finally:
        finish(runs)
    domains = [g["domain"] for g in got]
    assert domains[:2] == [150, 151] and not got[0]["moved"]
    assert len(set(domains)) == len(domains), domains  # the second and third 150, no id and 999 moved
    assert all(1 <= d <= 232 for d in domains)
    assert "150 held by another run" in got[2]["moved"] and "999 not a valid id" in got[5]["moved"]
    for g in got:  # one domain for the whole run, exported to the nodes' environment
        assert g["again"] == g["domain"] and int(g["env"]) == int(g["exported"]) == g["domain"]
    # a run moved off 150 scans from 1 + 37 x 150 mod 232 = 215: the first free id from there
    assert got[2]["domain"] == 215
    assert got[4]["domain"] == next(d for d in range(216, 233) if d != got[3]["domain"])  # (3: pid-derived)


def test_a_domain_is_free_again_when_its_run_ends(tmp_path):
    first = start_run("150", tmp_path)
    a = report(first)
    finish([first])
    second = start_run("150", tmp_path)
    try:
        b = report(second)
    finally:
        finish([second])
    assert a["domain"] == b["domain"] == 150 and not b["moved"]  # the lock died with the first process


# An experiment's `--domain-id auto`: free_domain(pid) in a process that holds it while it lives.
AUTO = """
import sys
sys.path.insert(0, sys.argv[1])
from iqv_metrics.nodeset import domains
print(domains.free_domain(int(sys.argv[2])), flush=True)
sys.stdin.read()
"""


def test_auto_domains_skip_the_ids_that_live_runs_hold(tmp_path):
    env = dict(os.environ, IQV_DOMAIN_LOCK_DIR=str(tmp_path))
    env.pop("ROS_DOMAIN_ID", None)
    test_run = start_run("150", tmp_path)  # a test run on 150
    experiments: list[subprocess.Popen[str]] = []
    try:
        assert report(test_run)["domain"] == 150
        # seed 4: the scan starts at 1 + (4 x 37) mod 232 = 149, so the first free ids are 149, 151, 152
        for _ in range(3):
            p = subprocess.Popen(
                [sys.executable, "-c", AUTO, str(SRC), "4"],
                env=env,
                text=True,
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
            )
            experiments.append(p)
        got = []
        for p in experiments:
            assert p.stdout is not None
            got.append(int(p.stdout.readline()))
    finally:
        finish([test_run, *experiments])
    assert sorted(got) == [149, 151, 152], got
