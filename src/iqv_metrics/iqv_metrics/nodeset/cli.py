"""iqv-experiment: run a scenario through the ROS 2 node set, as separate processes.

    iqv-experiment SCENARIO.yaml [--set key=value ...] [--pacing lockstep|realtime]
                   [--real-time-factor F] [--real-time-deadline wait|hold] [--frames enu|ned] [--domain-id N|auto]
                   [--enclave-root /ENCLAVES] [--out DIR] [--compare-offline] [--json]

Writes each node's parameters to ``<out>/params/<node>.yaml`` (ros__parameters
format), resolves each executable through the ament index exactly as
``ros2 run`` does (``get_package_prefix(pkg)/lib/<pkg>/<exe>``), starts
vessel_sim_node, trajectory_node and controller_node with
``--ros-args --params-file``, follows the run on /diagnostics (the nodes'
statistics, the simulator's progress and its end), waits for the scenario's
last sample t_n, stops every process with SIGINT and reports any that
misbehaved (exit code != 0, died early, had to be killed), then prints the
metrics of eq. (68) computed from the run's series.

Every run is recorded by recorder_node (started first, stopped last) into
``<out>/run.mcap`` with the scenario manifest: the series is read from that
file (odom, or odom_true with a sensor model, controller/internals and, where
it differs from the command, wrench_applied), and the report adds the metrics
that iqv-metrics computes from it. ``--record FILE`` chooses the file;
``--no-record`` turns recorder_node off, and this process then subscribes
those streams itself.

``--no-sim`` (driver mode, docs/real-vessel.md) starts everything but the
simulator, on the wall clock, against an external vessel driver that
publishes ``odom`` (and, for a vessel file with thrusters, reads
``thrusters/<name>/cmd`` from thrust_allocator_node): see DriverExperiment.
``--no-sim --manoeuvre PLAN`` runs an open-loop manoeuvre plan there instead
of the controller and the trajectory, recorded for iqv-identify.

Before anything starts, each node's parameters are checked by the node's own
constructor (built in-process, discovery off, then destroyed), so a scenario
a node would refuse is refused with the node's message. A node that exits
while the run starts is reported at once with the last lines of its log.

SROS2: the ROS_SECURITY_* variables of the environment reach every node
unchanged; ``--enclave-root /iqv`` starts each node with ``--enclave
/iqv/<node name>`` and the in-process recorder with ``/iqv/iqv_experiment``
(docs/security.md; config/security/iqv_policy.xml lists the permissions).

Exit code: 0 when the run completed and every node behaved, 1 otherwise,
2 for a bad scenario (one a node would refuse included) or command line.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from iqv_metrics.evaluation.cli_options import add_set_option
from iqv_metrics.evaluation.metrics import format_metrics_table
from iqv_metrics.nodeset import domains

if TYPE_CHECKING:  # rclpy is imported where the nodes start (open), not with the module
    pass

from iqv_controller.manoeuvres import plan_from_file
from iqv_metrics.nodeset.driver import driver_report, run_driver_experiment
from iqv_metrics.nodeset.experiment import ExperimentResult, run_experiment, stats_line


# ---------------------------------------------------------------------------
# CLI
# ---------------------------------------------------------------------------
def _report(result: ExperimentResult, offline: dict[str, float] | None) -> str:
    sc = result.scenario
    lines = [f"scenario {sc.name}: {sc.steps} steps of {sc.dt} s through the node set ({result.out_dir})"]
    if sc.coupling != "sampled":
        lines.append(
            f"note: the scenario's coupling is {sc.coupling}; the node set is a digital controller "
            "(the sampled coupling), so compare with the offline sampled run"
        )
    if result.diverged_at is not None:
        lines.append(f"diverged at t = {result.diverged_at} s")
    if result.error:
        lines.append(f"error: {result.error}")
    if result.missing_samples:
        lines.append(f"missing samples: {len(result.missing_samples)} (first k = {result.missing_samples[:5]})")
    s, c = result.sim_stats, result.controller_stats
    if s:
        lines.append(
            stats_line(
                "simulator",
                s,
                (
                    "steps",
                    "steps_per_s",
                    "real_time_factor",
                    "timeouts",
                    "deadline_misses",
                    "overruns",
                    "rejected_commands",
                    "late_commands",
                ),
            )
        )
    if c:
        lines.append(
            stats_line(
                "controller",
                c,
                (
                    "samples",
                    "latency_p50_us",
                    "latency_p99_us",
                    "latency_max_us",
                    "rejected_inputs",
                    "zero_wrenches",
                    "queued",
                    "interpolated",
                ),
            )
        )
    for key, probs in result.problems.items():
        lines.append(f"MISBEHAVED {key}: {'; '.join(probs)} (log: {result.out_dir / 'logs'})")
    if result.recording is not None:  # --- recording
        lines.append(
            f"recording: {result.recording}"
            + (f" (not evaluated: {result.recording_error})" if result.recording_error else "")
        )
    if result.metrics:
        cols = {"node set": result.metrics}
        if result.recording_metrics:
            cols["recording"] = result.recording_metrics
        if offline:
            cols["offline"] = offline
        lines.append(format_metrics_table(cols))
        if offline:
            worst = max(
                abs(result.metrics[k] - offline[k]) / max(abs(offline[k]), 1e-300)
                for k in result.metrics
                if k in offline
            )
            lines.append(f"max relative difference to the offline sampled run: {worst:.3g}")
    return "\n".join(lines)


def _sim_overrides(args: argparse.Namespace) -> dict[str, dict[str, object]] | None:
    """The simulator's parameters the options set beyond the scenario's (None: none)."""
    sim: dict[str, object] = {}
    if args.clock_every != 1:
        sim["clock_every"] = args.clock_every
    if args.real_time_deadline != "wait":
        sim["real_time_deadline"] = args.real_time_deadline
    return {"sim": sim} if sim else None


def _driver_options(ap: argparse.ArgumentParser) -> None:
    """--no-sim and its options (driver mode, docs/real-vessel.md)."""
    ap.add_argument(
        "--no-sim",
        action="store_true",
        help="driver mode: start everything but the simulator, on the wall clock, against an external "
        "vessel driver publishing odom (docs/real-vessel.md)",
    )
    ap.add_argument(
        "--driver-timeout",
        type=float,
        default=30.0,
        metavar="S",
        help="--no-sim: how long to wait for the driver's odom publisher (s)",
    )
    ap.add_argument(
        "--manoeuvre",
        metavar="PLAN",
        help="--no-sim: run an open-loop manoeuvre plan (a YAML file with manoeuvres: [...], or 'default': every "
        "programme, 360 s) with manoeuvre_node in place of the controller and the trajectory, recorded for "
        "iqv-identify (docs/from-your-boat.md)",
    )


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="iqv-experiment", description=__doc__.split("\n\n")[0])
    ap.add_argument("scenario", help="scenario YAML (a path or a name in config/scenarios)")
    add_set_option(ap, help="override a scenario key (repeatable), e.g. --set duration=20")
    ap.add_argument("--pacing", choices=("lockstep", "realtime"), default="lockstep")
    ap.add_argument("--real-time-factor", type=float, default=1.0)
    ap.add_argument(
        "--real-time-deadline",
        choices=("wait", "hold"),
        default="wait",
        help="realtime: a step whose command is late waits for it (the run equals lockstep) or holds the last "
        "command (a real vessel's timing; docs/simulator.md)",
    )
    ap.add_argument("--frames", choices=("enu", "ned"), default="enu", help="frame convention of the topics")
    ap.add_argument(
        "--domain-id",
        default=None,
        help="ROS_DOMAIN_ID for the run: a number, or 'auto' (a free id, locked on this host while the run lives)",
    )
    ap.add_argument("--command-timeout", type=float, default=1.0, help="simulator's command timeout (s)")
    ap.add_argument(
        "--clock-every",
        type=int,
        default=1,
        metavar="N",
        help="the simulator publishes /clock every N steps (odometry every step; default 1)",
    )
    ap.add_argument("--out", type=Path, default=None, help="output directory (default out/experiments/...)")
    ap.add_argument("--compare-offline", action="store_true", help="also run the offline sampled engine")
    ap.add_argument("--json", action="store_true", help="print the result as JSON")
    ap.add_argument("--no-record", action="store_true", help="do not record the run (default: <out>/run.mcap)")
    ap.add_argument(
        "--record", type=Path, default=None, metavar="FILE", help="record to FILE instead of <out>/run.mcap"
    )
    ap.add_argument("--overwrite", action="store_true", help="replace an existing recording file")
    _driver_options(ap)
    ap.add_argument(
        "--enclave-root",
        default=None,
        metavar="/PATH",
        help="SROS2: start each node with --enclave PATH/<node name> (see docs/security.md); the "
        "ROS_SECURITY_* variables are passed to the nodes as they are",
    )
    return ap


def main(argv: list[str] | None = None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    signal.signal(signal.SIGINT, signal.default_int_handler)  # even when started in a shell's background
    domain: int | None
    if args.domain_id is None:
        domain = None
    elif args.domain_id == "auto":
        domain = domains.free_domain(os.getpid())  # held (flock) until this process ends
    else:
        try:
            domain = int(args.domain_id)
        except ValueError:
            print(f"iqv-experiment: --domain-id: expected a number or 'auto', got {args.domain_id!r}", file=sys.stderr)
            return 2
    if not args.real_time_factor > 0:
        print("iqv-experiment: --real-time-factor: expected a number > 0", file=sys.stderr)
        return 2
    if args.manoeuvre and not args.no_sim:
        print(
            "iqv-experiment: --manoeuvre: only with --no-sim (on the simulated plant: iqv-manoeuvre)", file=sys.stderr
        )
        return 2
    if args.no_sim:
        try:
            result = run_driver_experiment(
                args.scenario,
                args.sets,
                args.out,
                convention=args.frames,
                domain_id=domain,
                record=not args.no_record,
                recording=args.record,
                overwrite=args.overwrite,
                driver_timeout=args.driver_timeout,
                enclave_root=args.enclave_root,
                manoeuvres=plan_from_file(args.manoeuvre, "--manoeuvre") if args.manoeuvre else None,
            )
        except ValueError as exc:
            print(f"iqv-experiment: {exc}", file=sys.stderr)
            return 2
        print(driver_report(result))
        return 0 if (result.completed and not result.problems and result.error is None) else 1
    try:
        result = run_experiment(
            args.scenario,
            args.sets,
            args.out,
            pacing=args.pacing,
            real_time_factor=args.real_time_factor,
            convention=args.frames,
            domain_id=domain,
            command_timeout=args.command_timeout,
            param_overrides=_sim_overrides(args),
            record=not args.no_record,
            recording=args.record,
            overwrite=args.overwrite,
            enclave_root=args.enclave_root,
        )
    except ValueError as exc:
        print(f"iqv-experiment: {exc}", file=sys.stderr)
        return 2
    offline = None
    if args.compare_offline and result.metrics:
        from iqv_metrics.offline import engine

        sc = result.scenario
        if sc.coupling != "sampled":
            from dataclasses import replace

            sc = replace(sc, coupling="sampled")
        offline = engine.run(sc).metrics
    out_json = {
        "scenario": result.scenario.name,
        "ok": result.ok,
        "completed": result.completed,
        "metrics": result.metrics,
        "simulator": result.sim_stats,
        "controller": result.controller_stats,
        "problems": result.problems,
        "missing_samples": len(result.missing_samples),
        "diverged_at": result.diverged_at,
        "error": result.error,
        "wall_s": result.wall_s,
        "recording": str(result.recording) if result.recording else None,
        "recording_metrics": result.recording_metrics,
        "recording_error": result.recording_error,
    }
    if offline is not None:
        out_json["offline"] = offline
    (result.out_dir / "result.json").write_text(json.dumps(out_json, indent=2))
    print(json.dumps(out_json, indent=2) if args.json else _report(result, offline))
    return 0 if result.ok else 1


if __name__ == "__main__":
    sys.exit(main())
