"""Running a campaign: one row per run, chunks of runs on worker threads or Dask, Parquet parts, resume.

Each run is the offline engine's run of the campaign's scenario ``i``
(``Campaign.scenario``), or, where the batch kernel covers the scenario
(``batch.unsupported`` is None: either coupling, rk3, analytic paths, no
plant_thrusters; numba installed), the kernel's run of it, which equals the
engine's bit for bit on every column (tests/unit/test_batch.py). Each run becomes one row: the index, the grid cell and
replicate, every factor's value, every metric of eq. (68), the limit report
(peak and time above each limit), ``diverged_at`` (s, null when it did not
diverge), the wall time (s), and for a run that raised, the error and the
command that reproduces it.

Layout of the output directory:

    DIR/campaign.yaml        the campaign file as run
    DIR/meta.json            project version, run count, chunk size, seed
    DIR/parts/*.parquet      one file per finished chunk (written to a temporary
                             name, then renamed: a kill never leaves half a part)
    DIR/results.parquet      all rows sorted by index (written when every run is done)
    DIR/series/run_*.npz     time series of the --keep-series runs

``--resume`` reads the parts, skips the runs they hold and runs the rest; the
consolidated table is sorted by index, so it equals an uninterrupted run's
(wall times aside). Local workers are threads of this process when every run
goes through the batch kernel (it runs without the GIL; the first pending run of
each grid cell is checked) and numba's threading layer takes calls from several
threads: they share the one kernel loaded and the campaign object, with no
worker start, imports or copy of the campaign per worker, and no cluster to
start. Else, or with ``processes=True``, they are the worker processes of a Dask
LocalCluster; ``scheduler`` sends the runs to an existing Dask cluster.
"""

from __future__ import annotations

import json
import logging
import math
import os
import resource
import signal
import sys
import time
import traceback
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from iqv_metrics.campaigns.spec import Campaign
from iqv_metrics.offline import batch
from iqv_metrics.offline.engine import RunResult, run

# Every metric a run can have (IQV-only and CL-only ones are null for the other controller) and the limit
# report's columns: the batch kernel's output columns, whose home is the kernel's layout
from iqv_metrics.offline.layout import LIMIT_COLUMNS, METRIC_COLUMNS

#: Target task length (s): Dask's per-task cost (3-6 ms measured, tools/benchmark.py) stays < 1 %.
TARGET_TASK_SECONDS = 1.0
#: Chunks per worker at least, so that the load balances and a resume loses little.
MIN_CHUNKS_PER_WORKER = 4
#: Runs in each of a cluster's first tasks, sent before any finished task has timed the runs.
PROBE_RUNS = 4
#: Tasks kept submitted per worker (one running, the next waiting), so a worker never waits for the driver.
TASKS_PER_WORKER = 2
#: Dask's periodic work in a local cluster of ours, slowed or off: with no dashboard nobody reads it, and the
#: driver (scheduler, nannies, client) and each worker wake for it whatever the tasks do, on the cores the
#: runs need (Dask's defaults in brackets)
LOCAL_CLUSTER_CONFIG: dict[str, Any] = {
    "distributed.worker.profile.enabled": False,  # (on) the workers' statistical profiler, a 10 ms sampler
    "distributed.admin.system-monitor.interval": "5s",  # (500ms) each server's CPU, memory and network figures
    "distributed.admin.system-monitor.disk": False,  # (on) and the host's disk counters with them
    "distributed.admin.tick.interval": "200ms",  # (20ms) each event loop's health check
    "distributed.worker.memory.monitor-interval": "1s",  # (100ms) the nannies' look at their worker's memory
}
#: s, how long closing a local cluster may take before the campaign goes on without it (its worker
#: processes are killed first; a close beyond this is a machine too loaded to answer, not lost work)
CLUSTER_CLOSE_TIMEOUT_S = 20.0


def project_version() -> str:
    """The installed iqv_metrics version, else the source tree's package.xml; with the git commit when known."""
    try:
        from importlib.metadata import version

        text = f"iqv_metrics {version('iqv_metrics')}"
    except Exception:  # not installed as a distribution: read the source tree
        import re

        xml = Path(__file__).resolve().parents[2] / "package.xml"
        m = re.search(r"<version>([^<]+)</version>", xml.read_text(encoding="utf-8")) if xml.is_file() else None
        text = f"iqv_metrics {m.group(1) if m else '(version unknown)'}"
    try:
        import subprocess

        commit = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            cwd=Path(__file__).resolve().parent,
            capture_output=True,
            text=True,
            timeout=5,
            check=True,
        ).stdout.strip()
        if commit:
            text += f" (git {commit})"
    except Exception:  # not a checkout
        pass
    return text


