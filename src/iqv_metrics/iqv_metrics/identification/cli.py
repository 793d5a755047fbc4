"""iqv-identify: a vessel file fitted to recordings; iqv-manoeuvre: manoeuvres recorded on the simulated plant.

    iqv-identify RUN.mcap [MORE.mcap] --out my_boat.yaml [--prior VESSEL] [--thrusters VESSEL] [--holdout 0.3]
                 [--report DIR]
    iqv-manoeuvre VESSEL --out run.mcap [--plan PLAN.yaml] [--lag 0.1 | --thrusters] [--noise ...]

Exit codes: 0 done, 2 bad input (the message names the file or option and what was expected).
docs/identification.md tells the method, docs/from-your-boat.md the workflow.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from iqv_controller.manoeuvres import DEFAULT_PLAN, Programme, plan_from_file
from iqv_metrics.identification.data import Record, load_record
from iqv_metrics.identification.fit import FitOptions, identify
from iqv_metrics.identification.record import SensorModel, run_manoeuvres, write_recording
from iqv_metrics.identification.report import write_report
from iqv_metrics.identification.validate import validate
from iqv_metrics.identification.vessel_file import identified_vessel, vessel_yaml
from iqv_vessel_sim.model import PACKED_KEYS, VesselParams
from iqv_vessel_sim.validation import require_number
from iqv_vessel_sim.vessel_setup import vessel_setup


def _fraction(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number in [0, 0.9], got {text!r}") from None
    if not 0.0 <= value <= 0.9:
        raise argparse.ArgumentTypeError(f"expected a number in [0, 0.9], got {value:g}")
    return value


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seconds (a number >= 0), got {text!r}") from None
    if not value >= 0.0:
        raise argparse.ArgumentTypeError(f"expected seconds >= 0, got {value:g}")
    return value


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="iqv-identify", description="Fit the 3-DOF model's inertia and damping to recorded odometry and wrench."
    )
    p.add_argument("recordings", nargs="+", help="MCAP recordings with odom and wrench_applied (or wrench_cmd)")
    p.add_argument("--out", required=True, help="the vessel file to write (YAML, config/vessels layout)")
    p.add_argument("--prior", help="a vessel file: values for what the data cannot identify, limits, thrusters")
    p.add_argument("--name", help="the vessel's name (default: the --out file's stem)")
    p.add_argument(
        "--holdout", type=_fraction, default=0.3, help="the end fraction of each recording kept for validation"
    )
    p.add_argument("--report", help="a directory for report.md, summary.json and the plots")
    p.add_argument("--latency", type=_seconds, default=0.0, help="s the odometry is stamped late (moved back)")
    p.add_argument(
        "--input-lag",
        type=_seconds,
        default=None,
        help="s, first-order lag between the recorded wrench and the thrust (default: the prior's thrusters' mean "
        "time constant, else 0)",
    )
    p.add_argument(
        "--thrusters",
        metavar="VESSEL",
        help="fit from the per-thruster commands thrusters/<name>/cmd instead of the recorded wrench: the wrench "
        "rebuilt through this vessel file's thruster layout (limits, lag, geometry)",
    )
    p.add_argument(
        "--thruster-deadband",
        type=_seconds,
        default=0.0,
        metavar="N",
        help="--thrusters: a command smaller than this gives no thrust (the thrusters' dead zone, N)",
    )
    p.add_argument("--horizon", type=float, default=FitOptions.horizon, help="s, simulation-error window")
    p.add_argument("--fix", action="append", default=[], metavar="KEY=VALUE", help="hold a parameter (repeatable)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    return p


def _prior(name: str | None, option: str = "--prior") -> VesselParams | None:
    if name is None:
        return None
    try:
        return vessel_setup(name, where=option).design
    except ValueError as exc:
        raise ValueError(f"{option}: {exc}") from None


def _layout(name: str | None, input_lag: float | None) -> VesselParams | None:
    """The --thrusters vessel file, which must hold a thruster layout."""
    vessel = _prior(name, "--thrusters")
    if vessel is None:
        return None
    if not vessel.thrusters:
        raise ValueError(
            f"--thrusters {name}: the vessel file has no thrusters block (expected the boat's layout: name, x, y, "
            "angle or axis, max_forward, max_reverse, time_constant per thruster; docs/real-vessel.md)"
        )
    if input_lag is not None:
        raise ValueError("--input-lag: not with --thrusters (each thruster's time_constant is its lag)")
    return vessel


def _fixed(items: list[str]) -> dict[str, float]:
    out = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or key not in PACKED_KEYS:
            raise ValueError(f"--fix {item}: expected KEY=VALUE with KEY one of {', '.join(PACKED_KEYS)}")
        try:
            out[key] = float(text)
        except ValueError:
            raise ValueError(f"--fix {key}: expected a number, got {text!r}") from None
    return out


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        out = Path(args.out)
        if out.exists() and not args.overwrite:
            raise ValueError(f"--out {out}: exists; choose another path or give --overwrite")
        if not out.parent.is_dir():
            raise ValueError(f"--out {out}: no directory {out.parent}")
        require_number(args.horizon, "--horizon", minimum=0.5)
        prior = _prior(args.prior)
        layout = _layout(args.thrusters, args.input_lag)
        fixed = _fixed(args.fix)
        lag = args.input_lag
        if lag is None:  # the prior's thrusters' mean time constant (not used on a delivered wrench)
            lags = [t.time_constant for t in prior.thrusters] if prior is not None and layout is None else []
            lag = sum(lags) / len(lags) if lags else 0.0
        thrusters = layout.thrusters if layout is not None else ()
        if args.thruster_deadband > 0.0 and not thrusters:
            raise ValueError("--thruster-deadband: only with --thrusters (it acts on the per-thruster commands)")
        where = f"--thrusters {args.thrusters}"
        records = [load_record(r, args.latency, thrusters, where, args.thruster_deadband) for r in args.recordings]
    except ValueError as exc:
        print(f"iqv-identify: error: {exc}", file=sys.stderr)
        return 2
    parts = [r.split(args.holdout) for r in records]
    fitted: list[Record] = [f for f, _ in parts]
    held = [h for _, h in parts if h is not None]
    opts = FitOptions(horizon=args.horizon, input_lag=lag)
    start = time.perf_counter()
    try:
        result = identify(fitted, {k: getattr(prior, k) for k in PACKED_KEYS} if prior else None, opts, fixed)
        name = args.name or out.stem
        vessel = identified_vessel(result, name, records, prior or layout)  # limits, layout: the prior's
    except ValueError as exc:
        print(f"iqv-identify: error: {exc}", file=sys.stderr)
        return 2
    text = vessel_yaml(vessel, result, [Path(r).name for r in args.recordings], args.prior or args.thrusters)
    out.write_text(text, encoding="utf-8")
    print(f"iqv-identify: {name} from {len(records)} recording(s), {time.perf_counter() - start:.1f} s -> {out}")
    for key in PACKED_KEYS:
        if result.identifiable[key]:
            print(f"  {key:10s} {result.theta[key]:12.5g}  +- {result.ci95[key]:.3g}")
        else:
            print(f"  {key:10s} {result.theta[key]:12.5g}  not identifiable ({result.fixed_from[key]} kept)")
    vals = [validate(vessel, h, lag) for h in held]
    prior_vals = [validate(prior, h, lag) for h in held] if prior else []
    for i, v in enumerate(vals):
        extra = f" (prior: {prior_vals[i].position_rms:.3g} m)" if prior_vals else ""
        print(
            f"  held-out {v.name}, {v.duration:.0f} s open loop: position RMS {v.position_rms:.3g} m, "
            f"final {v.position_final:.3g} m{extra}"
        )
    if args.report:
        page = write_report(Path(args.report), vessel, result, opts, fitted, vals, prior, prior_vals)
        print(f"  report: {page}")
    return 0


# ---------------------------------------------------------------------------
# iqv-manoeuvre
# ---------------------------------------------------------------------------
def build_manoeuvre_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="iqv-manoeuvre",
        description="Run open-loop manoeuvres on the simulated plant and record them (MCAP) as a boat's run.",
    )
    p.add_argument("vessel", help="the simulated vessel's file (a path, or a name in config/vessels)")
    p.add_argument("--out", required=True, help="the recording to write (.mcap)")
    p.add_argument("--plan", help="a YAML file with manoeuvres: [...] (default: every programme, 360 s)")
    p.add_argument("--sample-period", type=float, default=0.05, help="s between odometry samples and commands")
    p.add_argument("--lag", type=_seconds, default=0.0, help="s, first-order thrust lag of the plant")
    p.add_argument(
        "--thrusters",
        action="store_true",
        help="drive the plant through the vessel file's thrusters (allocation, each one's lag) and record each "
        "thruster's command on thrusters/<name>/cmd",
    )
    p.add_argument("--position-noise", type=_seconds, default=0.0, help="m, white noise on x and y")
    p.add_argument("--heading-noise", type=_seconds, default=0.0, help="deg, white noise on the heading")
    p.add_argument("--velocity-noise", type=_seconds, default=0.0, help="m/s, white noise on u and v")
    p.add_argument("--yaw-rate-noise", type=_seconds, default=0.0, help="rad/s, white noise on r")
    p.add_argument("--latency", type=_seconds, default=0.0, help="s the odometry is stamped late")
    p.add_argument("--seed", type=int, default=0, help="the noise's seed")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    return p


def manoeuvre_main(argv: list[str] | None = None) -> int:
    import math

    args = build_manoeuvre_parser().parse_args(argv)
    try:
        vessel = vessel_setup(args.vessel, where="VESSEL").design
        plan = plan_from_file(args.plan) if args.plan else DEFAULT_PLAN
        require_number(args.sample_period, "--sample-period", minimum=0.001, maximum=1.0)
        if args.thrusters and not vessel.thrusters:
            raise ValueError(f"--thrusters: {args.vessel} has no thrusters block (docs/real-vessel.md)")
        if args.thrusters and args.lag > 0.0:
            raise ValueError("--lag: not with --thrusters (each thruster's time_constant is its lag)")
        out = Path(args.out)
        if out.exists() and not args.overwrite:
            raise ValueError(f"--out {out}: exists; choose another path or give --overwrite")
    except ValueError as exc:
        print(f"iqv-manoeuvre: error: {exc}", file=sys.stderr)
        return 2
    sensors = SensorModel(
        position=args.position_noise,
        heading=math.radians(args.heading_noise),
        velocity=args.velocity_noise,
        yaw_rate=args.yaw_rate_noise,
        latency=args.latency,
        seed=args.seed,
    )
    programme = Programme(plan, vessel.limits)
    run = run_manoeuvres(
        vessel, programme, sample_period=args.sample_period, lag=args.lag, sensors=sensors, thrusters=args.thrusters
    )
    meta = {"vessel": vessel.name, "plan": repr([m.to_dict() for m in plan])}
    write_recording(out, run, metadata=meta, overwrite=args.overwrite)
    print(f"iqv-manoeuvre: {vessel.name}, {programme.duration:.0f} s of {len(plan)} manoeuvre(s) -> {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
