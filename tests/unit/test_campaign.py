"""Campaigns: expansion, determinism, real Dask clusters, resume after SIGKILL, error rows.

Small campaigns with short runs; the full ones belong to docs/campaigns and make bench.
"""

from __future__ import annotations

import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from statistics import NormalDist
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from interrupts import interrupted_line

from iqv_metrics.campaigns import cli as campaign_cli
from iqv_metrics.campaigns.run import (
    PROBE_RUNS,
    TARGET_TASK_SECONDS,
    load_results,
    next_chunk_size,
    run_campaign,
)
from iqv_metrics.campaigns.spec import Distribution, load_campaign
from iqv_metrics.nodeset.parameters import node_parameters
from iqv_metrics.offline import cli as offline_cli
from iqv_metrics.scenario import load_scenario
from iqv_vessel_sim.config_paths import config_dir
from iqv_vessel_sim.model import load_vessel

ROOT = Path(__file__).resolve().parents[2]

SMALL = """
name: small
base: kambara_cycloid_var.yaml
set: {{duration: {duration}}}
seed: 11
runs: {runs}
paired: [controller.W]
grid:
  controller.W: [0.1, 0.3]
random:
  plant_scale: {{params: [m11, m33, X_u], dist: uniform, low: -0.2, high: 0.2}}
  start_pose: {{box: {{x: [-1, 1], y: [-1, 1], psi: [-0.2, 0.2]}}}}
  disturbance: {{scale: {{dist: uniform, low: 0, high: 2}}, random_phases: true}}
  current:
    speed: {{dist: truncnormal, mean: 0.05, std: 0.05, low: 0, high: 0.1}}
    direction: {{dist: uniform, low: -3.1416, high: 3.1416}}
"""


def write_campaign(tmp_path: Path, runs: int = 4, duration: float = 6.0, extra: str = "", name: str = "c.yaml") -> Path:
    path = tmp_path / name
    path.write_text(SMALL.format(runs=runs, duration=duration) + extra)
    return path


def without_wall_time(table):
    return table.drop(["wall_time"])


def venv_env() -> dict[str, str]:
    """A clean copy of the environment for child processes (see DESIGN.md: the wheels' re-exec mark)."""
    env = {k: v for k, v in os.environ.items() if k != "_ROS_WHEELS_BOOTSTRAP_COMPLETE"}
    env["PYTHONPATH"] = os.pathsep.join(
        [str(ROOT / "src" / p) for p in ("iqv_vessel_sim", "iqv_trajectory", "iqv_controller", "iqv_metrics")]
        + [env.get("PYTHONPATH", "")]
    )
    env["IQV_CONFIG_DIR"] = str(config_dir())
    return env


# --- expansion --------------------------------------------------------------------------------------------


def test_expand_is_deterministic_and_paired(tmp_path: Path) -> None:
    c = load_campaign(write_campaign(tmp_path))
    assert c.total == 8 and c.cells == 2
    a, cols_a = c.expand(5)
    b, cols_b = load_campaign(write_campaign(tmp_path)).expand(5)
    assert a == b and cols_a == cols_b
    # paired over W: run 1 (W = 0.1) and run 5 (W = 0.3) share every draw; replicates differ
    _, cols_1 = c.expand(1)
    _, cols_2 = c.expand(2)

    def but_w(cols: dict) -> dict:
        return {k: v for k, v in cols.items() if k != "controller.W"}

    assert but_w(cols_1) == but_w(cols_b)
    assert cols_1["controller.W"] == 0.1 and cols_b["controller.W"] == 0.3
    assert cols_1["plant_scale.m11"] != cols_2["plant_scale.m11"]
    # unpaired: the cells draw independently
    unpaired = tmp_path / "u.yaml"
    unpaired.write_text((tmp_path / "c.yaml").read_text().replace("paired: [controller.W]", "paired: false"))
    u = load_campaign(unpaired)
    assert u.expand(1)[1]["plant_scale.m11"] != u.expand(5)[1]["plant_scale.m11"]


