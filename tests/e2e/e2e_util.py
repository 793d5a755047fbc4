"""Running scenarios through iqv_metrics.nodeset and the offline engine, for comparison."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

from iqv_metrics.nodeset import experiment
from iqv_metrics.offline import engine
from iqv_metrics.scenario import load_scenario

from node_harness import fresh_domain

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "config" / "scenarios"
PAPER_SCENARIOS = [
    f"{v}_{t}_{d}" for v in ("sirene", "kambara") for t in ("linear", "cycloid") for d in ("const", "var")
]


def run_nodes(name: str, tmp: Path, sets: list[str] | None = None, **kwargs: Any) -> experiment.ExperimentResult:
    """One run through the node set (no MCAP recording: the in-process series is what is compared)."""
    kwargs.setdefault("record", False)
    kwargs.setdefault("domain_id", fresh_domain())
    # Lockstep waits this long (wall s) for a step's command before holding the last one: long enough
    # that a loaded machine only slows the run down instead of changing its numbers.
    kwargs.setdefault("command_timeout", 10.0)
    return experiment.run_experiment(SCENARIOS / f"{name}.yaml", sets, tmp, **kwargs)


def offline_metrics(name: str, sets: list[str] | None = None) -> dict[str, float]:
    sc = load_scenario(SCENARIOS / f"{name}.yaml", sets)
    if sc.coupling != "sampled":
        sc = replace(sc, coupling="sampled")
    return engine.run(sc).metrics


def max_rel_diff(a: dict[str, float], b: dict[str, float]) -> tuple[float, str]:
    assert set(a) == set(b), (sorted(a), sorted(b))
    worst, key = 0.0, ""
    for k in a:
        d = abs(a[k] - b[k]) / max(abs(b[k]), 1e-300)
        if d > worst:
            worst, key = d, k
    return worst, key


def describe(res: experiment.ExperimentResult) -> str:
    logs = []
    for p in res.processes:
        try:
            logs.append(f"--- {p.key} ---\n" + p.log_path.read_text(errors="replace")[-3000:])
        except FileNotFoundError:
            pass
    return (
        f"completed={res.completed} error={res.error} problems={res.problems} missing={len(res.missing_samples)} "
        f"diverged={res.diverged_at}\nsim={res.sim_stats}\ncontroller={res.controller_stats}\n" + "\n".join(logs)
    )
