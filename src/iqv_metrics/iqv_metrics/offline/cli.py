"""iqv-offline: run one scenario in-process and print its metrics.

    iqv-offline SCENARIO.yaml [--set dotted.key=value ...] [--after SECONDS] [--json]

Exit status: 0 on success, 2 on a bad scenario (the message names the
field) or one whose run would not fit in the available memory, 3 when the
closed loop diverged (the time is reported).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

from iqv_metrics.evaluation.cli_options import add_set_option
from iqv_metrics.evaluation.metrics import format_limit_report, format_metrics_table, format_thruster_report
from iqv_metrics.offline.engine import run, signal_names
from iqv_metrics.offline.gain_bounds import scenario_bound_warnings
from iqv_metrics.scenario import Scenario, load_scenario
from iqv_vessel_sim.model import DIVERGENCE_LIMIT

#: Bytes one logged sample costs in the engine, per signal: the row tuple's slot (8)
#: and its float object (24) while running, then the array and its column copies (16).
BYTES_PER_VALUE = 48
#: Share of the available memory one run may use.
MEMORY_SHARE = 0.5


def available_memory_bytes() -> int | None:
    """MemAvailable from /proc/meminfo (bytes), else free physical pages; None if unknown."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (OSError, ValueError, AttributeError):
        return None


def run_memory_bytes(scenario: Scenario) -> int:
    """What logging every sample of the run needs, estimated (bytes)."""
    signals = len(signal_names(scenario.make_controller(), scenario))
    return (scenario.steps + 1) * signals * BYTES_PER_VALUE


def check_memory(scenario: Scenario, available: int | None = None) -> None:
    """ValueError naming dt and duration when the run's log would not fit in memory."""
    available = available_memory_bytes() if available is None else available
    need = run_memory_bytes(scenario)
    if available is not None and need > MEMORY_SHARE * available:
        raise ValueError(
            f"dt: {scenario.steps:,} steps (duration {scenario.duration:g} s / dt {scenario.dt:g} s) need "
            f"about {need / 2**20:,.0f} MiB to log, more than {MEMORY_SHARE:.0%} of the "
            f"{available / 2**20:,.0f} MiB available; use a larger dt or a shorter duration"
        )


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="iqv-offline", description="Run a scenario in-process and print eq. (68) metrics.")
    p.add_argument("scenario", help="scenario YAML file (a path, or a name in config/scenarios)")
    add_set_option(
        p, help="override a scenario key, value parsed as YAML (repeatable), e.g. --set controller.gains.k_x=15"
    )
    p.add_argument(
        "--after",
        type=float,
        metavar="SECONDS",
        help="the indices from this time on (the scenario's metrics.after), e.g. --after 20 for 'RMS after 20 s'",
    )
    p.add_argument(
        "--json", action="store_true", help="print one JSON object (keys of tests/data/reference_values.json)"
    )
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        after = [] if args.after is None else [f"metrics.after={args.after!r}"]
        scenario = load_scenario(args.scenario, [*args.sets, *after])
        check_memory(scenario)
    except ValueError as exc:
        print(f"iqv-offline: error: {exc}", file=sys.stderr)
        return 2
    for text in scenario_bound_warnings(scenario):  # docs/tuning.md's bounds, in the scenario's loop
        print(f"iqv-offline: warning: gains: {text}", file=sys.stderr)
    start = time.perf_counter()
    result = run(scenario)
    elapsed = time.perf_counter() - start
    if args.json:
        out: dict[str, object] = {"scenario": scenario.name, "coupling": scenario.coupling}
        if result.diverged_at is not None:
            out["diverged_at"] = result.diverged_at
        out.update(result.metrics)
        if result.thruster_limits:
            out["thrusters"] = {
                e.name: {
                    "time_forward": e.time_forward,
                    "time_reverse": e.time_reverse,
                    "peak_forward": e.peak_forward,
                    "peak_reverse": e.peak_reverse,
                }
                for e in result.thruster_limits
            }
        print(json.dumps(out))
        return 0 if result.ok else 3
    print(
        f"scenario {scenario.name}: {scenario.vessel.name}, {scenario.coupling} coupling, "
        f"dt = {scenario.dt} s, T = {scenario.duration} s, {scenario.steps} steps ({elapsed:.2f} s)"
    )
    if not result.ok:
        print(
            f"diverged at t = {result.diverged_at:.2f} s "
            f"(state non-finite or beyond {DIVERGENCE_LIMIT:.0e}): no metrics"
        )
        return 3
    print(format_metrics_table({scenario.name: result.metrics}))
    print()
    print("limits (commanded wrench; reported, not applied unless plant_saturation is on)")
    print(format_limit_report(result.limits))
    if result.thruster_limits:
        print()
        print("thrusters (plant_thrusters: the vessel's real envelope; allocated commands, N)")
        print(format_thruster_report(result.thruster_limits))
    return 0


if __name__ == "__main__":
    sys.exit(main())