def test_expanded_run_equals_iqv_offline(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write_campaign(tmp_path)
    out = tmp_path / "out"
    run_campaign(load_campaign(path), out, workers=0)
    row = load_results(out).to_pylist()[6]
    assert campaign_cli.main(["expand", str(path), "--index", "6"]) == 0
    scenario_file = tmp_path / "run6.yaml"
    scenario_file.write_text(capsys.readouterr().out)
    rc = offline_cli.main([str(scenario_file), "--json"])
    got = json.loads(capsys.readouterr().out)
    if row["diverged_at"] is None:
        assert rc == 0
        for key, value in got.items():
            if key not in ("scenario", "coupling"):
                assert value == row[key], key  # exactly, not approximately
    else:
        assert rc == 3 and got["diverged_at"] == row["diverged_at"]


def test_plant_scale_changes_the_plant_only(tmp_path: Path) -> None:
    vessel = load_vessel(config_dir() / "vessels" / "kambara.yaml")
    sc = load_scenario("kambara_cycloid_var.yaml", ["vessel.plant_scale={m11: 1.2, N_r: 0.8}", "controller.W=0.25"])
    assert sc.vessel.m11 == vessel.m11 * 1.2 and sc.vessel.N_r == vessel.N_r * 0.8 and sc.vessel.m22 == vessel.m22
    ctrl = sc.make_controller()
    assert ctrl.nominal.m11 == pytest.approx(vessel.m11 * 0.75, rel=1e-15)
    assert ctrl.nominal.N_r == pytest.approx(vessel.N_r * 0.75, rel=1e-15)
    params = node_parameters(sc)
    # the simulator takes the factors (plant_scale.<key>), the controller none; both the same overrides
    sim = params["sim"]
    assert sim["plant_scale.m11"] == 1.2 and sim["plant_scale.N_r"] == 0.8
    assert sim["vessel_overrides"] == params["controller"]["vessel_overrides"]
    assert not any(k.startswith("plant_scale") for k in params["controller"])
    with pytest.raises(ValueError, match=r"vessel.plant_scale.m99: unknown vessel parameter"):
        load_scenario("kambara_cycloid_var.yaml", ["vessel.plant_scale={m99: 1.1}"])
    with pytest.raises(ValueError, match=r"vessel.plant_scale.m11: expected a number > 0"):
        load_scenario("kambara_cycloid_var.yaml", ["vessel.plant_scale={m11: 0}"])


def test_distributions_against_closed_forms() -> None:
    rng = np.random.default_rng(3)
    n = 20000
    mu, sd, lo, hi = 0.05, 0.05, 0.0, 0.1
    tn = np.array([Distribution("truncnormal", low=lo, high=hi, mean=mu, std=sd).draw(rng) for _ in range(n)])
    a, b = (lo - mu) / sd, (hi - mu) / sd
    std_n = NormalDist()
    mass = std_n.cdf(b) - std_n.cdf(a)
    mean = mu + sd * (math.exp(-a * a / 2) - math.exp(-b * b / 2)) / math.sqrt(2 * math.pi) / mass
    assert tn.min() >= lo and tn.max() <= hi
    assert abs(tn.mean() - mean) < 4 * tn.std() / math.sqrt(n)
    lu = np.array([Distribution("loguniform", low=1.0, high=100.0).draw(rng) for _ in range(n)])
    assert abs(np.mean(np.log10(lu)) - 1.0) < 0.02 and lu.min() >= 1.0 and lu.max() <= 100.0
    assert abs(np.mean(lu < 10.0) - 0.5) < 0.02  # half the mass per decade


@pytest.mark.parametrize(
    "dist",
    [
        Distribution("uniform", low=-0.1, high=0.1),
        Distribution("normal", mean=0.3, std=0.2),
        Distribution("loguniform", low=0.5, high=50.0),
        Distribution("truncnormal", low=0.0, high=0.1, mean=0.05, std=0.05),
    ],
)
def test_draws_equal_one_draw_at_a_time(dist: Distribution) -> None:
    """A plant_scale factor draws its parameters in one call: the numbers (bit for bit, in order) and the
    stream left behind are those of one draw per parameter."""
    one, many = np.random.default_rng(9), np.random.default_rng(9)
    singly = [dist.draw(one) for _ in range(18)]
    together = dist.draws(many, 18)
    assert together == singly and all(type(x) is float for x in together)
    assert dist.draw(many) == dist.draw(one)


def test_unknown_campaign_key_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert campaign_cli.main(["list", str(write_campaign(tmp_path))]) == 0
    capsys.readouterr()
    assert campaign_cli.main(["list", str(write_campaign(tmp_path, extra="colour: red\n"))]) == 2
    err = capsys.readouterr().err
    assert "colour" in err and "unknown key" in err


@pytest.mark.parametrize(
    ("old", "new", "field"),
    [
        ("controller.W: [0.1, 0.3]", "controller.W: [0.1, 2.0]", "controller.W: expected a number"),
        ("dist: uniform, low: -0.2", "dist: gaussian, low: -0.2", "random.plant_scale.dist: expected one of"),
        (
            "params: [m11, m33, X_u]",
            "params: [m11, mass]",
            "random.plant_scale.params: unknown vessel parameter 'mass'",
        ),
        ("low: 0, high: 2}", "low: 2, high: 1}", "random.disturbance.scale.high: expected > low"),
        ("runs: 4", "runs: 0", ".runs: expected an integer >= 1"),
        ("base: kambara_cycloid_var.yaml", "base: nowhere.yaml", ".base: nowhere.yaml: scenarios file not found"),
        (
            "box: {x: [-1, 1], y: [-1, 1]",
            "box: {x: [1, -1], y: [-1, 1]",
            "random.start_pose.box.x: expected low <= high",
        ),
        ("paired: [controller.W]", "paired: [controller.type]", ".paired: expected true, false or a list"),
    ],
)
def test_bad_campaign_fields_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], old: str, new: str, field: str
) -> None:
    path = write_campaign(tmp_path)
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new))
    assert campaign_cli.main(["run", str(path), "--out", str(tmp_path / "o"), "--workers", "0"]) == 2
    assert field in capsys.readouterr().err