def result_schema(campaign: Campaign) -> pa.Schema:
    fields = [pa.field("index", pa.int64()), pa.field("cell", pa.int64()), pa.field("replicate", pa.int64())]
    for g in campaign.grid:
        labels = g.labels
        if all(isinstance(v, bool) for v in labels):
            kind = pa.bool_()
        elif all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in labels):
            kind = pa.float64()
        else:
            kind = pa.string()
        fields.append(pa.field(g.key, kind))
    fields += [pa.field(c, pa.float64()) for f in campaign.random for c in f.columns()]
    fields += [pa.field(c, pa.float64()) for c in METRIC_COLUMNS + LIMIT_COLUMNS]
    fields += [
        pa.field("diverged_at", pa.float64()),
        pa.field("wall_time", pa.float64()),
        pa.field("error", pa.string()),
        pa.field("command", pa.string()),
    ]
    return pa.schema(fields)


def run_one(campaign: Campaign, index: int) -> tuple[dict[str, Any], RunResult | None]:
    """Run ``index`` of the campaign as one row (never raises: an exception becomes a row)."""
    cell, replicate = divmod(index, campaign.runs)
    row: dict[str, Any] = {"index": index, "cell": cell, "replicate": replicate}
    start = time.perf_counter()
    result = None
    try:
        scenario, columns = campaign.scenario(index)
        row.update(columns)
        result = run(scenario)
        row.update(result.metrics)
        for entry in result.limits:
            row[f"peak_{entry.signal}"] = entry.peak
            row[f"time_above_{entry.signal}"] = entry.time_above
        row["diverged_at"] = result.diverged_at
    except Exception as exc:  # a run that raises is a row, never a crash of the campaign
        last = traceback.extract_tb(exc.__traceback__)[-1]
        row["error"] = f"{type(exc).__name__}: {exc} ({Path(last.filename).name}:{last.lineno})"
        row["command"] = campaign.reproduce_command(index)
        try:  # the factor columns even when the scenario was rejected
            row.update(campaign.expand(index)[1])
        except Exception:
            pass
    row["wall_time"] = time.perf_counter() - start
    return row, result


def run_chunk(campaign: Campaign, indices: Sequence[int], threads: int | None = 1) -> list[dict[str, Any]]:
    """The rows of a chunk of runs (the unit of work sent to a worker thread or a Dask worker).

    The runs the batch kernel covers go through it together (``threads`` numba threads;
    1 on a worker, which is one thread or one process per core), the others through the engine.
    A kernel run's wall time is its share of the batch's (the batch's time / its runs).
    """
    if batch.disabled_reason() is not None:
        return [run_one(campaign, i)[0] for i in indices]
    batch.warm_up()  # a worker's first chunk loads the kernel here, outside the runs' wall times
    rows: dict[int, dict[str, Any]] = {}
    kernel: list[tuple[int, dict[str, Any], Any]] = []
    for i in indices:
        start = time.perf_counter()
        try:
            scenario, columns = campaign.scenario(i)
        except Exception:  # the engine path turns it into an error row
            scenario = None
        if scenario is None or batch.unsupported(scenario) is not None:
            rows[i] = run_one(campaign, i)[0]
            continue
        cell, replicate = divmod(i, campaign.runs)
        row: dict[str, Any] = {"index": i, "cell": cell, "replicate": replicate}
        row.update(columns)
        row["wall_time"] = time.perf_counter() - start  # the expansion; the kernel's share is added below
        kernel.append((i, row, scenario))
    if kernel:
        start = time.perf_counter()
        try:
            results = batch.run_batch([sc for _, _, sc in kernel], threads=threads)
        except Exception:  # should the kernel fail, the engine gives every row (and its error)
            results = None
        share = (time.perf_counter() - start) / len(kernel)
        for k, (i, row, _) in enumerate(kernel):
            if results is None:
                rows[i] = run_one(campaign, i)[0]
                continue
            row.update(results[k])
            row["wall_time"] += share
            rows[i] = row
    return [rows[i] for i in indices]


