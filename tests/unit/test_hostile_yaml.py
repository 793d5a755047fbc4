"""Hostile YAML: every file of tests/data/hostile_yaml/<kind>/ is refused, fast and small.

The corpus (written by tools/hostile_yaml.py, committed) holds, for each kind
of file the project reads (scenario, vessel, campaign, tuning, gains, params),
the same attacks on the YAML layer (recursive aliases and merge keys, alias
bombs, deep nesting, oversize, binary and mis-encoded files, unsafe tags,
numbers that cost quadratic time, broken syntax) and refusals of the kind's own
fields (a billion campaign runs or tuning trials, a truncated normal with no
mass on its interval). expected.json names the fragment each message must hold.

Every file goes through its kind's loader in this process, under a CPU-time
alarm (a recursive alias used to loop forever, its memory growing); a handful
go through the real command-line entry points in separate processes, whose
exit status, CPU time, traced memory peak and peak RSS are measured.
"""

from __future__ import annotations

import importlib.util
import json
import math
import os
import resource
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from iqv_metrics.campaigns.spec import Distribution, distribution_from_config, load_campaign
from iqv_metrics.scenario import load_scenario
from iqv_metrics.tuning.spec import load_tuning
from iqv_vessel_sim.model import load_vessel
from iqv_vessel_sim.validation import MAX_YAML_NODES, parse_yaml

ROOT = Path(__file__).resolve().parents[2]
CORPUS = ROOT / "tests" / "data" / "hostile_yaml"
EXPECTED: dict[str, dict[str, str]] = json.loads((CORPUS / "expected.json").read_text())
KINDS = ("scenario", "vessel", "campaign", "tuning", "gains", "params")
PACKAGES = ("iqv_vessel_sim", "iqv_trajectory", "iqv_controller", "iqv_metrics")
CPU_LIMIT_S = 1.0  # per file: loading takes milliseconds; the old loader never finished
MEMORY_LIMIT_B = 100 * 1024 * 1024


def _read_params_file(path: Path) -> Any:
    from iqv_vessel_sim.ros.node_support import read_params_file  # imports rclpy

    return read_params_file(path)


LOADERS: dict[str, Callable[[Path], Any]] = {
    "scenario": load_scenario,
    "vessel": load_vessel,
    "campaign": load_campaign,
    "tuning": load_tuning,
    # a gains file enters through the scenario that names it
    "gains": lambda p: load_scenario("sirene_linear_const.yaml", [f"controller.gains={p}"]),
    "params": _read_params_file,
}


class CpuAlarm(Exception):
    pass


@contextmanager
def cpu_alarm(seconds: float) -> Iterator[None]:
    """Raise CpuAlarm once this process has used ``seconds`` of CPU (SIGPROF: load on the machine cannot fire it)."""

    def fire(signum: int, frame: Any) -> None:
        raise CpuAlarm(f"more than {seconds} s of CPU")

    old = signal.signal(signal.SIGPROF, fire)
    signal.setitimer(signal.ITIMER_PROF, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_PROF, 0)
        signal.signal(signal.SIGPROF, old)