def test_bad_index_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert campaign_cli.main(["expand", str(write_campaign(tmp_path)), "--index", "8"]) == 2
    assert "--index: expected 0 <= index < 8" in capsys.readouterr().err


# --- running ----------------------------------------------------------------------------------------------


def test_a_run_that_raises_is_a_row_with_the_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # a normal draw around a small positive gain is sometimes negative: that run's scenario is rejected
    path = write_campaign(
        tmp_path, runs=6, duration=3.0, extra="  controller.gains.k_psi: {dist: normal, mean: 0.3, std: 1.0}\n"
    )
    out = tmp_path / "out"
    summary = run_campaign(load_campaign(path), out, workers=0)
    rows = load_results(out).to_pylist()
    assert [r["index"] for r in rows] == list(range(12))
    bad = [r for r in rows if r["error"] is not None]
    good = [r for r in rows if r["error"] is None]
    assert bad and good and summary.errors == len(bad)
    for r in bad:
        assert r["controller.gains.k_psi"] <= 0.0
        assert "controller.gains.k_psi: expected a number > 0" in r["error"]
        assert r["RMS_e"] is None and f"--index {r['index']}" in r["command"]
    assert all(r["controller.gains.k_psi"] > 0 for r in good)
    # the command reproduces the failure
    i = bad[0]["index"]
    assert campaign_cli.main(["expand", str(path), "--index", str(i)]) == 0
    (tmp_path / "bad.yaml").write_text(capsys.readouterr().out)
    assert offline_cli.main([str(tmp_path / "bad.yaml")]) == 2