def chunk_table(campaign: Campaign, indices: Sequence[int], schema: pa.Schema) -> pa.Table:
    """``run_chunk``'s rows as a table (what a task returns: the worker builds the columns,
    the driver only writes them)."""
    return rows_to_table(run_chunk(campaign, indices), schema)


def _cast(value: Any, kind: pa.DataType) -> Any:
    if value is None:
        return None
    if pa.types.is_floating(kind):
        return float(value)
    if pa.types.is_integer(kind):
        return int(value)
    if pa.types.is_boolean(kind):
        return bool(value)
    return str(value)


def rows_to_table(rows: list[dict[str, Any]], schema: pa.Schema) -> pa.Table:
    """The rows as a table of ``schema``, a column at a time: pyarrow converts a column of the field's
    own Python type (and None) itself; a column holding other types goes through ``_cast``."""
    columns = []
    for f in schema:
        values = [r.get(f.name) for r in rows]
        try:
            columns.append(pa.array(values, type=f.type, from_pandas=False))
        except (pa.ArrowInvalid, pa.ArrowTypeError):
            columns.append(pa.array([_cast(v, f.type) for v in values], type=f.type))
    return pa.Table.from_arrays(columns, schema=schema)


def _write_atomic(table: pa.Table, path: Path) -> None:
    tmp = path.with_name(path.name + ".tmp")
    pq.write_table(table, tmp)
    os.replace(tmp, path)


def read_parts(out_dir: Path, schema: pa.Schema | None = None) -> pa.Table | None:
    """Every finished part, concatenated, sorted by index, one row per index."""
    parts = sorted((out_dir / "parts").glob("part-*.parquet"))
    if not parts:
        return None
    return merge_parts([pq.read_table(p, schema=schema) if schema is not None else pq.read_table(p) for p in parts])


def merge_parts(tables: Sequence[pa.Table]) -> pa.Table:
    """Parts concatenated, sorted by index, one row per index (a part re-run after a kill may repeat rows)."""
    table = pa.concat_tables(tables).sort_by("index")
    idx = table.column("index").to_numpy()
    if len(idx) > 1 and np.any(idx[1:] == idx[:-1]):
        keep = np.concatenate([[True], idx[1:] != idx[:-1]])
        table = table.filter(pa.array(keep))
    return table


def load_results(out_dir: str | Path) -> pa.Table:
    """The campaign's table: results.parquet, or the parts of an unfinished campaign."""
    d = Path(out_dir)
    if (d / "results.parquet").is_file():
        return pq.read_table(d / "results.parquet")
    table = read_parts(d)
    if table is None:
        raise ValueError(f"{d}: no campaign results (expected results.parquet or parts/*.parquet)")
    return table


def chunk_size_for(run_seconds: float, pending: int, workers: int) -> int:
    """Runs per task: about TARGET_TASK_SECONDS of work, but >= MIN_CHUNKS_PER_WORKER chunks per worker."""
    by_time = max(1, math.ceil(TARGET_TASK_SECONDS / max(run_seconds, 1e-6)))
    by_balance = max(1, math.ceil(pending / (MIN_CHUNKS_PER_WORKER * max(workers, 1))))
    return min(by_time, by_balance)


def next_chunk_size(run_seconds: float | None, remaining: int, workers: int) -> int:
    """Runs in a cluster's next task, ``remaining`` runs not yet sent: PROBE_RUNS while no task has
    timed the runs (``run_seconds`` None), then about TARGET_TASK_SECONDS of runs, but at most
    remaining / (TASKS_PER_WORKER workers): the last tasks shrink, so the workers finish together."""
    guided = max(1, math.ceil(remaining / (TASKS_PER_WORKER * max(workers, 1))))
    if run_seconds is None:
        return max(1, min(PROBE_RUNS, guided))
    return max(1, min(math.ceil(TARGET_TASK_SECONDS / max(run_seconds, 1e-6)), guided))


def _kernel_cached() -> bool:
    """Whether the kernel's cache holds a compiled kernel (numba's index files), so that workers load
    it instead of each compiling it (True without a cache: then every process compiles anyway)."""
    where = batch.cache_dir()
    return where is None or any(where.glob("*/*.nbi"))


