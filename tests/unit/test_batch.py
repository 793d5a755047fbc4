"""The campaigns' batch kernel equals the single-run engine, run by run, on every column.

Random scenarios over both controllers, both couplings and every option, plant
saturation with and without anti-windup, currents, both disturbance kinds, the four
analytic paths and diverging runs; the reference is ``engine.run`` with
``compute_metrics`` and ``limit_report`` (independent of the kernel's running sums).
Scenarios the kernel does not cover (other integrators, waypoints, plant_thrusters)
go through the engine in ``campaign_run.run_chunk``, checked here too.
"""

from __future__ import annotations

import os
import random
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from iqv_metrics.offline import batch
from iqv_metrics.offline.engine import run
from iqv_metrics.offline.layout import LIMIT_COLUMNS, OUTPUT_COLUMNS
from iqv_metrics.scenario import Scenario, load_scenario

pytestmark = pytest.mark.skipif(batch.disabled_reason() is not None, reason=f"batch kernel: {batch.disabled_reason()}")

RELATIVE = 1e-9  # the requirement; the kernel sums in numpy's order, so the rows are in fact equal

BASES = (
    "kambara_cycloid_var.yaml",
    "kambara_linear_const.yaml",
    "sirene_cycloid_var.yaml",
    "cl_kambara_cycloid_current.yaml",
    "cl_sirene_linear_strong_current.yaml",
)
PATHS = (
    "trajectory={type: cycloid}",
    "trajectory={type: linear, velocity: [0.4, 0.2]}",
    "trajectory={type: circle, radius: 12.0, omega: 0.04, center: [0.0, 0.0]}",
    "trajectory={type: figure_eight, amplitude_x: 12.0, amplitude_y: 8.0, omega: 0.03}",
)


def random_sets(rng: random.Random, base: str) -> list[str]:
    """--set overrides for one random run of a base scenario (either coupling, short)."""
    cl = base.startswith("cl_")
    sets = [
        f"coupling={rng.choice(['sampled', 'continuous'])}",
        f"duration={rng.choice([15.0, 30.0, 45.0])}",
        f"dt={rng.choice([0.03, 0.05, 0.1])}",
        rng.choice(PATHS),
        f"controller.W={rng.choice([0.0, 0.1, 0.2, 0.4])}",
        f"start_pose=[{rng.uniform(-6, 2):.3f}, {rng.uniform(6, 14):.3f}, {rng.uniform(-3.1, 3.1):.3f}]",
        f"plant_saturation={rng.random() < 0.5}",
        f"controller.anti_windup={rng.random() < 0.5}",
        f"controller.measured_velocity={rng.choice(['ground', 'water'])}",
    ]
    if rng.random() < 0.6:
        sets.append(f"current={{V_x: {rng.uniform(-0.3, 0.3):.3f}, V_y: {rng.uniform(-0.3, 0.3):.3f}}}")
    else:
        sets.append("current={V_x: 0.0, V_y: 0.0}")
    kind = rng.choice(["none", "constant", "keep"])
    if kind == "none":
        sets.append("disturbance={type: none}")
    elif kind == "constant":
        sets.append(
            f"disturbance={{type: constant, f_u: {rng.uniform(-5, 5):.2f}, f_v: {rng.uniform(-2, 2):.2f}, "
            f"f_r: {rng.uniform(-2, 2):.2f}}}"
        )
    elif "var" not in base:
        sets.append(
            "disturbance={type: sinusoids, f_u: {bias: 1.0, terms: [{amplitude: 2.0, omega: 0.3, "
            "phase: 0.4}]}, f_r: {terms: [{amplitude: 0.5, omega: 0.2, function: cos}]}}"
        )
    if not cl:
        sets += [
            f"controller.gains.gamma_mode={rng.choice(['constant', 'bounds', 'bounds_yaw'])}",
            f"controller.error_rotation={rng.choice(['heading', 'heading', 'heading_degrees'])}",
            f"controller.sampled_order={rng.choice(['update_then_act', 'act_then_update'])}",
            f"controller.integral_init={rng.choice(['zero_surface', 'zero'])}",
        ]
    return sets


def engine_row(scenario: Scenario) -> dict[str, float | None]:
    result = run(scenario)
    row: dict[str, float | None] = dict(result.metrics)
    for entry in result.limits:
        row[f"peak_{entry.signal}"] = entry.peak
        row[f"time_above_{entry.signal}"] = entry.time_above
    row["diverged_at"] = result.diverged_at
    return row


