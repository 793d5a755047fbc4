"""The Optuna study: seeded batches of trials, the journal and its repair, resume, the held-out checks.

Reproducibility rule. Trials are asked in fixed batches of ``search.batch``
(a property of the tuning file, not of ``--workers``), evaluated in parallel,
and told in trial order; the sampler is rebuilt before every ask with a seed
derived from (search.seed, trial number). So a seeded study is a function of
the tuning file alone: ``--workers 0``, ``--workers 4`` and ``--scheduler``
give the same trials, bit for bit, and a study killed at any point and
continued with ``--resume`` ends with the same trials as an uninterrupted one
(the trials of an interrupted batch are finished, never asked again).
"""

from __future__ import annotations

import fcntl
import json
import math
import os
import sys
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from iqv_metrics.scenario import scenario_from_dict
from iqv_metrics.tuning.objective import Evaluator, RunRecord, evaluate_runs
from iqv_metrics.tuning.spec import STUDY_FILE, RunSet, TuningSpec, run_set, tuning_from_text
from iqv_metrics.tuning.stability import CaseMode, guarded_value, trial_modes, worst
from iqv_vessel_sim.config_paths import config_dir
from iqv_vessel_sim.validation import read_text_file


# --------------------------------------------------------------------------- the study
def trial_seed(seed: int, number: int) -> int:
    """The sampler seed before asking trial ``number`` (independent of when or where it is asked)."""
    return int(np.random.SeedSequence(seed, spawn_key=(number,)).generate_state(1)[0])


def make_sampler(kind: str, seed: int) -> Any:
    import optuna

    if kind == "cmaes":
        return optuna.samplers.CmaEsSampler(seed=seed, warn_independent_sampling=False)
    return optuna.samplers.TPESampler(seed=seed, constant_liar=True)


def distributions(spec: TuningSpec) -> dict[str, Any]:
    from optuna.distributions import FloatDistribution

    return {g.name: FloatDistribution(g.low, g.high, log=g.log) for g in spec.space}


class _FlockLock:
    """The journal's write lock as an flock: the kernel drops it when its process dies, so a SIGKILLed
    iqv-tune leaves no stale lock (Optuna's file locks would make the next start wait out a grace period)."""

    def __init__(self, path: Path) -> None:
        self._path = path
        self._fd: int | None = None

    def acquire(self) -> bool:
        self._fd = os.open(self._path, os.O_RDWR | os.O_CREAT, 0o644)
        fcntl.flock(self._fd, fcntl.LOCK_EX)
        return True

    def release(self) -> None:
        if self._fd is not None:
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None


#: Open claims on output directories (an flock held for the life of the process).
_CLAIMS: dict[Path, int] = {}