def in_process_reason(campaign: Campaign, pending: Sequence[int]) -> str | None:
    """Why a local cluster's workers must be processes (None: threads of this process will do).

    Threads run in parallel only where the runs release the GIL: the batch kernel does, the engine (plain
    Python) does not. The first pending run of every grid cell is expanded and checked (the grid decides
    the integrator, the path, the thrusters); a random factor that sends a few runs to the engine leaves
    them slower in threads, never wrong."""
    reason = batch.thread_unsafe_reason()
    if reason is not None:
        return reason
    cells: set[int] = set()
    for i in pending:
        cell = i // campaign.runs
        if cell in cells:
            continue
        cells.add(cell)
        try:
            scenario = campaign.scenario(i)[0]
        except Exception:  # an error row, made by the engine path in no time
            continue
        why = batch.unsupported(scenario)
        if why is not None:
            return f"run {i} goes through the engine, which holds the GIL ({why})"
    return None


def peak_rss_mb() -> float:
    """Peak resident set size of this process (MB; ru_maxrss is in kB on Linux)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


@dataclass
class CampaignSummary:
    total: int
    ran: int  # runs executed by this invocation
    diverged: int
    errors: int
    seconds: float
    chunk_size: int
    driver_rss_mb: float
    worker_rss_mb: list[float]  # each worker process's (none for a local cluster of threads)
    out_dir: Path
    workers: str = ""  # where the runs went, in words (e.g. "2 worker threads of this process")

    def lines(self) -> list[str]:
        this = (
            f"this invocation: {self.ran} runs in {self.seconds:.1f} s ({self.ran / self.seconds:.1f} runs/s), "
            f"{self.chunk_size} runs per task" + (f", on {self.workers}" if self.workers else "")
            if self.ran and self.seconds > 0
            else f"this invocation: nothing left to run (all {self.total} runs were in {self.out_dir / 'parts'})"
        )
        out = [
            f"{self.total} runs in {self.out_dir / 'results.parquet'}: {self.diverged} diverged, {self.errors} raised",
            this,
            f"peak RSS: driver {self.driver_rss_mb:.0f} MB"
            + (f", workers {', '.join(f'{m:.0f}' for m in self.worker_rss_mb)} MB" if self.worker_rss_mb else ""),
        ]
        return out


def prepare_out_dir(campaign: Campaign, out_dir: Path, resume: bool) -> None:
    """Create DIR with the campaign file and meta beside the results (or check them on --resume)."""
    saved = out_dir / "campaign.yaml"
    has_results = (out_dir / "parts").is_dir() and any((out_dir / "parts").glob("part-*.parquet"))
    if saved.is_file() and (has_results or resume):
        if saved.read_text(encoding="utf-8") != campaign.text:
            raise ValueError(f"--out {out_dir}: holds the results of a different campaign file; choose another --out")
        if not resume:
            raise ValueError(
                f"--out {out_dir}: holds results already; pass --resume to finish them, or choose another --out"
            )
    elif has_results:
        raise ValueError(f"--out {out_dir}: holds parts without a campaign.yaml; choose another --out")
    (out_dir / "parts").mkdir(parents=True, exist_ok=True)
    saved.write_text(campaign.text, encoding="utf-8")
    meta = {
        "campaign": campaign.name,
        "campaign_file": str(campaign.path),
        "runs": campaign.total,
        "cells": campaign.cells,
        "runs_per_cell": campaign.runs,
        "seed": campaign.seed,
        "version": project_version(),
        "python": sys.version.split()[0],
        "numpy": np.__version__,
    }
    (out_dir / "meta.json").write_text(json.dumps(meta, indent=2) + "\n", encoding="utf-8")


class PlainProgress:
    """Progress as a plain line every ``every`` seconds (and at the end), for a stderr that is not a terminal."""

    def __init__(self, total: int, initial: int, unit: str = "run", every: float = 10.0, stream: Any = None) -> None:
        self.total, self.n, self.unit, self.every = total, initial, unit, every
        self.stream = stream if stream is not None else sys.stderr
        self._start_n, self._start = initial, time.perf_counter()
        self._last = self._start

    def update(self, k: int) -> None:
        self.n += k
        now = time.perf_counter()
        if now - self._last >= self.every:
            self._last = now
            self._say(now)

    def _say(self, now: float) -> None:
        done = self.n - self._start_n
        rate = done / (now - self._start) if now > self._start else 0.0
        eta = f", about {(self.total - self.n) / rate:.0f} s left" if rate > 0 and self.n < self.total else ""
        print(f"{self.n}/{self.total} {self.unit}s ({rate:.1f} {self.unit}s/s{eta})", file=self.stream, flush=True)

    def close(self) -> None:
        if self.n > self._start_n:
            self._say(time.perf_counter())


def _progress(total: int, initial: int) -> Any:
    """A tqdm bar on a terminal, plain periodic lines otherwise (CI logs, a redirected stderr)."""
    if not sys.stderr.isatty():
        return PlainProgress(total, initial)
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="run", dynamic_ncols=True, smoothing=0.1)


def _worker_peak_rss() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def run_campaign(
    campaign: Campaign,
    out_dir: str | Path,
    workers: int = 2,
    scheduler: str | None = None,
    resume: bool = False,
    keep_series: int = 0,
    on_part: Callable[[int], None] | None = None,
    processes: bool = False,
) -> CampaignSummary:
    """Run every pending run of the campaign into ``out_dir`` (see the module docstring).

    ``workers = 0`` runs in this process without Dask (the serial path);
    ``scheduler`` connects to an existing Dask cluster instead of starting one;
    ``processes``: a local cluster of worker processes even where threads would do.
    ``on_part(n_parts_written)`` is called after each part is on disk.
    """
    out = Path(out_dir)
    prepare_out_dir(campaign, out, resume)
    schema = result_schema(campaign)
    existing = read_parts(out, schema)
    done = set(existing.column("index").to_pylist()) if existing is not None else set()
    pending = [i for i in range(campaign.total) if i not in done]
    start = time.perf_counter()
    parts_written = 0
    serial = scheduler is None and workers == 0
    threads = bool(pending) and scheduler is None and workers > 0 and not processes
    threads = threads and batch.disabled_reason() is None
    if pending and (serial or threads or not _kernel_cached()) and batch.disabled_reason() is None:
        # compile (or load) the kernel first, before the progress starts (its ETA is the runs' alone);
        # on a cluster of processes the driver runs nothing when the cache holds the kernel (each worker
        # loads it in its first task), else it compiles it once here for them
        seconds = batch.warm_up()
        if seconds > 1.0:
            print(f"batch kernel compiled (or loaded from its cache) in {seconds:.1f} s", file=sys.stderr, flush=True)
    where = ""
    if threads:
        why = in_process_reason(campaign, pending)
        threads = why is None
        where = f"{workers} worker thread(s) of this process" if threads else f"{workers} worker processes ({why})"
    elif pending and scheduler is None and workers > 0:
        where = f"{workers} worker processes" + (" (processes=True)" if processes else "")
    progress = _progress(campaign.total, len(done))

    tables = [existing] if existing is not None else []

    def write_part(part: pa.Table) -> None:
        nonlocal parts_written
        index = part.column("index")
        first, last = index[0].as_py(), index[-1].as_py()
        _write_atomic(part, out / "parts" / f"part-{first:07d}-{last:07d}.parquet")
        tables.append(part)
        parts_written += 1
        progress.update(part.num_rows)
        if on_part is not None:
            on_part(parts_written)

    chunk = 1
    worker_rss: list[float] = []
    try:
        if pending and serial:
            # the first pending run alone: its wall time sizes the chunks
            first_rows = run_chunk(campaign, pending[:1])
            write_part(rows_to_table(first_rows, schema))
            rest = pending[1:]
            chunk = chunk_size_for(first_rows[0]["wall_time"], len(rest), 1)
            for k in range(0, len(rest), chunk):
                write_part(rows_to_table(run_chunk(campaign, rest[k : k + chunk], threads=None), schema))
        elif pending and threads:
            chunk = _run_on_threads(campaign, schema, pending, workers, write_part)
        elif pending:
            connection = connect(workers, scheduler)
            try:
                chunk, worker_rss = _run_on_dask(campaign, schema, pending, connection[0], write_part)
            finally:
                disconnect(connection)
    finally:
        progress.close()
    elapsed = time.perf_counter() - start

    table = merge_parts(tables)  # = read_parts(out, schema): every part written is in `tables` too
    if table.num_rows == campaign.total:
        _write_atomic(table, out / "results.parquet")
    if keep_series > 0:
        save_series(campaign, table, out / "series", keep_series)
    div = table.column("diverged_at").to_numpy(zero_copy_only=False)
    errors = sum(e is not None for e in table.column("error").to_pylist())
    return CampaignSummary(
        total=table.num_rows,
        ran=len(pending),
        diverged=int(np.sum(~np.isnan(div.astype(float)))),
        errors=errors,
        seconds=elapsed,
        chunk_size=chunk,
        driver_rss_mb=peak_rss_mb(),
        worker_rss_mb=worker_rss,
        out_dir=out,
        workers=where,
    )


def connect(workers: int, scheduler: str | None) -> tuple[Any, Any]:
    """(Client, its LocalCluster or None): a LocalCluster of ``workers`` processes, or the cluster at
    ``scheduler``."""
    import dask
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            return Client(scheduler, timeout="30s"), None
        except OSError as exc:
            raise ValueError(f"--scheduler {scheduler}: cannot connect ({exc})") from exc
    # the scheduler's HTTP endpoint moves to a free port when 8787 is taken: nothing to report
    warnings.filterwarnings("ignore", message="Port 8787 is already in use", category=UserWarning)
    # the worker processes start with Ctrl-C ignored (children keep an ignored SIGINT): a Ctrl-C in the
    # terminal reaches the whole process group, and only this process should answer it, closing the cluster
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with dask.config.set(LOCAL_CLUSTER_CONFIG):
            cluster = LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                silence_logs=40,  # logging.ERROR
            )
    finally:
        signal.signal(signal.SIGINT, previous)
    try:
        return Client(cluster), cluster
    except BaseException:
        cluster.close()
        raise


def disconnect(connection: tuple[Any, Any]) -> None:
    """Close the client; a LocalCluster of ours is closed with its worker processes killed first.

    Its workers hold nothing once the results are in (or the run was interrupted), and a process that
    has loaded numba and LLVM takes 0.5-5 s to exit gracefully (interpreter finalisation), each; killed,
    the cluster closes in ~0.1-0.4 s. The nannies are told first, so they do not restart the workers."""
    client, cluster = connection
    try:
        client.close()
    except Exception as exc:
        _not_closed("the Dask client", exc)
    if cluster is None:
        return
    for nanny in list(getattr(cluster, "workers", {}).values()):
        pid = getattr(nanny, "pid", None)
        if pid is None or not hasattr(nanny, "close_gracefully"):
            continue
        nanny.close_gracefully(reason="campaign-done")
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:  # exited already
            pass
    # A close that times out (a machine so loaded that the scheduler misses its deadline) must not turn
    # finished work into a traceback: the parts are on disk, the results are merged after this. Tornado
    # logs the timed-out task's traceback on its own; kept out of the terminal, the warning says it.
    tornado_log = logging.getLogger("tornado.application")
    level = tornado_log.level
    tornado_log.setLevel(logging.CRITICAL)
    try:
        cluster.close(timeout=CLUSTER_CLOSE_TIMEOUT_S)
    except Exception as exc:
        _not_closed("the local Dask cluster", exc)
    finally:
        tornado_log.setLevel(level)


def _not_closed(what: str, exc: BaseException) -> None:
    print(
        f"campaign: warning: {what} did not close cleanly ({type(exc).__name__}: {exc or 'no message'}); "
        "every finished run is on disk, and its processes end with this one",
        file=sys.stderr,
        flush=True,
    )


def _run_on_dask(
    campaign: Campaign,
    schema: pa.Schema,
    pending: Sequence[int],
    client: Any,
    write_part: Callable[[pa.Table], None],
) -> tuple[int, list[float]]:
    """Run the pending runs on the Dask cluster, writing each task's table as it finishes; (the most runs
    in one task, the workers' peak RSS in MB)."""
    from distributed import wait

    n_workers = max(1, sum(client.nthreads().values()))
    shared = client.scatter(campaign, broadcast=True)

    def submit(chunk: list[int]) -> Any:
        # retries: a chunk whose worker died is re-run elsewhere (each run is deterministic)
        return client.submit(chunk_table, shared, chunk, schema, pure=False, retries=2)

    largest = _run_tasks(pending, n_workers, submit, lambda fs: wait(fs, return_when="FIRST_COMPLETED"), write_part)
    try:
        rss = client.run(_worker_peak_rss)
        return largest, [float(v) for v in rss.values()]
    except Exception:  # the figure is informative only
        return largest, []