def assert_rows_equal(expected: dict[str, float | None], got: dict[str, float | None], what: str) -> None:
    for name in OUTPUT_COLUMNS:
        a, b = expected.get(name), got.get(name)
        assert (a is None) == (b is None), f"{what}: {name} engine {a} kernel {b}"
        if a is None or b is None:
            continue
        assert abs(a - b) <= RELATIVE * abs(a) or (a == 0.0 and abs(b) < 1e-300), (
            f"{what}: {name} engine {a!r} kernel {b!r} (relative {abs(a - b) / abs(a) if a else b})"
        )


def diverging_scenario(coupling: str = "sampled") -> Scenario:
    # a position gain far beyond what the 0.3 s step can hold: the discrete loop (sampled), or the
    # explicit integration of the stiff closed loop (continuous), blows up
    return load_scenario(
        "kambara_linear_const.yaml", [f"coupling={coupling}", "dt=0.3", "duration=60.0", "controller.gains.k_x=400.0"]
    )


@pytest.fixture(scope="module")
def random_scenarios() -> list[tuple[str, Scenario]]:
    rng = random.Random(20261216)
    out = []
    for i in range(56):
        base = BASES[i % len(BASES)]
        sets = random_sets(rng, base)
        out.append((f"run {i}: {base} {' '.join(sets)}", load_scenario(base, sets)))
    out.append(("diverging, continuous", diverging_scenario("continuous")))
    out.append(("diverging", diverging_scenario()))
    return out


def test_a_sample_of_the_random_runs_equals_the_engine(random_scenarios: list[tuple[str, Scenario]]) -> None:
    """The default tier: every 4th random run and the diverging ones (make test-full checks all 58)."""
    sample = random_scenarios[:-2:4] + random_scenarios[-2:]
    rows = batch.run_batch([sc for _, sc in sample], threads=2)
    for (what, sc), row in zip(sample, rows, strict=True):
        assert_rows_equal(engine_row(sc), row, what)
    assert {sc.controller_type for _, sc in sample} == {"iqv", "cl"}
    assert {sc.coupling for _, sc in sample} == {"sampled", "continuous"}
    assert rows[-1]["diverged_at"] is not None and rows[-2]["diverged_at"] is not None


@pytest.mark.full  # 58 engine runs to compare against: the long tier
def test_random_runs_equal_the_engine(random_scenarios: list[tuple[str, Scenario]]) -> None:
    scenarios = [sc for _, sc in random_scenarios]
    assert all(batch.unsupported(sc) is None for sc in scenarios)
    rows = batch.run_batch(scenarios, threads=2)  # the parallel loop
    serial = batch.run_batch(scenarios[:5], threads=1)  # and the serial one
    diverged = 0
    cover = {"cl": 0, "iqv": 0, "sampled": 0, "continuous": 0, "sat_aw": 0, "sat_no_aw": 0, "current": 0}
    cover["sinusoids"] = 0
    for (what, sc), row in zip(random_scenarios, rows, strict=True):
        expected = engine_row(sc)
        assert_rows_equal(expected, row, what)
        diverged += expected["diverged_at"] is not None
        aw = bool(sc.controller_cfg.get("anti_windup"))
        cover[sc.controller_type] += 1
        cover[sc.coupling] += 1
        cover["sat_aw"] += sc.plant_saturation and aw
        cover["sat_no_aw"] += sc.plant_saturation and not aw
        cover["current"] += (sc.current.V_x, sc.current.V_y) != (0.0, 0.0)
        cover["sinusoids"] += sc.disturbance.kind == "sinusoids"
    for (what, _), a, b in zip(random_scenarios[:5], rows[:5], serial, strict=True):
        assert a == b, f"{what}: the parallel and the serial loop differ"
    assert diverged >= 2 and all(n >= 5 for n in cover.values()), (diverged, cover)
    # the saturation actually bites in some runs (time above the thrust limit > 0)
    assert any((r.get("time_above_tau_u") or 0.0) > 0.0 for r in rows)


