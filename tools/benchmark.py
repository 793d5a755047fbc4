#!/usr/bin/env python3
"""Benchmarks: prints figures, asserts nothing (run with `make bench`).

    python tools/benchmark.py [SECTION ...]     # sections: offline, nodes, recording

Each section is one function below; it prints its own figures. Timings are
best-of-N wall-clock on this machine, so compare ratios rather than absolutes
when the machine is busy.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Callable

ROOT = Path(__file__).resolve().parents[1]
for _pkg in ("iqv_vessel_sim", "iqv_trajectory", "iqv_controller", "iqv_metrics"):
    sys.path.insert(0, str(ROOT / "src" / _pkg))
sys.path.insert(0, str(ROOT / "tests"))


def best_of(fn: Callable[[], object], repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


# ---------------------------------------------------------------------------
# Offline engine (issue 2)
# ---------------------------------------------------------------------------
def offline_figures() -> None:
    from iqv_metrics.engine import run
    from iqv_metrics.scenario import load_scenario, load_scenario_dict
    from oracle import run_oracle

    print("== offline engine: Kambara cycloid, variable disturbances, T = 500 s, dt = 0.03 s ==")
    for coupling in ("sampled", "continuous"):
        scenario = load_scenario(ROOT / "config/scenarios/kambara_cycloid_var.yaml", [f"coupling={coupling}"])
        steps = scenario.steps
        seconds = best_of(lambda: run(scenario), 5)
        note = " (target < 0.3 s)" if coupling == "sampled" else ""
        print(f"  {coupling:<10} {steps} steps in {seconds:.3f} s  -> {steps / seconds:,.0f} steps/s, "
              f"run + metrics{note}")
    data, _ = load_scenario_dict(ROOT / "config/scenarios/kambara_cycloid_var.yaml", ["duration=50"])
    engine_s = best_of(lambda: run(load_scenario(ROOT / "config/scenarios/kambara_cycloid_var.yaml",
                                                 ["duration=50"])), 3)
    oracle_s = best_of(lambda: run_oracle(data), 1)
    print(f"  50 s sampled run: engine {engine_s:.3f} s, numpy matrix-form oracle (tests/oracle.py) {oracle_s:.3f} s, "
          f"ratio oracle/engine = {oracle_s / engine_s:.1f}x")


# ---------------------------------------------------------------------------
# The node set through separate processes (issue 3)
# ---------------------------------------------------------------------------
def node_set_figures() -> None:
    """Lockstep steps/s and real-time factor of the 500 s Kambara cycloid through three processes,
    and the controller's latency (odometry callback entry -> wrench published, perf_counter, p50/p99)."""
    import inspect
    import tempfile

    try:
        from iqv_metrics import experiment
    except ImportError as exc:  # pragma: no cover - outside tools/ros-env
        print(f"== node set: skipped ({exc}; run inside tools/ros-env) ==")
        return
    name = "kambara_cycloid_var"
    kwargs = {"record": False} if "record" in inspect.signature(experiment.Experiment.__init__).parameters else {}
    for clock_every in (1, 10):
        print(f"== node set, lockstep through separate processes: {name}, T = 500 s, dt = 0.03 s, "
              f"/clock every {clock_every} step(s) ==")
        with tempfile.TemporaryDirectory(prefix="iqv-bench-") as tmp:
            t0 = time.perf_counter()
            res = experiment.run_experiment(
                ROOT / "config" / "scenarios" / f"{name}.yaml", None, Path(tmp), domain_id=experiment.pick_domain_id(),
                param_overrides={"sim": {"clock_every": clock_every}}, **kwargs)
            wall = time.perf_counter() - t0
        s, c = res.sim_stats, res.controller_stats
        if not res.ok:
            print(f"  run failed: error={res.error} problems={res.problems} missing={len(res.missing_samples)}")
            continue
        print(f"  {s['steps']} steps in {float(s['wall_s']):.2f} s (simulator clock, handshake to t_n) -> "
              f"{float(s['steps_per_s']):,.0f} steps/s (target >= 1,000), real-time factor "
              f"{float(s['real_time_factor']):.1f} (target >= 30); timeouts {s['timeouts']}")
        print(f"  whole experiment (start-up, in-process recording, stop, series, metrics): {wall:.1f} s")
        print(f"  controller latency, odometry receipt -> wrench publish: p50 {c['latency_p50_us']} us, "
              f"p99 {c['latency_p99_us']} us (target p99 < 1,000 us), max {c['latency_max_us']} us "
              f"over {c['latency_count']} samples")
    print("  (figures depend on the machine's load: the node set shares 2 cores with the recorder, and each"
          " step wakes 3-4 processes)")


SECTIONS: dict[str, Callable[[], None]] = {"offline": offline_figures, "nodes": node_set_figures,
                                         "recording": recording_figures}


def main(argv: list[str]) -> int:
    names = argv or list(SECTIONS)
    unknown = [n for n in names if n not in SECTIONS]
    if unknown:
        print(f"benchmark: unknown section {unknown[0]!r}; expected one of {', '.join(SECTIONS)}", file=sys.stderr)
        return 2
    for name in names:
        SECTIONS[name]()
        print()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
