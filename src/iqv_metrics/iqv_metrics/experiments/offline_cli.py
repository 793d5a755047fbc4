"""iqv-offline: run one scenario in-process and print its metrics.

    iqv-offline SCENARIO.yaml [--set dotted.key=value ...] [--json]

Exit status: 0 on success, 2 on a bad scenario (the message names the
field), 3 when the closed loop diverged (the time is reported).
"""
from __future__ import annotations

import argparse
import json
import sys
import time

from iqv_metrics.experiments.engine import run
from iqv_metrics.evaluation.metrics import format_limit_report, format_metrics_table
from iqv_metrics.experiments.scenario import load_scenario


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="iqv-offline", description="Run a scenario in-process and print eq. (68) metrics.")
    p.add_argument("scenario", help="scenario YAML file (a path, or a name in config/scenarios)")
    p.add_argument(
        "--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
        help="override a scenario key, value parsed as YAML (repeatable), e.g. --set controller.gains.k_x=15",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object (keys of reference_values.json)")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        scenario = load_scenario(args.scenario, args.sets)
    except ValueError as exc:
        print(f"iqv-offline: error: {exc}", file=sys.stderr)
        return 2
    start = time.perf_counter()
    result = run(scenario)
    elapsed = time.perf_counter() - start
    if args.json:
        out: dict[str, object] = {"scenario": scenario.name, "coupling": scenario.coupling}
        if result.diverged_at is not None:
            out["diverged_at"] = result.diverged_at
        out.update(result.metrics)
        print(json.dumps(out))
        return 0 if result.ok else 3
    print(f"scenario {scenario.name}: {scenario.vessel.name}, {scenario.coupling} coupling, "
          f"dt = {scenario.dt} s, T = {scenario.duration} s, {scenario.steps} steps ({elapsed:.2f} s)")
    if not result.ok:
        print(f"diverged at t = {result.diverged_at:.2f} s (state non-finite or beyond 1e6): no metrics")
        return 3
    print(format_metrics_table({scenario.name: result.metrics}))
    print()
    print("limits (commanded wrench; reported, not applied unless plant_saturation is on)")
    print(format_limit_report(result.limits))
    return 0


if __name__ == "__main__":
    sys.exit(main())