def test_runs_sharing_a_disturbance_read_one_table_and_equal_the_engine() -> None:
    """Runs with the same sinusoids and time grid share a table of f_E at every rk3 stage; a run's row
    is the same as when it runs alone (no table) and as the engine's."""
    base = "kambara_cycloid_var.yaml"
    shared = [
        load_scenario(base, ["duration=30.0", *sets])
        for sets in (
            ["controller.W=0.1"],
            ["controller.W=0.3", "coupling=continuous"],
            ["plant_saturation=true", "controller.type=cl", "controller.gains={}"],
        )
    ]
    other_phase = load_scenario(
        base,
        [
            "duration=30.0",
            "disturbance.f_u.terms=[{amplitude: 1.5, omega: 0.3, function: sin, phase: 0.5}]",
        ],
    )
    plain = load_scenario("kambara_linear_const.yaml", ["duration=30.0"])  # a constant disturbance: no table
    scenarios = [*shared, other_phase, plain, shared[0]]
    group, first = batch.force_groups(batch.pack(scenarios))
    assert list(group) == [0, 0, 0, -1, -1, 0] and list(first) == [0]
    for threads in (1, 2):
        rows = batch.run_batch(scenarios, threads=threads)
        for k, (sc, row) in enumerate(zip(scenarios, rows, strict=True)):
            (alone,) = batch.run_batch([sc])
            assert row == alone, f"run {k}, {threads} thread(s): the table changed the row"
            assert_rows_equal(engine_row(sc), row, f"run {k}")


def test_force_tables_stay_within_their_memory_budget(monkeypatch: pytest.MonkeyPatch) -> None:
    sc = load_scenario("kambara_cycloid_var.yaml", ["duration=3.0"])  # 100 steps: 7,200 bytes a table
    other = load_scenario(
        "kambara_cycloid_var.yaml",
        ["duration=3.0", "disturbance.f_v.terms=[{amplitude: 0.5, omega: 0.1, function: sin, phase: 1.0}]"],
    )
    packed = batch.pack([sc, other, sc, other])
    assert list(batch.force_groups(packed)[0]) == [0, 1, 0, 1]
    monkeypatch.setattr(batch, "FORCE_TABLES_MAX_BYTES", 7200)  # room for one table
    group, first = batch.force_groups(packed)
    assert list(group) == [0, -1, 0, -1] and list(first) == [0]
    rows = batch.run_batch([sc, other, sc, other], threads=2)
    assert rows[0] == rows[2] and rows[1] == rows[3]


@pytest.mark.parametrize("coupling", ["sampled", "continuous"])
def test_tables_kept_from_one_batch_serve_the_next(monkeypatch: pytest.MonkeyPatch, coupling: str) -> None:
    """A campaign's chunks share their runs' disturbance and reference: the second batch copies the
    tables the first computed (kept by their inputs), and its rows are the rows of a batch that computes
    them, which are the engine's."""
    monkeypatch.setattr(batch, "_TABLES_KEPT", type(batch._TABLES_KEPT)())
    plant = [f"controller.gains.k_x={k}" for k in (4.0, 5.0, 6.0, 7.0)]  # the tables do not depend on gains
    runs = [load_scenario("kambara_cycloid_var.yaml", ["duration=6.0", f"coupling={coupling}", p]) for p in plant]
    counts = dict(batch.TABLE_COUNTS)
    first = batch.run_batch(runs[:2], threads=2)
    assert batch.TABLE_COUNTS["computed"] - counts["computed"] == 2  # the forces and the reference
    assert batch.TABLE_COUNTS["kept"] == counts["kept"]
    second = batch.run_batch(runs[2:], threads=2)
    assert batch.TABLE_COUNTS["computed"] - counts["computed"] == 2 and batch.TABLE_COUNTS["kept"] - counts["kept"] == 2
    monkeypatch.setattr(batch, "TABLES_KEPT_MAX_BYTES", 0)  # nothing kept: every batch computes its tables
    monkeypatch.setattr(batch, "_TABLES_KEPT", type(batch._TABLES_KEPT)())
    assert batch.run_batch(runs[2:], threads=2) == second and batch.run_batch(runs[:2], threads=1) == first
    assert batch.TABLE_COUNTS["kept"] - counts["kept"] == 2
    for sc, row in zip(runs, first + second, strict=True):
        assert_rows_equal(engine_row(sc), row, sc.name)
    # another disturbance (a phase moved) is another table, not the kept one
    moved = [
        load_scenario(
            "kambara_cycloid_var.yaml",
            [
                "duration=6.0",
                f"coupling={coupling}",
                "disturbance.f_u.terms=[{amplitude: 1.5, omega: 0.3, function: sin, phase: 0.5}]",
                p,
            ],
        )
        for p in plant[:2]
    ]
    monkeypatch.setattr(batch, "TABLES_KEPT_MAX_BYTES", 64 * 2**20)
    batch.run_batch(runs[:2])
    rows = batch.run_batch(moved)
    assert_rows_equal(engine_row(moved[0]), rows[0], "moved phase")


