"""iqv-analyze: the closed loop of a scenario linearised about its steady operating point.

    iqv-analyze SCENARIO.yaml [--set dotted.key=value ...] [--json] [--plot FILE.png]
    iqv-analyze SCENARIO.yaml --sweep KEY=START:STOP:COUNT [--sweep KEY2=...] [--json] [--plot FILE.png]

Without --sweep: the operating point, every mode (eigenvalue, frequency,
damping ratio, time constant, the states it lives in) and whether the loop is
stable. With one or two --sweep axes: the slowest mode at each point and where
a mode crosses into instability along the first axis (docs/analysis.md).

Exit status: 0 stable (a sweep: it ran), 1 unstable (without --sweep), 2 a bad
scenario or option, or no steady operating point (the message says why).
"""

from __future__ import annotations

import argparse
import json
import sys

from iqv_metrics.analysis.linearize import analyze
from iqv_metrics.analysis.report import format_analysis, format_sweep, plot_eigenvalues, plot_sweep
from iqv_metrics.analysis.step_map import AnalysisError
from iqv_metrics.analysis.sweep import parse_sweep, sweep
from iqv_metrics.evaluation.cli_options import add_set_option
from iqv_metrics.scenario import load_scenario


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="iqv-analyze",
        description="Eigenvalues and modes of a scenario's closed loop about its steady operating point.",
    )
    p.add_argument("scenario", help="scenario YAML (a file, or a name under config/scenarios)")
    add_set_option(p)
    p.add_argument(
        "--sweep",
        action="append",
        default=[],
        metavar="KEY=SPEC",
        help="analyse over a parameter: KEY=START:STOP:COUNT or KEY=V1,V2,... (at most twice)",
    )
    p.add_argument("--json", action="store_true", help="print JSON instead of the table")
    p.add_argument("--plot", metavar="FILE", help="write the eigenvalue plot (a sweep: its growth-rate plot)")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.sweep:
            if len(args.sweep) > 2:
                raise ValueError("--sweep: expected one or two parameters")
            sw = sweep(args.scenario, args.sets, [parse_sweep(s) for s in args.sweep])
            print(json.dumps(sw.to_json(), indent=2) if args.json else format_sweep(sw))
            if args.plot:
                plot_sweep(sw, args.plot)
            return 0
        result = analyze(load_scenario(args.scenario, args.sets))
    except AnalysisError as exc:
        print(f"iqv-analyze: no steady operating point: {exc}", file=sys.stderr)
        return 2
    except (ValueError, OSError) as exc:
        print(f"iqv-analyze: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(result.to_json(), indent=2) if args.json else format_analysis(result))
    if args.plot:
        plot_eigenvalues(result, args.plot)
    return 0 if result.stable else 1


if __name__ == "__main__":
    sys.exit(main())