def _run_on_threads(
    campaign: Campaign,
    schema: pa.Schema,
    pending: Sequence[int],
    workers: int,
    write_part: Callable[[pa.Table], None],
) -> int:
    """Run the pending runs on ``workers`` threads of this process (every run in the batch kernel, which
    releases the GIL), writing each task's table as it finishes; the most runs in one task.

    A thread pool, not Dask: in one process Dask's cluster adds its start (0.4 s, the cores idle but one)
    and its scheduler's hops per task to the same threads, and has no worker to lose. On Ctrl-C the
    tasks not started are dropped; those running end with their batch (a kernel call is not interruptible)."""
    from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait

    pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="campaign-worker")
    try:
        return _run_tasks(
            pending,
            workers,
            lambda chunk: pool.submit(chunk_table, campaign, chunk, schema),
            lambda fs: wait(fs, return_when=FIRST_COMPLETED),
            write_part,
        )
    finally:
        pool.shutdown(wait=False, cancel_futures=True)


def _run_tasks(
    pending: Sequence[int],
    n_workers: int,
    submit: Callable[[list[int]], Any],
    wait_first: Callable[[set[Any]], tuple[set[Any], set[Any]]],
    write_part: Callable[[pa.Table], None],
) -> int:
    """Send the pending runs as tasks of consecutive runs and write each task's table as it finishes; the
    most runs in one task. ``submit(chunk)`` is a future of ``chunk_table``'s; ``wait_first(futures)`` is
    (done, not done) once one is done (Dask's and concurrent.futures' ``wait``, FIRST_COMPLETED).

    Tasks are sized as they are sent (``next_chunk_size``) from the wall time of the runs finished so
    far; TASKS_PER_WORKER of them are out per worker at any time, so a worker never waits for this loop.
    A task that raises (a fault of this code: a run's own error is its row's) stops the sending; the tasks
    already out are waited for and written, then its exception is raised: no finished run is lost."""
    sent, largest = 0, 0
    timed_runs, timed_seconds = 0, 0.0
    outstanding: set[Any] = set()
    failure: Exception | None = None

    def send() -> None:
        nonlocal sent, largest
        size = next_chunk_size(timed_seconds / timed_runs if timed_runs else None, len(pending) - sent, n_workers)
        chunk = list(pending[sent : sent + size])
        sent += len(chunk)
        largest = max(largest, len(chunk))
        outstanding.add(submit(chunk))

    while sent < len(pending) and len(outstanding) < TASKS_PER_WORKER * n_workers:
        send()
    while outstanding:
        done, waiting = wait_first(outstanding)
        outstanding.clear()
        outstanding.update(waiting)
        for fut in done:
            try:
                part = fut.result()
            except Exception as exc:
                failure = exc if failure is None else failure
                continue
            timed_runs += part.num_rows
            timed_seconds += float(sum(part.column("wall_time").to_pylist()))
            if sent < len(pending) and failure is None:
                send()
            write_part(part)
    if failure is not None:
        raise failure
    return largest