def test_a_batch_packs_each_run_as_it_packs_alone() -> None:
    """pack builds one controller per design vessel and controller spec of the batch (a campaign cell's
    runs share both), and a run that differs from the one before only in its plant takes that run's rows
    with its own plant values: every run's rows are still, bit for bit, the rows it has packed alone,
    the other cell's too, and a run that shares all but one field (a new start pose, a plant's other
    limits) is packed in full."""
    import dataclasses

    from iqv_metrics.campaigns.spec import load_campaign

    c = load_campaign(Path(__file__).resolve().parents[2] / "config/campaigns/plant_perturbation.yaml")
    runs = [c.scenario(i)[0] for i in (0, 1, 2, c.runs, c.runs + 1)]
    moved = dataclasses.replace(runs[4], start_pose=(1.0, 2.0, 0.3))
    limits = dataclasses.replace(runs[4].vessel.limits, tau_u_max=runs[4].vessel.limits.tau_u_max / 2)
    runs += [moved, dataclasses.replace(moved, vessel=dataclasses.replace(moved.vessel, limits=limits))]
    runs.append(load_scenario("sirene_cycloid_const.yaml", ["duration=6.0"]))
    assert len({id(sc.controller) for sc in runs[:3]}) == 1  # the memo is exercised
    shortcut = [batch._only_the_plant_differs(runs[i], runs[i - 1]) for i in range(1, len(runs))]
    assert shortcut == [True, True, False, True, False, False, False], shortcut
    assert runs[1].vessel.packed != runs[0].vessel.packed  # the plants differ, so the copy's values are tested
    together = batch.pack(runs)
    for i, sc in enumerate(runs):
        alone = batch.pack([sc])
        for name in ("floats", "ints", "terms"):
            assert getattr(together, name)[i].tobytes() == getattr(alone, name)[0].tobytes(), (i, name)


def test_the_tables_kept_stay_within_their_budget(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(batch, "_TABLES_KEPT", type(batch._TABLES_KEPT)())
    monkeypatch.setattr(batch, "TABLES_KEPT_MAX_BYTES", 2500)
    for k in range(5):
        batch._keep(b"t%d" % k, np.full((100, 3), float(k)))  # 2,400 bytes each: one fits
    assert list(batch._TABLES_KEPT) == [b"t4"]
    into = np.zeros((120, 3))
    assert batch._take_kept(b"t4", into) and (into[:100] == 4.0).all() and (into[100:] == 0.0).all()
    assert not batch._take_kept(b"t3", into)
    batch._keep(b"big", np.zeros((200, 3)))  # beyond the budget alone: not kept, the others stay
    assert list(batch._TABLES_KEPT) == [b"t4"]


@pytest.mark.parametrize("coupling", ["sampled", "continuous"])
def test_diverging_run_reports_where(coupling: str) -> None:
    sc = diverging_scenario(coupling)
    (row,) = batch.run_batch([sc])
    expected = run(sc)
    assert expected.diverged_at is not None and row["diverged_at"] == expected.diverged_at
    assert set(row) == {"diverged_at"}


def test_unsupported_scenarios_are_named_and_left_to_the_engine() -> None:
    sampled = load_scenario("kambara_cycloid_var.yaml", ["duration=5.0"])
    assert batch.unsupported(load_scenario("cl_kambara_cycloid_current.yaml")) is None  # continuous
    assert "integrator rk4" in (batch.unsupported(load_scenario("kambara_cycloid_var.yaml", ["integrator=rk4"])) or "")
    assert batch.unsupported(sampled) is None
    for coupling in ("sampled", "continuous"):
        assert "plant_thrusters" in (
            batch.unsupported(load_scenario("catamaran_circle.yaml", [f"coupling={coupling}", "plant_thrusters=true"]))
            or ""
        )
    with pytest.raises(ValueError, match="integrator euler"):
        batch.pack([load_scenario("cl_kambara_cycloid_current.yaml", ["duration=5.0", "integrator=euler"])])


def test_the_same_sources_at_another_path_get_a_kernel_cache_of_their_own(tmp_path: Path) -> None:
    """numba keys its cache entries by the source's directory: the checkout's src/ and its install space
    compile to two entries. Each gets a cache directory of its own, so a directory that holds an entry
    holds this path's (a campaign's driver then knows that its workers can load the kernel)."""
    src = Path(batch.__file__).resolve().parents[3]  # the tests import src/<package>/<package>
    for name in ("iqv_vessel_sim", "iqv_trajectory", "iqv_controller", "iqv_metrics"):
        shutil.copytree(src / name / name, tmp_path / name, ignore=shutil.ignore_patterns("__pycache__"))
    code = "from iqv_metrics.offline import batch; print(batch.__file__, batch._source_hash())"
    inherited = os.environ.get("PYTHONPATH")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(tmp_path), *([inherited] if inherited else [])]))
    runs = [
        subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120, check=True)
        for _ in range(2)
    ]
    (where, copied), (_, again) = (run.stdout.split() for run in runs)
    assert Path(where).is_relative_to(tmp_path)  # the copy was imported
    assert copied == again != batch._source_hash()  # stable, and not this path's