def _generator() -> Any:
    spec = importlib.util.spec_from_file_location("hostile_yaml", ROOT / "tools" / "hostile_yaml.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_corpus_is_committed_as_the_generator_writes_it() -> None:
    assert _generator().differences(CORPUS) == []
    for kind in KINDS:
        assert len(EXPECTED[kind]) >= 40, kind
        assert {p.stem for p in (CORPUS / kind).glob("*.yaml")} == set(EXPECTED[kind])


@pytest.mark.parametrize("kind", KINDS)
def test_every_hostile_file_is_refused_in_milliseconds_naming_the_problem(kind: str) -> None:
    """Each file under a 1 s CPU alarm; memory: this process's peak RSS grows by less than 100 MiB over
    the kind's corpus (tracemalloc, which measures each file's peak exactly, would make the run 8x slower;
    the command-line test below uses it)."""
    load = LOADERS[kind]
    failures, slowest = [], (0.0, "")
    rss_before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    for case, fragment in sorted(EXPECTED[kind].items()):
        path = CORPUS / kind / f"{case}.yaml"
        t0 = time.process_time()
        try:
            with cpu_alarm(CPU_LIMIT_S):
                load(path)
            failures.append(f"{case}: accepted")
            continue
        except ValueError as exc:
            text = str(exc)
        except (CpuAlarm, Exception) as exc:  # a hang, or a crash instead of a message
            failures.append(f"{case}: {type(exc).__name__}: {str(exc)[:200]}")
            continue
        slowest = max(slowest, (time.process_time() - t0, case))
        if fragment not in text:
            failures.append(f"{case}: message {text[:300]!r} lacks {fragment!r}")
        if len(text) > 600 or "\n" in text:
            failures.append(f"{case}: not a one-line message: {text[:300]!r}")
    growth = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 - rss_before
    print(f"{kind}: slowest {slowest[1]} {slowest[0] * 1e3:.0f} ms CPU, peak RSS +{growth / 2**20:.1f} MiB")
    assert growth < MEMORY_LIMIT_B, growth
    assert not failures, "\n".join(failures)


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src" / p) for p in PACKAGES] + [env.get("PYTHONPATH", "")])
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    return env


#: (kind, case, module run as ``python -m``, its arguments for the file, exit status of a refusal): the
#: tracker's cases through the executables they hang or kill (a recursive alias in iqv-offline,
#: iqv-campaign and iqv-tune, a self-merge, a billion runs or trials) and a node's params file.
CLI_CASES: tuple[tuple[str, str, str, Callable[[str], list[str]], int], ...] = (
    ("scenario", "recursive_alias_list", "iqv_metrics.offline.cli", lambda f: [f], 2),
    ("scenario", "self_merge", "iqv_metrics.offline.cli", lambda f: [f], 2),
    ("campaign", "recursive_alias_list", "iqv_metrics.campaigns.cli", lambda f: ["run", f, "--workers", "0"], 2),
    ("campaign", "runs_one_billion", "iqv_metrics.campaigns.cli", lambda f: ["run", f, "--workers", "0"], 2),
    ("tuning", "recursive_alias_list", "iqv_metrics.tuning.cli", lambda f: [f, "--workers", "0"], 2),
    ("tuning", "trials_one_billion", "iqv_metrics.tuning.cli", lambda f: [f, "--workers", "0"], 2),
    # a node that cannot start exits 1 (node_support.run_node); the file is read before rclpy.init
    ("params", "self_merge", "iqv_controller.controller_node", lambda f: ["--ros-args", "--params-file", f], 1),
)
CLI_IDS = [f"{kind}-{case}" for kind, case, *_ in CLI_CASES]
CLI_CPU_LIMIT_S = 5.0  # the whole process: interpreter start-up and imports (~1 s) included
CLI_RSS_LIMIT_MIB = 100.0


# Runs a module as ``python -m`` would and, on the way out, reports the process's peak RSS (VmHWM: the
# memory of this executable only; ru_maxrss of a child also counts the parent it was forked from).
LAUNCH = """
import atexit, resource, runpy, sys
# a runaway (the old loader on a recursive alias) stops at 1 GiB of address space or 20 s of CPU
resource.setrlimit(resource.RLIMIT_AS, (1 << 30, 1 << 30))
resource.setrlimit(resource.RLIMIT_CPU, (20, 20))
def peak():
    with open("/proc/self/status") as f:
        kib = next(line.split()[1] for line in f if line.startswith("VmHWM:"))
    sys.stderr.write(f"\\nPEAK_RSS_KIB {kib}\\n")
atexit.register(peak)
sys.argv.pop(0)
runpy.run_module(sys.argv[0], run_name="__main__", alter_sys=True)
"""


def _run_measured(cmd: list[str], cwd: Path, timeout: float) -> tuple[int, str, float, float]:
    """(exit status, output, CPU s, peak RSS MiB) of ``python -m cmd...``; killed after ``timeout`` s of wall time."""
    with subprocess.Popen(
        [sys.executable, "-c", LAUNCH, *cmd],
        cwd=cwd,
        env=_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        stdin=subprocess.DEVNULL,
    ) as p:
        timer = threading.Timer(timeout, p.kill)
        timer.start()
        try:
            assert p.stdout is not None
            output = p.stdout.read().decode("utf-8", "replace")
            _, status, usage = os.wait4(p.pid, 0)
        finally:
            timer.cancel()
        p.returncode = os.waitstatus_to_exitcode(status)
    peak = [line.split()[1] for line in output.splitlines() if line.startswith("PEAK_RSS_KIB ")]
    output = "\n".join(line for line in output.splitlines() if not line.startswith("PEAK_RSS_KIB "))
    return p.returncode, output, usage.ru_utime + usage.ru_stime, int(peak[0]) / 1024 if peak else math.inf


@pytest.fixture(scope="module")
def cli_outcomes(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[int, str, float, float]]:
    """CLI id -> (exit status, output, CPU s, peak RSS MiB): each case in its own process, four at a time."""
    work = tmp_path_factory.mktemp("cli")

    def one(case: tuple[str, str, str, Callable[[str], list[str]], int]) -> tuple[int, str, float, float]:
        kind, name, module, argv, _ = case
        cmd = [module, *argv(str(CORPUS / kind / f"{name}.yaml"))]
        return _run_measured(cmd, work, timeout=60.0)

    with ThreadPoolExecutor(max_workers=4) as pool:
        return dict(zip(CLI_IDS, pool.map(one, CLI_CASES), strict=True))


@pytest.mark.parametrize("case", CLI_CASES, ids=CLI_IDS)
def test_the_command_line_refuses_hostile_files_small_and_fast(cli_outcomes, case) -> None:
    kind, name, _, _, expected_status = case
    status, text, cpu, rss = cli_outcomes[f"{kind}-{name}"]
    print(f"{kind}/{name}: exit {status}, {cpu:.2f} s CPU, peak RSS {rss:.0f} MiB")
    assert "Traceback" not in text, text[-2000:]
    assert status == expected_status, (status, text[-2000:])
    assert EXPECTED[kind][name] in text, text[-2000:]
    assert cpu < CLI_CPU_LIMIT_S, cpu
    assert rss < CLI_RSS_LIMIT_MIB, rss


# --- the loader's limits, accepted up to the line ---------------------------------------------------------


def test_aliases_and_merge_keys_within_the_limits_still_work() -> None:
    text = "base: &b {k_x: 1.0, k_psi: 2.0}\nnew: {<<: *b, k_psi: 3.0}\nlist: &l [1, 2]\nboth: [*l, *l]\n"
    assert parse_yaml(text, "t") == {
        "base": {"k_x": 1.0, "k_psi": 2.0},
        "new": {"k_x": 1.0, "k_psi": 3.0},
        "list": [1, 2],
        "both": [[1, 2], [1, 2]],
    }
    # MAX_YAML_NODES values (the top mapping, its key and the list count too) is the last accepted size
    with cpu_alarm(CPU_LIMIT_S):
        assert len(parse_yaml("a: [" + ", ".join(["1"] * (MAX_YAML_NODES - 3)) + "]", "t")["a"]) == MAX_YAML_NODES - 3
    with pytest.raises(ValueError, match="more than 10000 values"):
        parse_yaml("a: [" + ", ".join(["1"] * (MAX_YAML_NODES - 2)) + "]", "t")
    # an alias to a sibling (not an ancestor) is not recursive
    assert parse_yaml("a: [&x [1], {y: *x}]", "t") == {"a": [[1], {"y": [1]}]}


def test_recursive_alias_and_self_merge_are_refused_at_the_alias() -> None:
    with cpu_alarm(CPU_LIMIT_S):  # the old loader walked the cycle forever, its memory growing
        with pytest.raises(ValueError, match=r"t: not valid YAML: alias \*n inside .* &n .*\(line 1, column 11\)"):
            parse_yaml("name: &n [*n]", "t")
        with pytest.raises(ValueError, match=r"alias \*a inside .* &a .*\(line 1, column 12\)"):
            parse_yaml("a: &a {<<: *a}", "t")


# --- campaign and tuning counts, truncated normals ---------------------------------------------------------


def test_truncated_normal_far_above_its_mean_draws_its_whole_interval() -> None:
    """[50, 60] about mean 0, std 5 (10 std out): against scipy's truncnorm (it gave 50.0 for every draw)."""
    from scipy import stats

    d = distribution_from_config({"dist": "truncnormal", "mean": 0, "std": 5, "low": 50, "high": 60}, "r")
    rng = np.random.default_rng(7)
    x = np.array([d.draw(rng) for _ in range(4000)])
    ref = stats.truncnorm(10.0, 12.0, loc=0.0, scale=5.0)
    assert x.min() >= 50.0 and x.max() <= 60.0 and len(np.unique(x)) == len(x)
    assert stats.kstest(x, ref.cdf).pvalue > 1e-3
    assert abs(x.mean() - ref.mean()) < 4 * ref.std() / np.sqrt(len(x))
    # the mirror image below the mean draws the mirrored values
    below = Distribution("truncnormal", low=-60.0, high=-50.0, mean=0.0, std=5.0)
    rng2 = np.random.default_rng(7)
    assert np.allclose([-below.draw(rng2) for _ in range(100)], x[:100], rtol=1e-12)


def test_truncated_normal_without_mass_on_its_interval_is_refused_with_the_reason() -> None:
    with pytest.raises(
        ValueError, match=r"^r: a normal of mean 0 and std 1 puts probability 0 on \[50, 60\] \(50.0 std"
    ):
        distribution_from_config({"dist": "truncnormal", "mean": 0, "std": 1, "low": 50, "high": 60}, "r")
    # 37 std below the mean still holds about 1e-300: accepted, and its draws span the interval
    d = distribution_from_config({"dist": "truncnormal", "mean": 0, "std": 1, "low": -37.4, "high": -37.0}, "r")
    x = [d.draw(np.random.default_rng(s)) for s in range(50)]
    assert -37.4 <= min(x) < max(x) <= -37.0


def test_tune_refuses_a_billion_trials_on_the_command_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from iqv_metrics.tuning import cli as tuning_cli

    argv = ["sirene_iqv.yaml", "--trials", "1000000000", "--workers", "0", "--out", str(tmp_path / "o")]
    with cpu_alarm(5.0):  # it used to start the study and run until killed
        assert tuning_cli.main(argv) == 2
    assert "--trials: expected an integer in [1, 10000], got 1000000000" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
