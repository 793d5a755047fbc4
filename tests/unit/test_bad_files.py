"""Hostile and broken scenario and vessel files through the real command-line tools.

Every file of the corpus below must give exit status 2, a one-line message
naming the field or the file, and no Python traceback, from iqv-offline,
iqv-metrics (--scenario / --vessel) and iqv-experiment. The tools run as
separate processes (``python -m``) on the files of this checkout.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from iqv_metrics.scenario import MAX_STEPS, load_scenario
from iqv_vessel_sim.validation import MAX_YAML_DEPTH, load_yaml_mapping, parse_yaml

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("iqv_vessel_sim", "iqv_trajectory", "iqv_controller", "iqv_metrics")
BASE = (ROOT / "config" / "scenarios" / "sirene_linear_const.yaml").read_text()
VESSEL = (ROOT / "config" / "vessels" / "sirene.yaml").read_text()


def _replace(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


def _nested(depth: int, kind: str) -> str:
    return ("[" * depth + "1" + "]" * depth) if kind == "list" else ("{a: " * depth + "1" + "}" * depth)


# name -> (writer of the file into a directory, what the message must name)
Maker = Callable[[Path], Path]


def _scenario(text: str) -> Maker:
    def make(d: Path) -> Path:
        (d / "sirene.yaml").write_text(VESSEL)
        p = d / "scenario.yaml"
        p.write_text(text)
        return p

    return make


def _scenario_bytes(data: bytes) -> Maker:
    def make(d: Path) -> Path:
        p = d / "scenario.yaml"
        p.write_bytes(data)
        return p

    return make


def _with_vessel(vessel: bytes) -> Maker:
    def make(d: Path) -> Path:
        (d / "bad_vessel.yaml").write_bytes(vessel)
        p = d / "scenario.yaml"
        p.write_text(_replace(BASE, "file: sirene.yaml", "file: bad_vessel.yaml"))
        return p

    return make


def _directory(d: Path) -> Path:
    p = d / "scenario.yaml"
    p.mkdir()
    return p


SCENARIOS: dict[str, tuple[Maker, str]] = {
    "dt_huge_integer": (_scenario(_replace(BASE, "dt: 0.03", "dt: " + "9" * 400)), ".dt:"),
    "dt_longer_than_int_parser": (_scenario(_replace(BASE, "dt: 0.03", "dt: " + "9" * 5000)), "scenario.yaml"),
    "dt_subnormal": (_scenario(_replace(BASE, "dt: 0.03", "dt: 5e-324")), ".dt:"),
    "dt_nanosecond": (_scenario(_replace(BASE, "dt: 0.03", "dt: 1e-9")), ".dt:"),
    "steps_over_limit": (_scenario(_replace(BASE, "duration: 200.0", "duration: 1.0e6")), ".dt:"),
    "radius_huge_integer": (_scenario(_replace(BASE, "f_u: 12.0", "f_u: " + "9" * 330)), ".disturbance.f_u"),
    "nested_lists": (
        _scenario(_replace(BASE, "start: [0.0, 0.0]", "start: " + _nested(5000, "list"))),
        "nested deeper",
    ),
    "nested_maps": (_scenario(_replace(BASE, "start: [0.0, 0.0]", "start: " + _nested(5000, "map"))), "nested deeper"),
    "vessel_file_int": (_scenario(_replace(BASE, "file: sirene.yaml", "file: 42")), ".vessel.file"),
    "vessel_file_list": (_scenario(_replace(BASE, "file: sirene.yaml", "file: [a.yaml, b.yaml]")), ".vessel.file"),
    "vessel_file_null": (_scenario(_replace(BASE, "file: sirene.yaml", "file: null")), ".vessel.file"),
    "vessel_string_int": (_scenario(_replace(BASE, "vessel:\n  file: sirene.yaml", "vessel: 7")), ".vessel"),
    "vessel_file_is_directory": (_scenario(_replace(BASE, "file: sirene.yaml", "file: .")), "is a directory"),
    "duplicate_key": (_scenario(_replace(BASE, "dt: 0.03", "dt: 0.03\ndt: 0.3")), "duplicate key 'dt'"),
    "duplicate_nested_key": (_scenario(_replace(BASE, "f_v: -1.5", "f_v: -1.5\n  f_v: 3.0")), "duplicate key 'f_v'"),
    "billion_laughs": (
        _scenario(BASE + "".join(f"l{i}: &l{i} [{', '.join([f'*l{i - 1}'] * 10) if i else '1'}]\n" for i in range(9))),
        "aliases",
    ),
    "binary": (_scenario_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR" + bytes(range(256))), "scenario.yaml"),
    "latin1": (_scenario_bytes(("# Düsenantrieb, Schiffsmodell\n" + BASE).encode("latin-1")), "scenario.yaml"),
    "directory": (_directory, "is a directory"),
    "vessel_binary": (_with_vessel(b"\x00\x01\x02\xff" * 64), "bad_vessel.yaml"),
    "vessel_latin1": (_with_vessel(("# Schiff für Versuche\n" + VESSEL).encode("latin-1")), "bad_vessel.yaml"),
    "vessel_duplicate_key": (_with_vessel(_replace(VESSEL, "\nm11:", "\nm22: 1.0\nm11:").encode()), "duplicate key"),
    "vessel_huge_integer": (_with_vessel(re.sub(r"\nm11: *[0-9.]+", "\nm11: " + "9" * 400, VESSEL).encode()), ".m11"),
}

VESSEL_FILES = {k: v for k, v in SCENARIOS.items() if k.startswith("vessel_") and "file" not in k and "string" not in k}


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src" / p) for p in PACKAGES] + [env.get("PYTHONPATH", "")])
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    return env


#: CLI -> (module whose main() is the entry point, arguments before/after the file)
CLIS: dict[str, tuple[str, list[str], list[str]]] = {
    "iqv-offline": ("iqv_metrics.offline.cli", [], []),
    "iqv-metrics --scenario": ("iqv_metrics.evaluation.evaluate_cli", ["never_read.mcap", "--scenario"], []),
    "iqv-metrics --vessel": ("iqv_metrics.evaluation.evaluate_cli", ["never_read.mcap", "--vessel"], []),
    "iqv-experiment": ("iqv_metrics.nodeset.cli", [], ["--no-record", "--out", "out"]),
}
#: Cases also run as one process per file (the entry point exactly as a user starts it).
SEPARATE = ("dt_huge_integer", "nested_maps", "vessel_file_null")

# One process per CLI runs main() on every file of the corpus, as the executable
# would, and reports each exit status and output; an exception escaping main()
# is reported with its traceback (what a user would see).
DRIVER = """
import contextlib, importlib, io, json, sys, traceback
module, cases = sys.argv[1], json.loads(sys.argv[2])
main = importlib.import_module(module).main
out = {}
for key, argv in cases.items():
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(buf):
        try:
            rc = main(argv)
        except SystemExit as exc:
            rc = exc.code
        except BaseException:
            traceback.print_exc()
            rc = 1
    out[key] = [rc, buf.getvalue()]