@pytest.mark.full  # two processes on an empty cache: one cold compilation (~1 min)
def test_processes_that_start_together_on_an_empty_cache_compile_the_kernel_once(tmp_path: Path) -> None:
    code = (
        "from iqv_metrics.offline import batch; batch.warm_up(); "
        "print(batch.COMPILE_INFO['loaded'], round(batch.COMPILE_INFO['seconds'], 1))"
    )
    src = Path(batch.__file__).resolve().parents[3]  # the sources under test, not the install space
    paths = [str(src / name) for name in ("iqv_vessel_sim", "iqv_trajectory", "iqv_controller", "iqv_metrics")]
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path), PYTHONPATH=os.pathsep.join(paths))
    procs = [
        subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE, text=True) for _ in range(2)
    ]
    outs = [p.communicate(timeout=600)[0].split() for p in procs]
    assert all(p.returncode == 0 for p in procs), outs
    assert sorted(float(out[0]) for out in outs) == [0.0, 1.0], outs  # one compiled, the other loaded its kernel


def test_without_numba_compilation_the_same_source_runs_as_python() -> None:
    """NUMBA_DISABLE_JIT=1: the loop and every shared function run as plain Python, same numbers."""
    code = (
        "from iqv_metrics.offline import batch\n"
        "from iqv_metrics.scenario import load_scenario\n"
        "sc = load_scenario('kambara_cycloid_var.yaml', ['coupling=sampled', 'duration=6.0', "
        "'current={V_x: 0.1, V_y: 0.05}', 'plant_saturation=true', 'controller.anti_windup=true'])\n"
        "print(repr(batch.run_batch([sc])[0]))\n"
    )
    env = dict(os.environ, NUMBA_DISABLE_JIT="1", IQV_KERNEL_CACHE="off")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120, check=True)
    python_row = eval(out.stdout.strip())
    sc = load_scenario(
        "kambara_cycloid_var.yaml",
        [
            "coupling=sampled",
            "duration=6.0",
            "current={V_x: 0.1, V_y: 0.05}",
            "plant_saturation=true",
            "controller.anti_windup=true",
        ],
    )
    assert_rows_equal(engine_row(sc), python_row, "pure Python kernel")
    assert_rows_equal(python_row, batch.run_batch([sc])[0], "compiled vs Python kernel")


def test_the_kernel_loads_without_scipy_linalg_and_leaves_it_importable() -> None:
    """numba's BLAS check imports scipy.linalg (0.3 s a process) for linear algebra the kernel does not
    use: answered "none" while the kernel loads. Afterwards scipy.linalg imports as ever, and a process
    that had it loaded first keeps numba's BLAS."""
    code = (
        "import sys\n"
        "from iqv_metrics.offline import batch\n"
        "batch.warm_up()\n"
        "import numba.np.arraymath as m\n"
        "print(m._HAVE_BLAS, 'scipy.linalg' in sys.modules)\n"
        "import scipy.linalg\n"
        "print(float(scipy.linalg.det([[2.0, 0.0], [0.0, 3.0]])))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True)
    assert out.stdout.split() == ["False", "False", "6.0"], out.stdout
    first = "import scipy.linalg\n" + code
    out = subprocess.run([sys.executable, "-c", first], capture_output=True, text=True, timeout=300, check=True)
    assert out.stdout.split() == ["True", "True", "6.0"], out.stdout


def test_kernel_off_by_environment() -> None:
    code = (
        "from iqv_metrics.offline import batch\n"
        "from iqv_metrics.scenario import load_scenario\n"
        "print(batch.unsupported(load_scenario('kambara_cycloid_var.yaml', ['coupling=sampled'])))\n"
    )
    env = dict(os.environ, IQV_BATCH_KERNEL="off")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60, check=True)
    assert out.stdout.strip() == "IQV_BATCH_KERNEL=off"


def test_pairwise_sum_is_numpys_order() -> None:
    """The kernel's summation equals np.sum bit for bit (so its metrics are the engine's exactly)."""
    import numpy as np

    from iqv_metrics.evaluation.metrics import pairwise_sum

    rng = np.random.default_rng(5)
    for n in list(range(0, 260)) + [1023, 8191, 8192, 8193, 16667, 50001]:
        a = rng.standard_normal(n) * 10.0 ** rng.uniform(-4, 4, n)
        assert pairwise_sum(a, n) == float(np.sum(a)), n