def series_selection(table: pa.Table, k: int, seed: int) -> list[int]:
    """K run indices: the worst half by RMS_e (diverged runs first), the rest a seeded random sample."""
    idx = np.asarray(table.column("index").to_numpy())
    rms = np.asarray(table.column("RMS_e").to_numpy(zero_copy_only=False), dtype=float)
    div = ~np.isnan(np.asarray(table.column("diverged_at").to_numpy(zero_copy_only=False), dtype=float))
    badness = np.where(div, np.inf, np.nan_to_num(rms, nan=-np.inf))
    n_worst = min(len(idx), (k + 1) // 2)
    worst = [int(i) for i in idx[np.argsort(-badness, kind="stable")[:n_worst]]]
    rest = [int(i) for i in idx if int(i) not in set(worst)]
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(2**31 - 1,)))
    sample = [int(i) for i in rng.choice(rest, size=min(len(rest), k - n_worst), replace=False)] if rest else []
    return sorted(worst + sample)


def save_series(campaign: Campaign, table: pa.Table, series_dir: Path, k: int) -> list[Path]:
    """Re-run the selected runs (each is deterministic) and save their time series as .npz."""
    series_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for i in series_selection(table, k, campaign.seed):
        _, result = run_one(campaign, i)
        if result is None:
            continue
        path = series_dir / f"run_{i:05d}.npz"
        # allow_pickle spelled out (numpy's default): the stub otherwise matches **series against it
        np.savez_compressed(path, allow_pickle=True, **result.series)
        paths.append(path)
    return paths