def _claim(out_dir: Path) -> None:
    """One iqv-tune per DIR: an exclusive, non-blocking flock on DIR/.iqv-tune.lock (released on exit)."""
    key = out_dir.resolve()
    if key in _CLAIMS:
        return
    fd = os.open(out_dir / ".iqv-tune.lock", os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise ValueError(f"--out {out_dir}: another iqv-tune is working in this directory") from None
    _CLAIMS[key] = fd


def _repair_journal(journal: Path, n_params: int) -> None:
    """Undo what a kill left half-written, so that the resumed study is the uninterrupted one.

    Two cases, both at the end of the journal (one writer, asks are sequential): a last line cut
    short (an operation that never completed), and an ask cut between its parameter writes (a
    running trial with fewer than ``n_params`` parameters). The ask is dropped whole, so it is asked
    again, with the same seed and history, and draws the same parameters.
    """
    if not journal.is_file() or journal.stat().st_size == 0:
        return
    with open(journal, "rb+") as f:
        data = f.read()
        if not data.endswith(b"\n"):
            data = data[: data.rfind(b"\n") + 1]
            f.seek(0)
            f.truncate(len(data))
        lines = data.splitlines(keepends=True)
        ops = [json.loads(line) for line in lines]
        created = [k for k, op in enumerate(ops) if op["op_code"] == 4]  # trial id = creation order
        if not created:
            return
        last = len(created) - 1
        ask_start, state, params = created[last], ops[created[last]].get("state", 0), 0
        for k, op in enumerate(ops):
            if op.get("trial_id") != last:
                continue
            if op["op_code"] == 6:
                state = op["state"]
                if state == 0:  # an enqueued trial's ask starts here
                    ask_start, params = k, 0
            elif op["op_code"] == 5:
                params += 1
        if state != 0 or params >= n_params:
            return
        if any(op.get("trial_id", last) != last for op in ops[ask_start + 1 :]):
            raise ValueError(f"{journal}: an unfinished trial is not the last operation; cannot resume this study")
        f.seek(0)
        f.truncate(sum(len(line) for line in lines[:ask_start]))


def _storage(out_dir: Path) -> Any:
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    journal = out_dir / STUDY_FILE
    lock = _FlockLock(out_dir / (STUDY_FILE + ".flock"))
    return JournalStorage(JournalFileBackend(str(journal), lock_obj=lock))  # type: ignore[arg-type]  # duck-typed


def _check_same_study(spec: TuningSpec, saved: Path, out_dir: Path) -> None:
    """Resume only the study of this tuning: DIR/tuning.yaml (the file the study was started with) read
    next to the tuning file must give the same ``TuningSpec.study_identity``; a comment, the trial count
    or a baseline moved to its gains file may differ from the text, a range or a campaign may not."""
    text = read_text_file(saved, "tuning file")
    if text == spec.text:
        return
    try:
        started = tuning_from_text(text, spec.path, str(saved))
    except ValueError as exc:
        raise ValueError(
            f"--out {out_dir}: holds the study of a tuning file that no longer loads ({exc}); choose another --out"
        ) from None
    before, now = started.study_identity(), spec.study_identity()
    changed = [part for part in now if before.get(part) != now[part]]
    if changed:
        raise ValueError(
            f"--out {out_dir}: holds the study of a different tuning file ({', '.join(changed)} differ from"
            f" {saved.name}); choose another --out"
        )


def open_study(spec: TuningSpec, out_dir: Path, resume: bool) -> Any:
    """The study in DIR/study.journal: new, or (with resume) the one there for the same tuning file."""
    import optuna

    out_dir.mkdir(parents=True, exist_ok=True)
    _claim(out_dir)
    saved = out_dir / "tuning.yaml"
    journal = out_dir / STUDY_FILE
    if journal.exists() and journal.stat().st_size > 0:
        if not resume:
            raise ValueError(
                f"--out {out_dir}: holds a study already; pass --resume to continue it, or choose another --out"
            )
        if saved.is_file():
            _check_same_study(spec, saved, out_dir)
        _repair_journal(journal, len(spec.space))
    saved.write_text(spec.text, encoding="utf-8")
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna.create_study(
        study_name=spec.name,
        storage=_storage(out_dir),
        direction="minimize",
        load_if_exists=True,
        sampler=make_sampler(spec.sampler, trial_seed(spec.seed, 0)),
    )


def _baseline_in_space(spec: TuningSpec) -> bool:
    return all(g.name in spec.baseline and g.low <= spec.baseline[g.name] <= g.high for g in spec.space)


def _asked_trials(study: Any) -> list[Any]:
    """The trials asked so far (complete or running), by number; enqueued ones not yet asked excluded."""
    from optuna.trial import TrialState

    return study.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.RUNNING))


def _ask(study: Any, spec: TuningSpec, dists: Mapping[str, Any]) -> Any:
    number = len(_asked_trials(study))
    study.sampler = make_sampler(spec.sampler, trial_seed(spec.seed, number))
    if not study.get_trials(deepcopy=False) and spec.start_from_baseline and _baseline_in_space(spec):
        study.enqueue_trial({g.name: spec.baseline[g.name] for g in spec.space})  # trial 0: the paper's gains
    return study.ask(dict(dists))


def _tell(study: Any, spec: TuningSpec, trial: Any, records: list[RunRecord], modes: list[CaseMode]) -> float:
    """Tell the trial's objective: its runs' aggregate cost, after the stability guard (spec.stability)."""
    unguarded = spec.objective.aggregate([r.cost for r in records])
    value = guarded_value(unguarded, modes, spec.stability, spec.objective.diverged_penalty)
    trial.set_user_attr("unguarded_objective", unguarded)
    trial.set_user_attr("slowest_mode", worst(modes).as_dict())
    trial.set_user_attr("modes", [m.as_dict() for m in modes])
    trial.set_user_attr("diverged", sum(r.diverged for r in records))
    trial.set_user_attr("rejected", sum(r.rejected is not None for r in records))
    ok = [r.metrics["RMS_e"] for r in records if not r.diverged and "RMS_e" in r.metrics]
    trial.set_user_attr("mean_RMS_e", float(np.mean(ok)) if ok else None)
    study.tell(trial, value)
    return value


class LineProgress:
    """Progress as plain lines on a stream that is not a terminal (a log file, CI): one line per
    ``every`` trials and at the end, ``trial N/TOTAL, best B, S s``, flushed at once."""

    def __init__(self, total: int, initial: int, stream: Any, every: int | None = None) -> None:
        self.total, self.n, self.stream = total, initial, stream
        self.every = every or max(1, total // 20)
        self.best = ""
        self.start = time.perf_counter()
        self._last = initial

    def set_postfix(self, best: str) -> None:
        self.best = best

    def update(self, k: int) -> None:
        self.n += k
        if self.n - self._last >= self.every or self.n >= self.total:
            self._line()

    def _line(self) -> None:
        self._last = self.n
        best = f", best {self.best}" if self.best else ""
        elapsed = time.perf_counter() - self.start
        print(f"iqv-tune: trial {self.n}/{self.total}{best}, {elapsed:.0f} s", file=self.stream, flush=True)

    def close(self) -> None:
        if self.n != self._last:
            self._line()


def _progress(total: int, initial: int) -> Any:
    """tqdm's bar on a terminal (stderr); plain lines otherwise (``LineProgress``)."""
    if not sys.stderr.isatty():
        return LineProgress(total, initial, sys.stderr)
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="trial", dynamic_ncols=True, smoothing=0.1)