def test_pairwise_plan_summed_leaf_by_leaf_is_numpys_sum() -> None:
    """The kernel's running sums (a leaf at a time, then the pair sums the plan says) equal np.sum."""
    import numpy as np

    from iqv_metrics.evaluation.metrics import PAIRWISE_BLOCK, block_sum, pairwise_plan

    rng = np.random.default_rng(6)
    for n in list(range(1, 400)) + [1023, 8191, 8192, 8193, 16667, 50001]:
        a = rng.standard_normal(n) * 10.0 ** rng.uniform(-4, 4, n)
        leaves = np.zeros(n // 32 + 2, dtype=np.int64)
        merges = np.zeros_like(leaves)
        stack: list[float] = []
        pos = 0
        for i in range(pairwise_plan(n, leaves, merges)):
            assert 0 < leaves[i] <= PAIRWISE_BLOCK
            stack.append(block_sum(a[pos : pos + leaves[i]], int(leaves[i])))
            pos += int(leaves[i])
            for _ in range(merges[i]):
                right = stack.pop()
                stack.append(stack.pop() + right)
        assert pos == n and len(stack) == 1, n
        assert 0.0 + stack[0] == float(np.sum(a)), n


def test_campaign_chunk_mixes_kernel_and_engine_runs(tmp_path: Path) -> None:
    """run_chunk: rk3 runs through the kernel, rk4 ones through the engine, rows equal the engine's."""
    from iqv_metrics.campaigns.run import run_chunk, run_one
    from iqv_metrics.campaigns.spec import load_campaign

    path = tmp_path / "mixed.yaml"
    path.write_text(
        "name: mixed\nbase: kambara_cycloid_var.yaml\nset: {duration: 6.0}\nseed: 3\nruns: 2\n"
        "grid:\n  integrator: [rk3, rk4]\n"
        "random:\n  plant_scale: {params: all, dist: uniform, low: -0.1, high: 0.1}\n"
    )
    campaign = load_campaign(path)
    kinds = [batch.unsupported(campaign.scenario(i)[0]) for i in range(campaign.total)]
    assert kinds.count(None) == 2 and all("integrator rk4" in k for k in kinds if k)
    rows = run_chunk(campaign, list(range(campaign.total)), threads=1)
    for i, row in enumerate(rows):
        expected = run_one(campaign, i)[0]
        assert {k: v for k, v in row.items() if k != "wall_time"} == {
            k: v for k, v in expected.items() if k != "wall_time"
        }, i


def test_a_kernel_that_does_not_compile_leaves_the_runs_to_the_engine(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from iqv_metrics.campaigns.run import run_chunk, run_one
    from iqv_metrics.campaigns.spec import load_campaign

    def broken() -> dict[str, object]:
        raise RuntimeError("no compiler here")

    monkeypatch.setattr(batch, "_KERNELS", {})
    monkeypatch.setattr(batch, "_FAILED", [])
    monkeypatch.setattr(batch, "_compile_now", broken)
    assert batch.warm_up() == 0.0
    assert "no compiler here" in (batch.disabled_reason() or "")
    path = tmp_path / "c.yaml"
    path.write_text(
        "name: c\nbase: kambara_cycloid_var.yaml\nset: {duration: 3.0, coupling: sampled}\nseed: 1\nruns: 2\n"
    )
    campaign = load_campaign(path)
    rows = run_chunk(campaign, [0, 1])
    assert [r["MIA_xE"] for r in rows] == [run_one(campaign, i)[0]["MIA_xE"] for i in (0, 1)]
    assert all(r.get("error") is None for r in rows)


#: The loop's imperfections (iqv_vessel_sim.sim.sensors), one at a time and together, over both controllers.
NOISE = "position_noise: 0.3, heading_noise: 0.0087, velocity_noise: 0.05, yaw_rate_noise: 0.01"
IMPERFECT = [
    ("kambara_cycloid_var.yaml", [f"sensors={{seed: 3, {NOISE}}}"]),
    ("kambara_cycloid_var.yaml", ["sensors={seed: 4, position_drift: 0.5, position_drift_tau: 5.0}"]),
    ("kambara_cycloid_var.yaml", ["dt=0.05", "sensors={seed: 5, position_noise: 0.1, latency: 0.1}"]),
    ("kambara_cycloid_var.yaml", ["sensors={seed: 6, position_noise: 0.1, dropout: 0.2}"]),
    ("kambara_cycloid_var.yaml", ["dt=0.01", "control_period=0.05", "plant_saturation=true"]),
    ("kambara_linear_const.yaml", ["actuators={deadband_tau_u: 5.0, deadband_tau_r: 1.0}", "plant_saturation=true"]),
    (
        "sirene_cycloid_var.yaml",
        [
            "dt=0.01",
            "control_period=0.05",
            f"sensors={{seed: 7, {NOISE}, position_drift: 0.2, latency: 0.1, dropout: 0.05}}",
            "actuators={deadband_tau_u: 1.0, deadband_tau_r: 0.2}",
            "controller.error_rotation=heading_degrees",
            "plant_saturation=true",
        ],
    ),
    (
        "cl_kambara_cycloid_current.yaml",
        [
            "dt=0.02",
            "control_period=0.06",
            f"sensors={{seed: 8, {NOISE}, latency: 0.04}}",
            "controller.measured_velocity=water",
        ],
    ),
]


@pytest.mark.parametrize("base, sets", IMPERFECT)
def test_runs_with_the_loops_imperfections_equal_the_engine(base: str, sets: list[str]) -> None:
    sc = load_scenario(base, ["coupling=sampled", "duration=15.0", *sets])
    assert batch.unsupported(sc) is None
    row = batch.run_batch([sc], threads=1)[0]
    assert row["diverged_at"] is None
    assert_rows_equal(engine_row(sc), row, f"{base} {' '.join(sets)}")
    # the imperfection acted: the kernel's run is not the ideal one
    ideal = batch.run_batch([load_scenario(base, ["coupling=sampled", "duration=15.0"])], threads=1)[0]
    assert row["RMS_e"] != ideal["RMS_e"]


def test_a_dead_zone_in_the_continuous_coupling_is_left_to_the_engine() -> None:
    sc = load_scenario("kambara_linear_const.yaml", ["coupling=continuous", "actuators={deadband_tau_u: 5.0}"])
    assert "dead zone" in (batch.unsupported(sc) or "")


def test_runs_sharing_a_trajectory_read_one_reference_table_and_equal_the_engine() -> None:
    """Runs with the same path, time grid and start heading share a table of the reference at every sample
    (and rk3 stage). Mixed in one batch with other groups and runs of their own, each row is the row of
    the run alone (no table), whatever the threads, and the engine's."""

    def scenario(*sets: str) -> Scenario:
        return load_scenario("kambara_cycloid_var.yaml", ["duration=20.0", *sets])

    scenarios = [
        scenario("controller.W=0.1"),  # 0: group 0, the sampled cycloid
        scenario("controller.W=0.3", "disturbance={type: none}"),  # 1: 0, another disturbance
        scenario("controller.type=cl", "controller.gains={}"),  # 2: 0, CL reads x_d'' and y_d'' too
        scenario("coupling=continuous"),  # 3: group 1, the rk3 stages
        scenario("coupling=continuous", "controller.W=0.4", "plant_saturation=true"),  # 4: 1
        scenario("start_pose=[-5.0, 12.0, 1.0]"),  # 5: alone, another heading to hold
        scenario("dt=0.01", "control_period=0.05"),  # 6: group 2, a sample every 5th step
        scenario("dt=0.01", "control_period=0.05", "plant_saturation=true"),  # 7: 2
        scenario("dt=0.01"),  # 8: alone, another grid
        scenario("trajectory={type: circle, radius: 12.0, omega: 0.04, center: [0.0, 0.0]}"),  # 9: alone
    ]
    group, first = batch.reference_groups(batch.pack(scenarios))
    assert list(group) == [0, 0, 0, 1, 1, -1, 2, 2, -1, -1] and list(first) == [0, 3, 6]
    alone = [batch.run_batch([sc])[0] for sc in scenarios]
    for threads in (1, 2):
        rows = batch.run_batch(scenarios, threads=threads)
        assert rows == alone, f"{threads} thread(s): a shared table changed a row"
    for k, (sc, row) in enumerate(zip(scenarios, alone, strict=True)):
        assert_rows_equal(engine_row(sc), row, f"run {k}")


def test_a_held_heading_is_part_of_the_shared_reference() -> None:
    """A path at rest holds the start heading (ReferenceGenerator): runs that start at other headings get
    tables of their own, and each row is the engine's."""
    sets = ["duration=10.0", "trajectory={type: linear, velocity: [0.0, 0.0]}", "disturbance={type: none}"]
    scenarios = [
        load_scenario("kambara_linear_const.yaml", [*sets, f"start_pose=[0.5, -0.5, {psi}]", f"coupling={c}"])
        for psi in (0.0, 0.8)
        for c in ("sampled", "continuous", "sampled")
    ]
    group, _ = batch.reference_groups(batch.pack(scenarios))
    assert list(group) == [0, -1, 0, 1, -1, 1]
    rows = batch.run_batch(scenarios, threads=2)
    assert rows == [batch.run_batch([sc])[0] for sc in scenarios]
    for k, (sc, row) in enumerate(zip(scenarios, rows, strict=True)):
        assert_rows_equal(engine_row(sc), row, f"run {k}")
    assert rows[0]["MIA_xe"] != rows[3]["MIA_xe"]  # the errors rotated by the held heading


def test_reference_tables_stay_within_their_memory_budget(monkeypatch: pytest.MonkeyPatch) -> None:
    sc = load_scenario("kambara_cycloid_var.yaml", ["duration=3.0"])  # 100 steps: 101 samples x 88 bytes a table
    other = load_scenario("kambara_cycloid_var.yaml", ["duration=3.0", "start_pose=[-5.0, 12.0, 0.5]"])
    packed = batch.pack([sc, other, sc, other])
    assert batch.reference_stages(packed) == 1  # the sampled coupling reads its samples only
    assert list(batch.reference_groups(packed)[0]) == [0, 1, 0, 1]
    monkeypatch.setattr(batch, "REFERENCE_TABLES_MAX_BYTES", 101 * 88)  # room for one table
    group, first = batch.reference_groups(packed)
    assert list(group) == [0, -1, 0, -1] and list(first) == [0]
    rows = batch.run_batch([sc, other, sc, other], threads=2)
    assert rows[0] == rows[2] and rows[1] == rows[3]
    # with a continuous run in the batch, every table holds the three rk3 stages: 101 x 264 bytes
    continuous = load_scenario("kambara_cycloid_var.yaml", ["duration=3.0", "coupling=continuous"])
    mixed = [sc, sc, continuous, continuous]
    packed = batch.pack(mixed)
    assert batch.reference_stages(packed) == 3
    assert list(batch.reference_groups(packed)[0]) == [-1, -1, -1, -1]  # no room for a table of 3 stages
    monkeypatch.setattr(batch, "REFERENCE_TABLES_MAX_BYTES", 2 * 101 * 264)
    assert list(batch.reference_groups(packed)[0]) == [0, 0, 1, 1]
    rows = batch.run_batch(mixed, threads=2)
    assert rows == [batch.run_batch([one])[0] for one in mixed]
    for k, (one, row) in enumerate(zip(mixed, rows, strict=True)):
        assert_rows_equal(engine_row(one), row, f"run {k}")


AFTER = [
    ("kambara_cycloid_var.yaml", ["metrics.after=7.5"]),
    ("kambara_cycloid_var.yaml", ["metrics.after=7.5", "coupling=continuous"]),
    ("kambara_cycloid_var.yaml", ["metrics.after=7.51", "dt=0.01", "control_period=0.05", "sensors={seed: 3}"]),
    ("cl_kambara_cycloid_current.yaml", ["metrics.after=3.0", "coupling=sampled"]),
]


@pytest.mark.parametrize("base, sets", AFTER)
def test_metrics_after_a_time_are_the_kernels_own_and_equal_the_engine(base: str, sets: list[str]) -> None:
    """metrics.after: the kernel scores the samples from that time on (the engine's compute_metrics keeps
    t_k >= t_0 + after); the limit report stays the whole run's."""
    sc = load_scenario(base, ["duration=15.0", *sets])
    assert batch.unsupported(sc) is None
    rows = batch.run_batch([sc, sc], threads=2)  # with the shared tables
    assert rows[0] == rows[1] == batch.run_batch([sc])[0]
    assert_rows_equal(engine_row(sc), rows[0], f"{base} {' '.join(sets)}")
    whole = batch.run_batch([load_scenario(base, ["duration=15.0", *sets[1:]])])[0]
    assert rows[0]["RMS_e"] != whole["RMS_e"] and rows[0]["MIAC_tu"] != whole["MIAC_tu"]
    for name in LIMIT_COLUMNS:
        assert rows[0][name] == whole[name], name


def test_metrics_after_that_leaves_one_sample_is_left_to_the_engine() -> None:
    sc = load_scenario("kambara_cycloid_var.yaml", ["duration=15.0", "control_period=0.6", "metrics.after=14.5"])
    assert "fewer than two samples" in (batch.unsupported(sc) or "")
    with pytest.raises(ValueError, match="fewer than two samples"):
        run(sc)
