"""The tuning objective: a trial's gains run over the training campaign and scored.

Objective. Each run ``i`` of the training campaign, run by the offline engine
(``engine.run``) with the trial's gains, costs

    c_i = w_rms RMS(||e||)                                      eq. (68), m
        + w_miac (MIAC(tau_u)/tau_u_max + MIAC(tau_r)/tau_r_max)   dimensionless, normalised by the thrust limits
        + w_sat  (t_above(tau_u) + t_above(tau_r))                s with |tau| above its limit (RunResult.limits)
        + w_cs   fraction of the scored samples whose command the controller saturated (either axis)

every term over the run from ``objective.after`` seconds on (the scenario's ``metrics.after``; the
time above a limit too), so the start from rest need not dominate the score.

or, if the closed loop diverged (or the gains are rejected by the controller,
e.g. CL's Routh-Hurwitz condition), the divergence penalty ``P`` alone. The
trial's objective is the mean of the c_i, or a high percentile of them (the
robust form). A trial whose every run diverges scores exactly ``P``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from iqv_controller.factory import controller_spec
from iqv_metrics.evaluation.metrics import limit_report
from iqv_metrics.offline.engine import run
from iqv_metrics.tuning.spec import RUN_METRICS, Objective, RunSet


# --------------------------------------------------------------------------- evaluation
@dataclass
class RunRecord:
    """One run of one gain set: its cost and the metrics behind it."""

    index: int
    cost: float
    diverged: bool
    rejected: str | None = None  # the controller's error when the gains are not admissible
    metrics: dict[str, float] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return {
            "index": self.index,
            "cost": self.cost,
            "diverged": self.diverged,
            "rejected": self.rejected,
            **self.metrics,
        }


def saturated_fraction(series: Mapping[str, Any]) -> float:
    """Fraction of the samples whose command the controller's saturation moved (tau != tau_unsat, either axis)."""
    if "tau_u_unsat" not in series or len(series["t"]) == 0:
        return 0.0
    moved = (np.asarray(series["tau_u"]) != np.asarray(series["tau_u_unsat"])) | (
        np.asarray(series["tau_r"]) != np.asarray(series["tau_r_unsat"])
    )
    return float(np.mean(moved))


def run_cost(result: Any, objective: Objective) -> tuple[float, dict[str, float]]:
    """(cost, metrics) of one engine result (module docstring); the penalty when it diverged."""
    if result.diverged_at is not None:
        return objective.diverged_penalty, {"diverged_at": float(result.diverged_at)}
    m = result.metrics
    lim = result.scenario.vessel.limits
    keep = result.series["t"] >= result.series["t"][0] + objective.after
    scored = {k: np.asarray(v)[keep] for k, v in result.series.items()}
    above = {f"time_above_{e.signal}": float(e.time_above) for e in limit_report(scored, lim)}
    t_sat = above.get("time_above_tau_u", 0.0) + above.get("time_above_tau_r", 0.0)
    saturated = saturated_fraction(scored)
    cost = (
        objective.rms_weight * m["RMS_e"]
        + objective.miac_weight * (m["MIAC_tu"] / lim.tau_u_max + m["MIAC_tr"] / lim.tau_r_max)
        + objective.above_limit_weight * t_sat
        + objective.saturated_weight * saturated
    )
    metrics = {k: float(m[k]) for k in RUN_METRICS if k in m}
    metrics.update(above)
    metrics["saturated_fraction"] = saturated
    if not math.isfinite(cost):
        return objective.diverged_penalty, metrics
    return float(cost), metrics


def evaluate_runs(
    runs: RunSet, controller: Mapping[str, Any], indices: Sequence[int], objective: Objective
) -> list[RunRecord]:
    """Run the given runs with one controller block (never raises for a bad gain set or a diverged run)."""
    try:
        spec = controller_spec(controller, f"{runs.name}: controller")  # once for every run of the chunk
    except ValueError as exc:
        return [RunRecord(i, objective.diverged_penalty, True, rejected=str(exc)) for i in indices]
    out = []
    for i in indices:
        scenario = runs.scenario(i, spec)
        if objective.after:  # every run scored from objective.after on (the metrics and the limits)
            scenario = dataclasses.replace(scenario, metrics_after=objective.after)
        result = run(scenario)
        cost, metrics = run_cost(result, objective)
        out.append(RunRecord(i, cost, result.diverged_at is not None, metrics=metrics))
    return out


def _chunks(n: int, parts: int) -> list[list[int]]:
    parts = max(1, min(parts, n))
    bounds = np.linspace(0, n, parts + 1).round().astype(int)
    return [list(range(a, b)) for a, b in zip(bounds[:-1], bounds[1:], strict=True) if b > a]


class Evaluator:
    """Evaluates gain sets over run sets: in this process (workers = 0) or on a Dask cluster.

    Work goes out as (run set, controller block, chunk of runs) tasks; the records
    come back in run order, so the result does not depend on where a task ran.
    """

    def __init__(self, workers: int = 2, scheduler: str | None = None) -> None:
        self.workers = workers
        self.scheduler = scheduler
        self._cluster: Any = None
        self._client: Any = None
        self._shared: dict[int, Any] = {}

    def __enter__(self) -> Evaluator:
        if self.scheduler is None and self.workers == 0:
            return self
        from iqv_metrics.campaigns.run import connect  # the campaigns' cluster: workers ignore Ctrl-C

        self._client, self._cluster = connect(self.workers, self.scheduler)
        return self

    def __exit__(self, *exc: Any) -> None:
        if self._client is not None:
            from iqv_metrics.campaigns.run import disconnect

            disconnect((self._client, self._cluster))
        self._client = self._cluster = None

    @property
    def slots(self) -> int:
        if self._client is None:
            return 1
        return max(1, sum(self._client.nthreads().values()))

    def evaluate(
        self, runs: RunSet, controllers: Sequence[Mapping[str, Any]], objective: Objective
    ) -> list[list[RunRecord]]:
        """The records of every run of ``runs`` for each controller block, in run order."""
        n = len(runs.scenarios)
        if self._client is None:
            return [evaluate_runs(runs, c, range(n), objective) for c in controllers]
        from distributed import wait

        if id(runs) not in self._shared:  # the run set goes to every worker once
            self._shared[id(runs)] = (runs, self._client.scatter(runs, broadcast=True))
        shared = self._shared[id(runs)][1]
        # about four tasks per slot over the whole batch: balanced when some trials diverge early (short
        # runs), and each task still holds several runs (~0.1-0.3 s each), so Dask's ~ms per task stays small
        per_controller = max(1, math.ceil(4 * self.slots / max(len(controllers), 1)))
        tasks = []
        for k, c in enumerate(controllers):
            for chunk in _chunks(n, per_controller):
                fut = self._client.submit(evaluate_runs, shared, c, chunk, objective, pure=False, retries=2)
                tasks.append((k, fut))
        wait([f for _, f in tasks])
        out: list[list[RunRecord]] = [[] for _ in controllers]
        for k, fut in tasks:
            out[k].extend(fut.result())
        return out