@dataclass
class StudyRun:
    trials: int  # complete trials in the study
    ran: int  # trials evaluated by this call
    seconds: float
    best_value: float
    best_gains: dict[str, float]


def optimise(
    spec: TuningSpec,
    out_dir: Path,
    evaluator: Evaluator,
    trials: int | None = None,
    resume: bool = False,
    on_batch: Callable[[int], None] | None = None,
) -> StudyRun:
    """Run the study to ``trials`` complete trials (the module docstring gives the batch rule)."""
    import optuna
    from optuna.trial import TrialState

    target = spec.trials if trials is None else trials
    study = open_study(spec, out_dir, resume)
    dists = distributions(spec)
    train = run_set(spec.train)
    complete = [t for t in _asked_trials(study) if t.state == TrialState.COMPLETE]
    progress = _progress(target, min(len(complete), target))
    best = min((t.value for t in complete), default=math.inf)
    if math.isfinite(best):
        progress.set_postfix(best=f"{best:.4g}")
    start = time.perf_counter()
    ran = 0
    batches = 0
    try:
        while True:
            all_trials = _asked_trials(study)
            n_complete = sum(t.state == TrialState.COMPLETE for t in all_trials)
            pending = [t for t in all_trials if t.state == TrialState.RUNNING]
            if n_complete >= target and not pending:
                break
            # finish the interrupted batch, else ask a new one (never past the target)
            n_new = 0
            if len(all_trials) % spec.batch or not pending:
                n_new = min(spec.batch - len(all_trials) % spec.batch, max(target - len(all_trials), 0))
            asked = [optuna.trial.Trial(study, t._trial_id) for t in pending]
            asked += [_ask(study, spec, dists) for _ in range(n_new)]
            if not asked:
                break
            blocks = [spec.controller_block(spec.gains_of(t.params)) for t in asked]
            results = evaluator.evaluate(train, blocks, spec.objective)
            modes = [trial_modes(train, block, spec.stability) for block in blocks]  # the linearised loops
            for trial, records, trial_m in sorted(zip(asked, results, modes, strict=True), key=lambda tr: tr[0].number):
                value = _tell(study, spec, trial, records, trial_m)
                best = min(best, value)
                ran += 1
                progress.update(1)
                progress.set_postfix(best=f"{best:.4g}")
            batches += 1
            if on_batch is not None:
                on_batch(batches)
    finally:
        progress.close()
    best_trial = study.best_trial
    return StudyRun(
        trials=sum(t.state == TrialState.COMPLETE for t in study.get_trials(deepcopy=False)),
        ran=ran,
        seconds=time.perf_counter() - start,
        best_value=float(best_trial.value),
        best_gains=spec.gains_of(best_trial.params),
    )


def load_study(out_dir: Path, name: str) -> Any:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna.load_study(study_name=name, storage=_storage(out_dir))


# --------------------------------------------------------------------------- after the search
def evaluate_heldout(
    spec: TuningSpec, evaluator: Evaluator, gains: Mapping[str, Mapping[str, float]]
) -> dict[str, list[dict[str, Any]]]:
    """Per-run records of each named gain set on the held-out campaign (paired: the same runs)."""
    held = run_set(spec.heldout)
    names = list(gains)
    results = evaluator.evaluate(held, [spec.controller_block(gains[n]) for n in names], spec.objective)
    return {n: [r.as_dict() for r in recs] for n, recs in zip(names, results, strict=True)}


def evaluate_scenarios(spec: TuningSpec, gains: Mapping[str, Mapping[str, float]]) -> list[dict[str, Any]]:
    """Each named gain set on each of the tuning's scenarios (the paper's), full duration, in this process."""
    from iqv_metrics.scenario import load_scenario_dict

    rows = []
    for path in spec.scenarios:
        data, base_dir = load_scenario_dict(path)
        options = {k: v for k, v in spec.options.items() if k != "W"}
        for label, g in gains.items():
            ctrl = {
                "type": spec.controller_type,
                "W": data["controller"].get("W", spec.options.get("W", 0.2)),
                **options,
                "gains": dict(g),
            }
            rs = RunSet(path.stem, (scenario_from_dict(data, base_dir, where=path.name),))
            rec = evaluate_runs(rs, ctrl, [0], spec.objective)[0]
            rows.append({"scenario": path.stem, "gains": label, **rec.as_dict()})
    return rows


def write_json(path: Path, obj: Any) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(obj, indent=1, allow_nan=True) + "\n", encoding="utf-8")
    tmp.replace(path)


def iter_trials(study: Any) -> Iterator[Any]:
    from optuna.trial import TrialState

    for t in sorted(study.get_trials(deepcopy=False), key=lambda t: t.number):
        if t.state == TrialState.COMPLETE:
            yield t


def repo_config_dir() -> Path | None:
    try:
        return config_dir()
    except ValueError:
        return None
