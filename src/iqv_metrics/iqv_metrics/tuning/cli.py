"""iqv-tune: search a controller's gains over a training campaign, check them on held-out runs.

    iqv-tune TUNING.yaml [--trials N] [--workers N | --scheduler ADDRESS] [--out DIR] [--resume]
    iqv-tune --compare DIR_A DIR_B [--out FILE]
    iqv-tune TUNING.yaml --check-wall-clock GAINS [GAINS ...] [--check-runs N] [--check-duration S] [--out DIR]

Writes DIR/gains.yaml (the controller node's params file; its gains line is a
scenario's controller.gains), DIR/study.journal (the Optuna study, continued
by --resume), DIR/summary.json, heldout.json, scenarios.json, and the report
DIR/report.md with DIR/plots/*.png. --check-wall-clock runs gain sets on the
tuning's held-out conditions both offline and through the node set on the wall
clock and reports how well the tools' ranking predicts the wall clock's
(tuning/wall_clock.py). See docs/tuning-command.md.

Exit status: 0 on success, 2 on a bad tuning file or option (the message
names the field).
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
import time
from pathlib import Path
from typing import Any

from iqv_metrics.evaluation.cli_options import add_cluster_options, check_cluster_options, exit_code
from iqv_metrics.tuning import gains_file as tuning_gains_file
from iqv_metrics.tuning import objective as tuning_objective
from iqv_metrics.tuning import spec as tuning_spec
from iqv_metrics.tuning import study as tuning_study
from iqv_metrics.tuning.bounds import tuning_bound_warnings
from iqv_metrics.tuning.stability import trial_modes


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="iqv-tune", description="Tune controller gains with Optuna over a campaign.")
    p.add_argument("tuning", nargs="?", help="tuning YAML (a path, or a name in config/tuning)")
    p.add_argument("--trials", type=int, help="complete trials to reach (default: the file's search.trials)")
    add_cluster_options(p)
    p.add_argument("--out", help="output directory (default out/tuning/<name>); with --compare, the Markdown file")
    p.add_argument("--resume", action="store_true", help="continue the study in DIR")
    p.add_argument("--compare", nargs=2, metavar="DIR", help="paired held-out comparison of two tuning directories")
    p.add_argument(
        "--check-wall-clock",
        nargs="+",
        metavar="GAINS",
        help="gains files to score offline and through the node set on the wall clock (rank correlation)",
    )
    p.add_argument("--check-runs", type=int, default=3, help="--check-wall-clock: held-out runs per gain set (3)")
    p.add_argument("--check-duration", type=float, help="--check-wall-clock: run length (s; default: the campaign's)")
    p.add_argument("--check-runs-dir", help="--check-wall-clock: where the runs go (default out/wall_clock/<name>)")
    return p


def check(args: argparse.Namespace) -> Path:
    """--check-wall-clock: the tools' ranking of gain sets against the node set's on the wall clock."""
    from iqv_metrics.tuning import wall_clock, wall_clock_report
    from iqv_metrics.tuning.ranking import RankAgreement

    spec = tuning_spec.load_tuning(args.tuning)
    out = Path(args.out) if args.out else Path("out") / "tuning" / f"{spec.name}_wall_clock"
    runs_dir = Path(args.check_runs_dir) if args.check_runs_dir else None

    def progress(line: str) -> None:
        print(f"iqv-tune: {line}", file=sys.stderr, flush=True)

    result = wall_clock.check_wall_clock(
        spec, args.check_wall_clock, args.check_runs, args.check_duration, runs_dir, progress
    )
    parts = ["iqv-tune", str(args.tuning), "--check-wall-clock", *args.check_wall_clock]
    parts += ["--check-runs", str(args.check_runs), "--out", str(out)]
    if args.check_duration is not None:
        parts += ["--check-duration", f"{args.check_duration:g}"]
    report = wall_clock_report.write(result, out, " ".join(parts))
    for key, label in wall_clock_report.AGREEMENT_LABELS.items():
        a = result["agreement"][key]
        text = "not enough scored gain sets" if a is None else RankAgreement(**a).describe()
        print(f"{label}: {text}")
    print(f"report: {report}")
    return out


def _command(args: argparse.Namespace, out: Path) -> str:
    parts = ["iqv-tune", str(args.tuning), "--out", str(out)]
    if args.trials is not None:
        parts += ["--trials", str(args.trials)]
    return " ".join(parts)


def summarise(
    spec: tuning_spec.TuningSpec,
    study: Any,
    run: tuning_study.StudyRun,
    held: dict[str, list[dict[str, Any]]],
    workers: str,
    command: str,
    out_dir: Path,
) -> dict[str, Any]:
    trials = list(tuning_study.iter_trials(study))
    baseline_value = None
    if (
        spec.start_from_baseline
        and trials
        and trials[0].number == 0
        and all(trials[0].params.get(g.name) == spec.baseline.get(g.name) for g in spec.space)
    ):
        baseline_value = float(trials[0].value)
    best = study.best_trial
    train = tuning_spec.run_set(spec.train)
    incumbents, best_so_far = [], math.inf
    for t in trials:  # each trial that improved on the best before it, with its slowest mode
        if t.value < best_so_far:
            best_so_far = t.value
            incumbents.append(
                {
                    "trial": t.number,
                    "objective": float(t.value),
                    "unguarded_objective": t.user_attrs.get("unguarded_objective"),
                    "slowest_mode": t.user_attrs.get("slowest_mode"),
                }
            )
    seconds, ran = run.seconds, run.ran
    previous = out_dir / "summary.json"
    if previous.is_file():  # a resumed study: the search time of the earlier invocations counts too
        try:
            old = json.loads(previous.read_text(encoding="utf-8"))
            seconds += float(old["search_seconds"])
            ran += int(old["trials_ran"])
        except (ValueError, KeyError):
            pass
    return {
        "name": spec.name,
        "description": spec.description,
        "controller_type": spec.controller_type,
        "vessel": Path(spec.vessel_file).name,
        "command": command,
        "sampler": spec.sampler,
        "seed": spec.seed,
        "trials": len(trials),
        "batch": spec.batch,
        "runs_per_trial": spec.train.total,
        "train_duration": float(spec.base["duration"]),
        "train_campaign": spec.train.path.name,
        "train_seed": spec.train.seed,
        "heldout_campaign_file": spec.heldout.path.name,
        "heldout_seed": spec.heldout.seed,
        "heldout_runs": spec.heldout.total,
        "objective": {
            "rms_weight": spec.objective.rms_weight,
            "miac_weight": spec.objective.miac_weight,
            "above_limit_weight": spec.objective.above_limit_weight,
            "diverged_penalty": spec.objective.diverged_penalty,
            "percentile": spec.objective.percentile,
            "after": spec.objective.after,
            "saturated_weight": spec.objective.saturated_weight,
        },
        "objective_text": spec.objective.describe(),
        "space": [{"name": g.name, "low": g.low, "high": g.high, "log": g.log} for g in spec.space],
        "fixed": spec.fixed,
        "paper_gains": spec.baseline,
        "tuned_gains": run.best_gains,
        "best_trial": best.number,
        "best_slowest_mode": best.user_attrs.get("slowest_mode"),
        "bound_warnings": {
            "tuned": tuning_bound_warnings(spec, train, run.best_gains),
            "paper": tuning_bound_warnings(spec, train, spec.baseline),
        },
        "stability": spec.stability.as_dict(),
        "stability_text": spec.stability.describe(),
        "incumbents": incumbents,
        "modes": {  # the linearised loops of both gain sets: the nominal model and each training draw
            label: [m.as_dict() for m in trial_modes(train, spec.controller_block(g), spec.stability)]
            for label, g in (("paper", spec.baseline), ("tuned", run.best_gains))
        },
        "best_train_objective": float(best.value),
        "baseline_train_objective": baseline_value,
        "heldout_objective": {k: spec.objective.aggregate([r["cost"] for r in v]) for k, v in held.items()},
        "heldout_diverged": {k: sum(r["diverged"] for r in v) for k, v in held.items()},
        "search_seconds": seconds,
        "trials_ran": ran,
        "trials_per_second": ran / seconds if seconds > 0 else float("nan"),
        "workers": workers,
    }


def tune(args: argparse.Namespace) -> Path:
    spec = tuning_spec.load_tuning(args.tuning)
    if args.trials is not None and not 1 <= args.trials <= tuning_spec.MAX_TRIALS:
        raise ValueError(f"--trials: expected an integer in [1, {tuning_spec.MAX_TRIALS}], got {args.trials}")
    workers = check_cluster_options(args)
    out = Path(args.out) if args.out else Path("out") / "tuning" / spec.name
    with tuning_objective.Evaluator(args.workers, args.scheduler) as evaluator:
        run = tuning_study.optimise(spec, out, evaluator, trials=args.trials, resume=args.resume)
        gains = {"paper": spec.baseline, "tuned": run.best_gains}
        started = time.perf_counter()
        print(f"iqv-tune: held-out check: {spec.heldout.total} runs x 2 gain sets ...", file=sys.stderr, flush=True)
        held = tuning_study.evaluate_heldout(spec, evaluator, gains)
        print(f"iqv-tune: held-out check done in {time.perf_counter() - started:.1f} s", file=sys.stderr, flush=True)
    scen = tuning_study.evaluate_scenarios(spec, gains)
    study = tuning_study.load_study(out, spec.name)
    summary = summarise(spec, study, run, held, workers, _command(args, out), out)
    header = [
        f"iqv-tune {spec.name}: {spec.controller_type.upper()} gains for {summary['vessel']}"
        f" (W = {spec.options.get('W')}),"
        f" trial {summary['best_trial']} of {summary['trials']}",
        f"held-out objective {summary['heldout_objective']['tuned']:.6g} (paper's gains "
        f"{summary['heldout_objective']['paper']:.6g}); {spec.objective.describe()}",
    ]
    (out / "gains.yaml").write_text(tuning_gains_file.gains_file_text(spec, run.best_gains, header), encoding="utf-8")
    tuning_study.write_json(out / "heldout.json", held)
    tuning_study.write_json(out / "scenarios.json", scen)
    tuning_study.write_json(out / "summary.json", summary)
    from iqv_metrics.tuning.report import write_report

    report = write_report(out)
    if run.ran and run.seconds > 0:
        now = f"{run.ran} run now in {run.seconds:.1f} s, {run.ran / run.seconds:.3g} trials/s"
    else:
        now = "none left to run: the journal held them all"
    print(f"{spec.name}: {summary['trials']} trials ({now})")
    label = tuning_gains_file.baseline_label(spec.controller_type, spec.baseline)
    print(
        f"held-out objective: {label.removeprefix('the ')} {summary['heldout_objective']['paper']:.5g},"
        f" tuned {summary['heldout_objective']['tuned']:.5g}"
        f" (diverged {summary['heldout_diverged']['paper']} vs {summary['heldout_diverged']['tuned']}"
        f" of {spec.heldout.total})"
    )
    print(f"gains: {out / 'gains.yaml'}")
    print(f"report: {report}")
    for text in summary["bound_warnings"]["tuned"]:
        print(f"iqv-tune: warning: tuned gains break a documented bound: {text}", file=sys.stderr)
    return out


def interrupted_line(args: argparse.Namespace) -> str:
    """What a Ctrl-C left: the trials the journal keeps and the command that continues the study."""
    spec = tuning_spec.load_tuning(args.tuning)
    out = Path(args.out) if args.out else Path("out") / "tuning" / spec.name
    try:
        kept = len(
            [t for t in tuning_study.iter_trials(tuning_study.load_study(out, spec.name)) if t.value is not None]
        )
    except Exception:  # no journal yet, or one being written as the signal came: the count is informative
        kept = 0
    options = "".join(f" {flag} {value}" for flag, value in (("--out", out), ("--trials", args.trials)) if value)
    where = f" --scheduler {args.scheduler}" if args.scheduler else f" --workers {args.workers}"
    return (
        f"iqv-tune: interrupted: {kept} finished trials kept in {out / tuning_spec.STUDY_FILE}; continue with: "
        f"iqv-tune {args.tuning}{options}{where} --resume"
    )


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    # a shell starting this in the background hands SIGINT over ignored: take Ctrl-C (and SIGINT) back
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        if args.compare:
            if args.tuning is not None:
                raise ValueError("--compare: takes two tuning directories and no tuning file")
            from iqv_metrics.tuning.report import compare_heldout

            text = compare_heldout(Path(args.compare[0]), Path(args.compare[1]))
            if args.out:
                Path(args.out).write_text(text, encoding="utf-8")
            else:
                sys.stdout.write(text)
            return 0
        if args.tuning is None:
            raise ValueError("TUNING: a tuning file is required (or --compare DIR_A DIR_B)")
        if args.check_wall_clock:
            check(args)
            return 0
        try:
            tune(args)
        except KeyboardInterrupt:
            print(interrupted_line(args), file=sys.stderr)
            return 130
    except (ValueError, FileNotFoundError) as exc:
        print(f"iqv-tune: error: {exc}", file=sys.stderr)
        return 2
    return 0


def command() -> int:
    """The iqv-tune program (its entry point): main() on the command line, then a quick exit."""
    return exit_code(main())


if __name__ == "__main__":
    sys.exit(command())