print(json.dumps(out))
"""


def _cases() -> list[tuple[str, str]]:
    return [(case, cli) for case in SCENARIOS for cli in CLIS if cli != "iqv-metrics --vessel" or case in VESSEL_FILES]


def _argv(cli: str, case: str, d: Path) -> list[str]:
    _, before, after = CLIS[cli]
    target = d / ("bad_vessel.yaml" if cli.endswith("--vessel") else "scenario.yaml")
    return [*before, str(target), *after]


@pytest.fixture(scope="module")
def outcomes(tmp_path_factory: pytest.TempPathFactory) -> dict[tuple[str, str], tuple[int, str]]:
    """(case, cli) -> (exit status, output) for every CLI on every corpus file."""
    dirs = {}
    for case, (make, _) in SCENARIOS.items():
        dirs[case] = tmp_path_factory.mktemp(case)
        make(dirs[case])
    env = _env()
    work = tmp_path_factory.mktemp("cwd")
    jobs: list[tuple[list[str], list[tuple[str, str]] | tuple[str, str]]] = []
    for cli, (module, _, _) in CLIS.items():
        keys = [(case, c) for case, c in _cases() if c == cli]
        argvs = {f"{case}|{c}": _argv(c, case, dirs[case]) for case, c in keys}
        jobs.append(([sys.executable, "-c", DRIVER, module, json.dumps(argvs)], keys))
        for case, c in keys:
            if case in SEPARATE:
                jobs.append(([sys.executable, "-m", module, *_argv(c, case, dirs[case])], (case, c)))

    def one(job: tuple[list[str], list[tuple[str, str]] | tuple[str, str]]) -> dict[tuple[str, str], tuple[int, str]]:
        cmd, keys = job
        p = subprocess.run(
            cmd, cwd=work, env=env, capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL
        )
        if isinstance(keys, tuple):
            return {(keys[0], keys[1] + " (own process)"): (p.returncode, p.stderr + p.stdout)}
        assert p.returncode == 0, p.stderr[-3000:]
        res = json.loads(p.stdout.strip().splitlines()[-1])
        return {(k.split("|")[0], k.split("|")[1]): (v[0], v[1]) for k, v in res.items()}

    out: dict[tuple[str, str], tuple[int, str]] = {}
    with ThreadPoolExecutor(max_workers=4) as pool:
        for part in pool.map(one, jobs):
            out.update(part)
    return out


CASES = _cases() + [(case, cli + " (own process)") for case, cli in _cases() if case in SEPARATE]


@pytest.mark.parametrize(("case", "cli"), CASES, ids=[f"{c}-{cli}".replace(" ", "") for c, cli in CASES])
def test_bad_file_exits_2_naming_the_field(outcomes, case: str, cli: str) -> None:
    status, text = outcomes[(case, cli)]
    assert "Traceback" not in text, text[-2000:]
    assert status == 2, (status, text[-2000:])
    assert SCENARIOS[case][1] in text, text[-2000:]
    assert len(text) < 2000  # one message, not a dump of the input


def test_exponent_without_dot_is_a_number(tmp_path: Path) -> None:
    assert parse_yaml("a: 1e-5\nb: -2E3\nc: 1.5e2\nd: 1e\ne: '1e-5'\nf: .5e1\ng: 1.0e+6\nh: 1_0e1", "t") == {
        "a": 1e-5,
        "b": -2000.0,
        "c": 150.0,
        "d": "1e",
        "e": "1e-5",
        "f": 5.0,
        "g": 1e6,
        "h": 100.0,
    }
    (tmp_path / "sirene.yaml").write_text(VESSEL)
    (tmp_path / "s.yaml").write_text(_replace(BASE, "dt: 0.03", "dt: 3e-2"))
    assert load_scenario(tmp_path / "s.yaml").dt == 0.03


def test_limits_accept_what_they_promise(tmp_path: Path) -> None:
    depth = MAX_YAML_DEPTH - 1  # and the top-level mapping
    (tmp_path / "deep.yaml").write_text("a: " + _nested(depth, "list"))
    data = load_yaml_mapping(tmp_path / "deep.yaml")
    node = data["a"]
    for _ in range(depth):
        node = node[0]
    assert node == 1
    (tmp_path / "sirene.yaml").write_text(VESSEL)
    (tmp_path / "s.yaml").write_text(
        _replace(_replace(BASE, "dt: 0.03", "dt: 0.001"), "duration: 200.0", f"duration: {MAX_STEPS * 0.001}")
    )
    assert load_scenario(tmp_path / "s.yaml").steps == MAX_STEPS


def test_offline_refuses_a_run_that_does_not_fit_in_memory(tmp_path: Path) -> None:
    from iqv_metrics.offline.cli import check_memory, run_memory_bytes

    sc = load_scenario(ROOT / "config" / "scenarios" / "sirene_linear_const.yaml")
    need = run_memory_bytes(sc)
    check_memory(sc, available=4 * need)
    with pytest.raises(ValueError, match=r"^dt: .* MiB"):
        check_memory(sc, available=need)