def test_the_command_names_the_file_relative_to_the_working_directory(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A committed report must not show the absolute path of the machine that ran it."""
    (tmp_path / "sub").mkdir()
    campaign = load_campaign(write_campaign(tmp_path / "sub", runs=1, duration=3.0))
    monkeypatch.chdir(tmp_path)
    assert campaign.reproduce_command(1).startswith(f"iqv-campaign expand sub/{campaign.path.name} --index 1 ")
    monkeypatch.chdir(tmp_path / "sub")
    assert f"expand {campaign.path.name} --index" in campaign.reproduce_command(1)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    assert f"expand {campaign.path.resolve()} --index" in campaign.reproduce_command(1)


def test_diverging_run_is_a_row(tmp_path: Path) -> None:
    extra = "  controller.gains.k_x: {dist: loguniform, low: 1000, high: 100000}\n"
    path = write_campaign(tmp_path, runs=2, duration=20.0, extra=extra)
    out = tmp_path / "out"
    summary = run_campaign(load_campaign(path), out, workers=0, keep_series=2)
    rows = load_results(out).to_pylist()
    diverged = [r for r in rows if r["diverged_at"] is not None]
    assert diverged and summary.diverged == len(diverged)
    assert all(r["RMS_e"] is None and r["error"] is None and 0 < r["diverged_at"] <= 20.0 for r in diverged)
    kept = sorted(p.name for p in (out / "series").glob("run_*.npz"))
    assert len(kept) == 2
    assert f"run_{diverged[0]['index']:05d}.npz" in kept or any(
        f"run_{r['index']:05d}.npz" in kept for r in diverged
    )  # the worst runs (diverged first) are kept


def test_task_sizes_probe_then_time_then_shrink() -> None:
    """A cluster's tasks: PROBE_RUNS runs before any is timed, then ~TARGET_TASK_SECONDS of runs, never more than
    the runs not yet sent / (2 per worker): the last tasks shrink to one run, so the workers finish together."""
    assert next_chunk_size(None, 10_000, 2) == PROBE_RUNS
    assert next_chunk_size(None, 5, 2) == 2  # 5 runs for 2 workers x 2 tasks
    assert next_chunk_size(0.004, 10_000, 2) == math.ceil(TARGET_TASK_SECONDS / 0.004)
    assert next_chunk_size(0.004, 600, 2) == 150
    assert next_chunk_size(10.0, 600, 2) == 1  # a run longer than the target: one per task
    remaining, sizes = 10_000, []
    while remaining:
        sizes.append(next_chunk_size(0.004, remaining, 2))
        remaining -= sizes[-1]
    assert sizes[0] == 250 and sizes[-4:] == [1, 1, 1, 1] and sizes == sorted(sizes, reverse=True)


def test_local_cluster_equals_serial_bit_for_bit(tmp_path: Path) -> None:
    """Both shapes of the local cluster: two threads of this process (every run in the kernel) and, asked
    for, two worker processes."""
    path = write_campaign(tmp_path, runs=6, duration=10.0)
    c = load_campaign(path)
    run_campaign(c, tmp_path / "serial", workers=0)
    serial = without_wall_time(pq.read_table(tmp_path / "serial" / "results.parquet"))
    assert serial.num_rows == 12
    threads = run_campaign(c, tmp_path / "threads", workers=2)
    assert threads.workers == "2 worker thread(s) of this process" and threads.worker_rss_mb == []
    processes = run_campaign(c, tmp_path / "processes", workers=2, processes=True)
    assert processes.workers == "2 worker processes (processes=True)" and len(processes.worker_rss_mb) == 2
    for name in ("threads", "processes"):
        assert serial.equals(without_wall_time(pq.read_table(tmp_path / name / "results.parquet"))), name
        assert (tmp_path / name / "campaign.yaml").read_text() == path.read_text()
        assert "iqv_metrics" in json.loads((tmp_path / name / "meta.json").read_text())["version"]


def test_a_task_that_raises_on_the_worker_threads_loses_no_finished_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A fault in a task (not a run's own error, which is its row's): the tasks already out are still
    written, no task is sent after it, the fault is raised; --resume then runs exactly the rest."""
    from iqv_metrics.campaigns import run as campaign_run

    c = load_campaign(write_campaign(tmp_path, runs=40, duration=2.0))
    serial = run_campaign(c, tmp_path / "serial", workers=0)
    assert serial.total == 80
    real_chunk_table = campaign_run.chunk_table
    calls: list[list[int]] = []

    def chunk_table(campaign: Any, indices: Any, schema: Any) -> Any:
        calls.append(list(indices))
        if len(calls) == 3:
            raise RuntimeError("a fault in task 3")
        return real_chunk_table(campaign, indices, schema)

    monkeypatch.setattr(campaign_run, "chunk_table", chunk_table)
    with pytest.raises(RuntimeError, match="a fault in task 3"):
        run_campaign(c, tmp_path / "threads", workers=2)
    kept = pq.read_table(tmp_path / "threads" / "parts").column("index").to_pylist()
    ran = [i for chunk in calls for i in chunk]
    assert sorted(kept) == sorted(set(ran) - set(calls[2])) and len(kept) > 0
    monkeypatch.setattr(campaign_run, "chunk_table", real_chunk_table)
    resumed = run_campaign(c, tmp_path / "threads", workers=2, resume=True)
    assert resumed.ran == 80 - len(kept)
    expected = without_wall_time(pq.read_table(tmp_path / "serial" / "results.parquet"))
    assert expected.equals(without_wall_time(pq.read_table(tmp_path / "threads" / "results.parquet")))


def test_the_chunk_loop_sends_nothing_after_a_fault_and_writes_what_was_out() -> None:
    """The loop both kinds of worker share, its futures finished in a set order: four tasks out for two
    workers; the first result sends the fifth; the fault sends nothing; the three still out are written."""
    from concurrent.futures import Future

    from iqv_metrics.campaigns.run import _run_tasks

    sent: list[tuple[list[int], Future[pa.Table]]] = []
    written: list[list[int]] = []

    def submit(chunk: list[int]) -> Future[pa.Table]:
        sent.append((chunk, Future()))
        return sent[-1][1]

    def finish(k: int) -> None:  # task k done: its runs as a part, task 2 (the third) a fault
        chunk, fut = sent[k]
        if k == 2:
            fut.set_exception(RuntimeError("fault"))
        else:
            fut.set_result(pa.table({"index": chunk, "wall_time": [0.001] * len(chunk)}))

    order = iter([0, 2, 1, 3, 4])

    def wait_first(futures: set[Future[pa.Table]]) -> tuple[set[Future[pa.Table]], set[Future[pa.Table]]]:
        finish(next(order))
        done = {f for f in futures if f.done()}
        return done, futures - done

    with pytest.raises(RuntimeError, match="fault"):
        _run_tasks(list(range(100)), 2, submit, wait_first, lambda part: written.append(part["index"].to_pylist()))
    assert len(sent) == 5  # four at first, one for the first result, none after the fault
    assert written == [sent[k][0] for k in (0, 1, 3, 4)]


def test_a_run_the_engine_takes_makes_the_local_workers_processes(tmp_path: Path) -> None:
    """The engine (plain Python) holds the GIL: threads would take turns. A grid cell on the euler
    integrator (the kernel has rk3 only) sends the campaign to worker processes, and says why."""
    from iqv_metrics.campaigns.run import in_process_reason

    path = write_campaign(tmp_path, runs=2, duration=2.0)
    c = load_campaign(path)
    assert in_process_reason(c, range(c.total)) is None
    mixed_file = tmp_path / "mixed.yaml"
    mixed_file.write_text(path.read_text().replace("grid:\n", "grid:\n  integrator: [rk3, euler]\n", 1))
    mixed = load_campaign(mixed_file)  # cells (rk3, W = 0.1), (rk3, 0.3), (euler, 0.1), (euler, 0.3)
    why = in_process_reason(mixed, range(mixed.total))
    assert why is not None and "run 4 goes through the engine" in why and "integrator euler" in why, why
    assert in_process_reason(mixed, [0, 1, 2, 3]) is None  # only the pending runs count (a resume's)


def test_a_threading_layer_that_aborts_on_concurrent_calls_makes_the_local_workers_processes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """numba's workqueue layer (its fallback without OpenMP or TBB) aborts the process when two threads
    enter a parallel kernel at once: then the workers are processes."""
    import numba

    from iqv_metrics.campaigns.run import in_process_reason

    c = load_campaign(write_campaign(tmp_path, runs=2, duration=2.0))
    monkeypatch.setattr(numba, "threading_layer", lambda: "workqueue")
    why = in_process_reason(c, range(c.total))
    assert why == "numba's threading layer workqueue does not take calls from several threads", why


def test_a_cluster_that_does_not_close_loses_no_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """The cluster's close timing out once every run is in (a machine too loaded for the scheduler's
    deadline): a warning, the results written, the summary returned, not a traceback."""
    from iqv_metrics.campaigns import run as campaign_run

    real_connect = campaign_run.connect

    def connect(workers: int, scheduler: str | None) -> tuple[object, object]:
        client, cluster = real_connect(workers, scheduler)
        real_close = cluster.close

        def close(timeout: float | None = None) -> None:
            real_close(timeout=timeout)  # the processes still end: only the error is made up
            raise TimeoutError("close past its deadline")

        cluster.close = close
        return client, cluster

    monkeypatch.setattr(campaign_run, "connect", connect)
    summary = run_campaign(load_campaign(write_campaign(tmp_path, runs=2)), tmp_path / "out", workers=1, processes=True)
    assert summary.total == 4 and summary.errors == 0
    assert pq.read_table(tmp_path / "out" / "results.parquet").num_rows == 4
    assert "the local Dask cluster did not close cleanly (TimeoutError: close past its deadline)" in (
        capsys.readouterr().err
    )


def test_the_local_cluster_runs_dask_s_periodic_work_slowed() -> None:
    """connect's LocalCluster: its scheduler's and each worker's periodic callbacks at the slowed intervals
    (the settings reach the worker processes, not only this one), and no profiler in the workers."""
    from iqv_metrics.campaigns.run import LOCAL_CLUSTER_CONFIG, connect, disconnect

    connection = connect(1, None)
    client, cluster = connection
    try:

        def periodic(dask_worker: Any) -> dict[str, float]:  # client.run hands the worker in by this name
            return {name: pc.callback_time for name, pc in dask_worker.periodic_callbacks.items()}

        (worker,) = client.run(periodic).values()
        scheduler = {name: pc.callback_time for name, pc in cluster.scheduler.periodic_callbacks.items()}
    finally:
        disconnect(connection)
    assert scheduler["monitor"] == worker["monitor"] == 5000.0  # ms
    assert "profile" not in worker and "profile-cycle" not in worker
    assert LOCAL_CLUSTER_CONFIG["distributed.admin.tick.interval"] == "200ms"
    assert scheduler["tick"] == worker["tick"] == 200.0


def test_a_client_that_fails_to_close_is_a_warning(capsys: pytest.CaptureFixture[str]) -> None:
    from iqv_metrics.campaigns.run import disconnect

    class Client:
        def close(self) -> None:
            raise OSError("stream closed")

    disconnect((Client(), None))
    assert "the Dask client did not close cleanly (OSError: stream closed)" in capsys.readouterr().err


def test_out_dir_with_results_needs_resume(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write_campaign(tmp_path, runs=1, duration=2.0)
    out = tmp_path / "o"
    assert campaign_cli.main(["run", str(path), "--out", str(out), "--workers", "0"]) == 0
    capsys.readouterr()
    assert campaign_cli.main(["run", str(path), "--out", str(out), "--workers", "0"]) == 2
    assert "pass --resume" in capsys.readouterr().err
    path.write_text(path.read_text().replace("seed: 11", "seed: 12"))
    assert campaign_cli.main(["run", str(path), "--out", str(out), "--workers", "0", "--resume"]) == 2
    assert "different campaign file" in capsys.readouterr().err


def test_resume_after_sigkill_gives_every_run_once(tmp_path: Path) -> None:
    path = write_campaign(tmp_path, runs=16, duration=30.0)
    out = tmp_path / "killed"
    cmd = [
        sys.executable,
        "-m",
        "iqv_metrics.campaigns.cli",
        "run",
        str(path),
        "--out",
        str(out),
        "--workers",
        "0",
    ]
    proc = subprocess.Popen(cmd, env=venv_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 60.0
        while len(list((out / "parts").glob("part-*.parquet"))) < 3:
            assert proc.poll() is None, proc.stderr.read().decode() if proc.stderr else ""
            assert time.monotonic() < deadline
            time.sleep(0.01)
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert not (out / "results.parquet").exists()
    partial = load_results(out).num_rows
    assert 0 < partial < 32
    c = load_campaign(path)
    summary = run_campaign(c, out, workers=0, resume=True)
    assert summary.ran == 32 - partial
    resumed = pq.read_table(out / "results.parquet")
    assert resumed.column("index").to_pylist() == list(range(32))
    run_campaign(c, tmp_path / "whole", workers=0)
    assert without_wall_time(resumed).equals(without_wall_time(pq.read_table(tmp_path / "whole" / "results.parquet")))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.full  # ~13 s: a scheduler, two workers, one killed
def test_scheduler_and_workers_survive_a_killed_worker(tmp_path: Path) -> None:
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = venv_env()
    bindir = Path(sys.executable).parent
    logs = tmp_path / "logs"
    logs.mkdir()
    procs: list[subprocess.Popen[bytes]] = []

    def start(name: str, *args: str) -> subprocess.Popen[bytes]:
        log = open(logs / f"{name}.log", "wb")
        p = subprocess.Popen([str(bindir / "dask"), *args], env=env, stdout=log, stderr=subprocess.STDOUT, cwd=tmp_path)
        procs.append(p)
        return p

    try:
        start("scheduler", "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard")
        workers = [
            start(
                f"worker{k}",
                "worker",
                address,
                "--nthreads",
                "1",
                "--no-nanny",
                "--no-dashboard",
                "--host",
                "127.0.0.1",
                "--name",
                f"w{k}",
            )
            for k in range(2)
        ]
        from distributed import Client

        with Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=30)
        path = write_campaign(tmp_path, runs=16, duration=40.0)
        killed_after: list[int] = []

        def kill_one(parts: int) -> None:
            if parts == 2 and not killed_after:  # the first part from the cluster is on disk
                workers[1].send_signal(signal.SIGKILL)
                killed_after.append(parts)

        c = load_campaign(path)
        summary = run_campaign(c, tmp_path / "out", scheduler=address, on_part=kill_one)
        assert killed_after and workers[1].wait(10) == -signal.SIGKILL
        assert summary.ran == 32 and summary.chunk_size < 31  # more than one task went out
        table = pq.read_table(tmp_path / "out" / "results.parquet")
        assert table.column("index").to_pylist() == list(range(32))
        run_campaign(c, tmp_path / "serial", workers=0)
        serial = pq.read_table(tmp_path / "serial" / "results.parquet")
        assert without_wall_time(table).equals(without_wall_time(serial))
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p in reversed(procs):
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


# --- report -----------------------------------------------------------------------------------------------

PAIRED = """
name: paired
base: kambara_cycloid_var.yaml
set: {duration: 4.0}
seed: 5
runs: 4
paired: [controller]
grid:
  controller:
    iqv:
      type: iqv
      W: 0.2
      gains: {k_x: 25.0, k_psi: 1.2, lambda_1: 0.1, lambda_2: 0.1, Gamma_1: 0.1, Gamma_2: 0.1, beta_1: 0.2,
              beta_2: 0.01, gamma: 10.0}
    cl:
      type: cl
      W: 0.2
      gains: {k_vx: 20.0, k_vy: 20.0, k_px: 2.5, k_py: 2.5, k_Ix: 0.1, k_Iy: 0.1, hand_offset: 1.2}
random:
  start_pose: {disk: {radius: 1.0, psi: [-0.2, 0.2]}}
"""


def test_report_per_cell_statistics_and_paired_differences(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from iqv_metrics.campaigns.report import bootstrap_median_ci, spearman

    path = tmp_path / "p.yaml"
    path.write_text(PAIRED)
    out = tmp_path / "out"
    run_campaign(load_campaign(path), out, workers=0)
    assert campaign_cli.main(["report", str(out), "--html", "--factor-plots", "0"]) == 0
    md = (out / "report" / "report.md").read_text()
    rows = load_results(out).to_pylist()
    iqv = np.array([r["RMS_e"] for r in rows[:4]])
    cl = np.array([r["RMS_e"] for r in rows[4:]])
    # the per-cell p50 and max of RMS ||e|| as numpy computes them
    assert f"| controller=iqv | 4 | {float(np.mean(iqv)):.4g} |" in md
    assert f"{float(np.max(cl)):.4g} |" in md
    # the paired difference is per replicate (same draws), its median as numpy gives it
    assert f"| iqv - cl | all runs | RMS_e | 4 / 4 | {float(np.median(iqv - cl)):.4g} |" in md
    assert "![paired differences" in md and (out / "report" / "paired.png").is_file()
    assert "data:image/png;base64," in (out / "report" / "report.html").read_text()
    # helpers against hand-made cases
    assert spearman(np.arange(10.0), np.exp(np.arange(10.0))) == pytest.approx(1.0)
    assert spearman(np.array([1.0, 2.0, 2.0, 3.0]), np.array([1.0, 3.0, 2.0, 4.0])) == pytest.approx(0.9486832980505138)
    lo, hi = bootstrap_median_ci(np.arange(101.0))
    assert lo < 50.0 < hi and hi - lo < 30.0


def test_report_of_missing_dir_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert campaign_cli.main(["report", str(tmp_path / "none")]) == 2
    assert "not a campaign directory" in capsys.readouterr().err


def test_scenario_grid_factor_sets_the_base_per_cell(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "s.yaml"
    path.write_text(
        "name: s\nset: {duration: 2.0}\ngrid:\n"
        "  scenario: [kambara_linear_const.yaml, sirene_cycloid_var.yaml]\n  controller.W: [0.0, 0.4]\n"
    )
    c = load_campaign(path)
    assert c.total == 4
    data, cols = c.expand(3)
    assert cols == {"scenario": "sirene_cycloid_var", "controller.W": 0.4}
    expected = load_scenario("sirene_cycloid_var.yaml", ["duration=2.0", "controller.W=0.4"])
    got, _ = c.scenario(3)
    assert got.vessel == expected.vessel and got.trajectory == expected.trajectory and got.W == 0.4
    assert got.disturbance == expected.disturbance and got.start_pose == expected.start_pose
    assert c.expand(0)[0]["vessel"]["file"] == "kambara.yaml"
    path.write_text(path.read_text() + "base: kambara_linear_const.yaml\n")
    assert campaign_cli.main(["list", str(path)]) == 2
    assert "or a grid factor scenario (not both)" in capsys.readouterr().err


# --- a long command interrupted ---------------------------------------------------------------------------


def assert_interrupted_keeps_the_runs(path: Path, out: Path, workers: int, total: int, timeout: float) -> None:
    """iqv-campaign run PATH --workers N, SIGINT once a part is on disk: exit 130, one line with the runs
    kept and the command that finishes the campaign, no traceback, no results.parquet."""
    cmd = [sys.executable, "-m", "iqv_metrics.campaigns.cli", "run", str(path), "--out", str(out)]
    cmd += ["--workers", str(workers)]
    line = interrupted_line(cmd, venv_env(), lambda: any((out / "parts").glob("part-*.parquet")), timeout, "runs kept")
    parts = pq.read_table(out / "parts")
    assert f"{parts.num_rows} of {total} runs kept" in line, line
    assert 0 < parts.num_rows < total
    assert f"--out {out} --workers {workers} --resume" in line and not (out / "results.parquet").exists()


def test_ctrl_c_keeps_the_finished_runs_and_names_the_resume_command(tmp_path: Path) -> None:
    """SIGINT while the runs go (the serial path, the engine: metrics.mean sample is the engine's alone): exit
    130, one line with the runs kept and the command that finishes the campaign, no traceback."""
    path = write_campaign(tmp_path, runs=100, duration=30.0, extra="", name="long.yaml")
    text = path.read_text().replace("set: {duration: 30.0}", "set: {duration: 30.0, metrics: {mean: sample}}")
    path.write_text(text)
    assert_interrupted_keeps_the_runs(path, tmp_path / "out", workers=0, total=200, timeout=90.0)


@pytest.mark.full  # ~5 s; the serial path's Ctrl-C stays in the default tier
def test_ctrl_c_on_the_worker_threads_keeps_the_finished_runs(tmp_path: Path) -> None:
    """SIGINT while the worker threads of the campaign's process run the kernel (without the GIL, not interruptible
    mid-batch): the same exit as the serial path's, the runs on disk kept, no traceback."""
    path = write_campaign(tmp_path, runs=1500, duration=500.0, extra="", name="long.yaml")
    assert_interrupted_keeps_the_runs(path, tmp_path / "out", workers=2, total=3000, timeout=120.0)


def test_progress_without_a_terminal_is_plain_lines() -> None:
    import io

    from iqv_metrics.campaigns.run import PlainProgress

    stream = io.StringIO()
    p = PlainProgress(total=10, initial=4, every=0.0, stream=stream)
    p.update(3)
    p.close()
    lines = stream.getvalue().splitlines()
    assert lines[0].startswith("7/10 runs (") and "left)" in lines[0] and len(lines) == 2
