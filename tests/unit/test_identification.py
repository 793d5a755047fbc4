"""iqv-identify's fit, its pieces and its command line, against the model's own equations and known truths.

The truths are vessels built here from perturbed Kambara parameters (the project ships none of
them); the recordings are open-loop manoeuvres on the simulated plant (rk3 at 10 ms, a finer
integrator than the fit's rk4 at the sample period), with and without measurement noise.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from iqv_controller.manoeuvres import (
    PROGRAMMES,
    Manoeuvre,
    Programme,
    manoeuvre_from_dict,
    plan_from_config,
)
from iqv_metrics.identification import cli
from iqv_metrics.identification.data import lagged_input, load_record, record_from_arrays
from iqv_metrics.identification.fit import FitOptions, identify, regressors
from iqv_metrics.identification.record import SensorModel, run_manoeuvres, write_recording
from iqv_metrics.identification.thrust import delivered_forces, delivered_wrench
from iqv_metrics.identification.validate import validate
from iqv_vessel_sim.model import PACKED_KEYS, Thruster, VesselParams, body_acceleration, load_vessel

ROOT = Path(__file__).resolve().parents[2]
KAMBARA = load_vessel(ROOT / "config" / "vessels" / "kambara.yaml")
DOMINANT = ("m11", "m22", "m33", "X_u", "Y_v", "N_r")
#: the quadratic and cross-drag terms, held at the truth in the fast fits (the full tier fits all 18)
HELD = (
    "X_abs_u_u",
    "Y_abs_v_v",
    "Y_abs_r_v",
    "Y_abs_v_r",
    "Y_abs_r_r",
    "N_abs_v_v",
    "N_abs_r_v",
    "N_abs_v_r",
    "N_abs_r_r",
)
FAST_PLAN = (
    Manoeuvre("speed_steps", duration=30.0, surge=0.9, period=5.0),
    Manoeuvre("turning_circle", duration=40.0, surge=0.7, yaw=0.9, period=5.0),
    Manoeuvre("prbs", duration=60.0, surge=0.9, yaw=0.9, period=3.0, seed=4),
)


def perturbed(seed: int, spread: float = 0.2) -> VesselParams:
    """Kambara with every inertia and damping parameter times a factor in [1 - spread, 1 + spread]."""
    rng = np.random.default_rng(seed)
    values = {k: getattr(KAMBARA, k) * float(rng.uniform(1.0 - spread, 1.0 + spread)) for k in PACKED_KEYS}
    return replace(KAMBARA, name=f"perturbed_{seed}", **values)


def record_of(vessel: VesselParams, plan, sensors: SensorModel | None = None, period: float = 0.1):
    run = run_manoeuvres(vessel, Programme(plan, vessel.limits), sample_period=period, sensors=sensors)
    return run, record_from_arrays("sim", run.t, run.eta, run.nu, run.t, run.tau)


def test_regressors_are_the_model_equations():
    """A theta = (tau_u, 0, tau_r) for nu' from the model's body_acceleration at random states."""
    rng = np.random.default_rng(0)
    vessel = perturbed(1)
    nu = rng.uniform(-1.0, 1.0, (50, 3))
    tau = rng.uniform(-100.0, 100.0, (50, 2))
    nu_dot = np.array([body_acceleration(vessel, *n, t[0], 0.0, t[1]) for n, t in zip(nu, tau, strict=True)])
    theta = np.array(vessel.packed)
    a_s, a_w, a_y = regressors(nu, nu_dot)
    np.testing.assert_allclose(a_s @ theta, tau[:, 0], atol=1e-9)
    np.testing.assert_allclose(a_w @ theta, 0.0, atol=1e-9)
    np.testing.assert_allclose(a_y @ theta, tau[:, 1], atol=1e-9)


def test_lagged_input_is_the_mean_of_the_exact_lag():
    """A held step through T f' = c - f: the mean over [t_k, t_k+1) of 1 - exp(-t/T), by quadrature."""
    dt, T = 0.05, 0.3
    tau = np.ones((40, 2)) * (10.0, -2.0)
    got = lagged_input(tau, dt, T)
    for k in (0, 1, 7, 39):
        s = np.linspace(k * dt, (k + 1) * dt, 2001)
        mean = np.trapezoid(1.0 - np.exp(-s / T), s) / dt
        np.testing.assert_allclose(got[k], (10.0 * mean, -2.0 * mean), rtol=1e-6)
    assert lagged_input(tau, dt, 0.0) is tau


def test_programmes_stay_inside_the_limits_box():
    lim = KAMBARA.limits
    for name in PROGRAMMES:
        prog = Programme([Manoeuvre(name, duration=60.0, surge=1.0, yaw=1.0, period=4.0)], lim)
        w = np.array([prog.wrench(t, 0.3 * math.sin(0.2 * t)) for t in np.arange(0.0, 60.0, 0.05)])
        assert np.all(np.abs(w[:, 0]) <= lim.tau_u_max) and np.all(np.abs(w[:, 1]) <= lim.tau_r_max)
        assert np.any(w != 0.0), name
    assert prog.wrench(61.0, 0.0) == (0.0, 0.0)  # after the plan: no thrust


def test_speed_steps_zigzag_and_prbs_do_what_they_say():
    lim = KAMBARA.limits
    steps = Programme([Manoeuvre("speed_steps", surge=0.5, period=10.0)], lim)
    assert [steps.wrench(t, 0.0)[0] for t in (5.0, 15.0, 35.0, 55.0)] == [
        pytest.approx(0.5 * lim.tau_u_max * f) for f in (0.25, 0.5, 1.0, 0.0)
    ]
    zig = Programme([Manoeuvre("zigzag", yaw=0.5, angle=20.0)], lim)
    assert zig.wrench(0.0, 1.0)[1] > 0.0  # starts turning to starboard from psi0 = 1 rad
    assert zig.wrench(1.0, 1.0 + math.radians(19.0))[1] > 0.0
    assert zig.wrench(2.0, 1.0 + math.radians(21.0))[1] < 0.0  # past +20 deg: reversed
    assert zig.wrench(3.0, 1.0)[1] < 0.0  # held until -20 deg
    assert zig.wrench(4.0, 1.0 - math.radians(21.0))[1] > 0.0
    a = [Programme([Manoeuvre("prbs", seed=3)], lim).wrench(t, 0.0) for t in range(0, 60, 2)]
    b = [Programme([Manoeuvre("prbs", seed=3)], lim).wrench(t, 0.0) for t in range(0, 60, 2)]
    c = [Programme([Manoeuvre("prbs", seed=4)], lim).wrench(t, 0.0) for t in range(0, 60, 2)]
    assert a == b and a != c


def test_manoeuvre_config_errors_name_the_field():
    with pytest.raises(ValueError, match=r"m\[0\]\.programme"):
        plan_from_config([{"programme": "spiral"}], "m")
    with pytest.raises(ValueError, match=r"surge"):
        manoeuvre_from_dict({"programme": "prbs", "surge": 1.5})
    with pytest.raises(ValueError, match=r"wobble"):
        manoeuvre_from_dict({"programme": "prbs", "wobble": 1})
    assert plan_from_config("zigzag")[0].programme == "zigzag"


# the noisy fit takes ~15 s: the long tier; the noise-free one, the default tier's sibling, checks the same fit
@pytest.mark.parametrize(
    "noisy", [pytest.param(False, id="noise-free"), pytest.param(True, id="noisy", marks=pytest.mark.full)]
)
def test_fit_recovers_the_dominant_parameters(noisy):
    """Within 10 % of the truth, from 130 s of manoeuvres at 10 Hz (0.3 m, 0.5 deg, 0.05 m/s, 0.01 rad/s noise)."""
    truth = perturbed(7)
    sensors = SensorModel(0.3, math.radians(0.5), 0.05, 0.01, seed=2) if noisy else None
    _, rec = record_of(truth, FAST_PLAN, sensors)
    prior = {k: getattr(KAMBARA, k) for k in PACKED_KEYS}
    res = identify([rec], prior, FitOptions(), fixed={k: getattr(truth, k) for k in HELD})
    for k in DOMINANT:
        assert res.theta[k] == pytest.approx(getattr(truth, k), rel=0.10 if noisy else 0.01), k
        assert abs(res.theta[k] - getattr(truth, k)) < res.ci95[k] * (3.0 if noisy else 1e9), k
        assert res.identifiable[k], k
    if not noisy:  # exact data: every other fitted parameter to 5 % (the start velocities are smoothed)
        for k in PACKED_KEYS:
            if res.identifiable[k] and k not in HELD:
                assert res.theta[k] == pytest.approx(getattr(truth, k), rel=0.05), k
    else:  # the intervals widen with noise and stay a few percent
        assert all(res.ci95[k] < 0.05 * abs(res.theta[k]) for k in DOMINANT)


def test_a_parameter_without_excitation_is_kept_at_the_prior():
    """Speed steps alone never turn the boat: sway and yaw parameters are not identifiable, surge ones are."""
    truth = perturbed(8)
    _, rec = record_of(truth, (Manoeuvre("speed_steps", duration=60.0, surge=1.0, period=10.0),), period=0.1)
    prior = {k: getattr(KAMBARA, k) for k in PACKED_KEYS}
    res = identify([rec], prior, FitOptions(horizon=6.0))
    assert res.identifiable["m11"] and res.identifiable["X_u"] and res.identifiable["X_abs_u_u"]
    assert res.theta["m11"] == pytest.approx(truth.m11, rel=0.01)
    for k in ("m33", "N_r", "Y_v"):
        assert not res.identifiable[k], k
        assert res.theta[k] == prior[k] and res.fixed_from[k] == "prior"
        assert any(m.startswith(f"{k}: not identifiable") for m in res.messages)


def test_validation_error_is_metres_of_the_open_loop_track():
    """The truth itself validates to centimetres on noise-free data; a 20 % wrong model drifts by metres."""
    truth = perturbed(9)
    _, rec = record_of(truth, FAST_PLAN)
    _, held = rec.split(0.3)
    assert held is not None and held.t[-1] - held.t[0] == pytest.approx(39.0, abs=0.2)
    exact = validate(truth, held)
    assert exact.position_rms < 0.05 and exact.velocity_rms[0] < 5e-3
    wrong = validate(truth.scaled(1.2), held)
    assert wrong.position_rms > 0.5 and wrong.position_final > exact.position_final


@pytest.mark.full  # ~2 s; the fit's tests stay in the default tier
def test_the_command_line_writes_a_loadable_vessel_file(tmp_path, capsys):
    """Record -> MCAP (the project's writer and reader) -> iqv-identify -> a vessel file load_vessel reads."""
    truth = perturbed(11)
    plan = (FAST_PLAN[0], replace(FAST_PLAN[2], duration=50.0))  # 80 s: the command line, not the fit, is tested
    run = run_manoeuvres(truth, Programme(plan, truth.limits), sample_period=0.1)
    write_recording(tmp_path / "run.mcap", run)
    rec = load_record(tmp_path / "run.mcap")
    np.testing.assert_allclose(rec.nu, run.nu, atol=1e-9)  # ENU on the wire, NED/FRD back
    np.testing.assert_allclose(rec.tau, run.tau, atol=1e-9)
    out = tmp_path / "my_boat.yaml"
    fixes = [f"--fix={k}={getattr(truth, k)}" for k in HELD]
    argv = [str(tmp_path / "run.mcap"), "--out", str(out), "--prior", "kambara.yaml"]
    code = cli.main(argv + ["--report", str(tmp_path / "rep"), *fixes])
    assert code == 0, capsys.readouterr().err
    boat = load_vessel(out)
    assert boat.name == "my_boat" and boat.limits == KAMBARA.limits
    for k in DOMINANT:
        assert getattr(boat, k) == pytest.approx(getattr(truth, k), rel=0.01), k
    text = capsys.readouterr().out
    assert "held-out run.mcap" in text and "(prior: " in text
    assert (tmp_path / "rep" / "report.md").read_text().count("| identified |") >= len(DOMINANT)
    assert (tmp_path / "rep" / "validation_0.png").stat().st_size > 1000


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["missing.mcap"], "missing.mcap: no such recording"),
        (["RUN", "--prior", "no_such_boat.yaml"], "--prior"),
        (["RUN", "--fix", "m99=1"], "--fix m99=1"),
        (["NOTMCAP"], "not a readable recording"),
    ],
)
def test_bad_input_exits_2_naming_it(tmp_path, capsys, extra, needle):
    truth = perturbed(12)
    run = run_manoeuvres(truth, Programme([Manoeuvre("prbs", duration=10.0)], truth.limits), sample_period=0.1)
    write_recording(tmp_path / "run.mcap", run)
    (tmp_path / "bad.mcap").write_bytes(b"not an mcap file at all")
    argv = [
        str(tmp_path / "run.mcap") if a == "RUN" else str(tmp_path / "bad.mcap") if a == "NOTMCAP" else a for a in extra
    ]
    assert cli.main(argv + ["--out", str(tmp_path / "o.yaml")]) == 2
    assert needle in capsys.readouterr().err
    assert not (tmp_path / "o.yaml").exists()


def test_iqv_manoeuvre_records_a_plan(tmp_path, capsys):
    plan = tmp_path / "plan.yaml"
    plan.write_text("manoeuvres:\n  - {programme: turning_circle, duration: 20, period: 5}\n")
    out = tmp_path / "m.mcap"
    code = cli.manoeuvre_main(["kambara.yaml", "--out", str(out), "--plan", str(plan), "--velocity-noise", "0.05"])
    assert code == 0, capsys.readouterr().err
    rec = load_record(out)
    assert rec.t[-1] == pytest.approx(20.0) and rec.dt == pytest.approx(0.05)
    assert rec.tau[-2, 1] == pytest.approx(-0.6 * KAMBARA.limits.tau_r_max)  # the second half turns to port
    assert cli.manoeuvre_main(["kambara.yaml", "--out", str(out)]) == 2  # exists
    assert "exists" in capsys.readouterr().err
    plan.write_text("manoeuvres: [{programme: loop}]\n")
    assert cli.manoeuvre_main(["kambara.yaml", "--out", str(tmp_path / "n.mcap"), "--plan", str(plan)]) == 2
    assert "manoeuvres[0].programme" in capsys.readouterr().err


# ---------------------------------------------------------------------------
# From the per-thruster commands, through the thruster model
# ---------------------------------------------------------------------------
#: two stern propellers with different lags: each thruster's own lag must be in the rebuilt wrench
LAYOUT = (
    Thruster("port", -0.6, -0.3, 0.0, 120.0, 120.0, 0.3),
    Thruster("starboard", -0.6, 0.3, 0.0, 120.0, 100.0, 0.15),
)


def test_delivered_force_is_the_mean_of_the_lagged_held_commands():
    """Commands off the grid, one beyond the thruster's range: against an Euler integration of T f' = c - f."""
    th = LAYOUT[0]
    times, cmds = np.array([0.03, 0.47, 0.61]), np.array([50.0, 500.0, -20.0])  # 500 N: clipped to 120 N
    grid = np.arange(0.0, 1.01, 0.1)
    got = delivered_forces(th, grid, times, cmds)
    h = 1e-5
    ts = np.arange(0.0, 1.0, h)
    c = np.where(ts < 0.03, 0.0, np.where(ts < 0.47, 50.0, np.where(ts < 0.61, 120.0, -20.0)))
    f = np.zeros_like(ts)
    for i in range(1, len(ts)):
        f[i] = f[i - 1] + h * (c[i - 1] - f[i - 1]) / th.time_constant
    want = [f[(ts >= a) & (ts < b)].mean() for a, b in zip(grid[:-1], grid[1:], strict=True)]
    np.testing.assert_allclose(got[:-1], want, atol=0.02)
    # through the geometry: surge the sum, yaw the lever arms (FRD: the port thruster turns to starboard)
    w = delivered_wrench(LAYOUT, grid, [times, times], [cmds, cmds])
    f2 = delivered_forces(LAYOUT[1], grid, times, cmds)
    np.testing.assert_allclose(w[:, 0], got + f2)
    np.testing.assert_allclose(w[:, 1], 0.3 * got - 0.3 * f2)


@pytest.mark.full  # ~15 s (the fit); its default-tier siblings: the delivered wrench and the recording's errors
def test_fit_from_the_per_thruster_commands_recovers_the_dominant_parameters(tmp_path):
    """A boat driven through its thrusters (the simulator's allocation, per-thruster lag and a 10 N dead zone),
    recorded with the commands and no wrench: rebuilt through the same model, the dominant parameters within 10 %."""
    truth = replace(perturbed(7), thrusters=LAYOUT)
    sensors = SensorModel(0.3, math.radians(0.5), 0.05, 0.01, seed=2)
    plan = Programme(FAST_PLAN, truth.limits)
    run = run_manoeuvres(truth, plan, sample_period=0.1, sensors=sensors, thrusters=True, deadband=10.0)
    assert run.thrust is not None and run.thruster_names == ("port", "starboard")
    assert np.mean((np.abs(run.thrust) > 0.0) & (np.abs(run.thrust) < 10.0)) > 0.02  # the dead zone acts
    write_recording(tmp_path / "run.mcap", run, wrench=False)
    rec = load_record(tmp_path / "run.mcap", thrusters=LAYOUT, deadband=10.0)
    assert rec.delivered and len(rec) == len(run.t) - 1  # the first command came 2 us after the first odometry
    prior = {k: getattr(KAMBARA, k) for k in PACKED_KEYS}
    fixed = {k: getattr(truth, k) for k in HELD}
    res = identify([rec], prior, FitOptions(input_lag=0.5), fixed=fixed)  # a delivered wrench takes no input lag
    errors = {k: res.theta[k] / getattr(truth, k) - 1.0 for k in DOMINANT}
    print("per-thruster fit, error %: " + ", ".join(f"{k} {100 * e:+.2f}" for k, e in errors.items()))
    for k in DOMINANT:
        assert abs(errors[k]) < 0.10, (k, errors[k])
        assert res.identifiable[k], k


def test_per_thruster_recording_errors_name_what_is_expected(tmp_path, capsys):
    truth = replace(perturbed(12), thrusters=LAYOUT)
    plan = Programme([Manoeuvre("prbs", duration=10.0)], truth.limits)
    run = run_manoeuvres(truth, plan, sample_period=0.1, thrusters=True)
    write_recording(tmp_path / "cmds.mcap", run, wrench=False)
    write_recording(tmp_path / "wrench.mcap", run_manoeuvres(truth, plan, sample_period=0.1))
    layout = tmp_path / "boat.yaml"
    layout.write_text(yaml.safe_dump(truth.to_dict(), sort_keys=False))
    other = tmp_path / "other.yaml"
    renamed = replace(truth, thrusters=(LAYOUT[0], replace(LAYOUT[1], name="stbd")))
    other.write_text(yaml.safe_dump(renamed.to_dict(), sort_keys=False))
    cases = [
        (["cmds.mcap"], "it has /thrusters/port/cmd, /thrusters/starboard/cmd: --thrusters VESSEL"),
        (["wrench.mcap", "--thrusters", "boat.yaml"], "no per-thruster command topics; expected thrusters/port/cmd"),
        (["cmds.mcap", "--thrusters", "other.yaml"], "(missing thrusters/stbd/cmd)"),
        (["cmds.mcap", "--thrusters", "kambara.yaml"], "--thrusters kambara.yaml: the vessel file has no thrusters"),
        (["cmds.mcap", "--thrusters", "missing.yaml"], "--thrusters: "),
        (["cmds.mcap", "--thrusters", "boat.yaml", "--input-lag", "0.1"], "--input-lag: not with --thrusters"),
        (["wrench.mcap", "--thruster-deadband", "5"], "--thruster-deadband: only with --thrusters"),
    ]
    for args, needle in cases:
        argv = [str(tmp_path / a) if a.endswith((".mcap", "boat.yaml", "other.yaml")) else a for a in args]
        assert cli.main(argv + ["--out", str(tmp_path / "o.yaml")]) == 2, args
        err = capsys.readouterr().err
        assert needle in err, (args, err)
    assert not (tmp_path / "o.yaml").exists()


def test_iqv_manoeuvre_through_the_thrusters_records_their_commands(tmp_path, capsys):
    plan = tmp_path / "plan.yaml"
    plan.write_text("manoeuvres:\n  - {programme: prbs, duration: 10, period: 2}\n")
    out = tmp_path / "t.mcap"
    argv = ["catamaran_usv.yaml", "--out", str(out), "--plan", str(plan)]
    assert cli.manoeuvre_main([*argv, "--thrusters"]) == 0, capsys.readouterr().err
    cat = load_vessel(ROOT / "config" / "vessels" / "catamaran_usv.yaml")
    rebuilt, applied = load_record(out, thrusters=cat.thrusters), load_record(out)
    assert rebuilt.delivered and not applied.delivered
    # the allocated commands give the recorded wrench_applied; through the thrusters' 0.2 s lag it lags behind
    no_lag = load_record(out, thrusters=tuple(replace(t, time_constant=0.0) for t in cat.thrusters))
    # (each command lands 2 us after its odometry: the step before keeps 2 us of the previous one, 4e-5 of it)
    np.testing.assert_allclose(no_lag.tau[:-1], applied.tau[1:-1], atol=0.01)
    assert np.max(np.abs(rebuilt.tau - no_lag.tau)) > 1.0
    assert cli.manoeuvre_main(["kambara.yaml", "--out", str(tmp_path / "k.mcap"), "--thrusters"]) == 2
    assert "--thrusters: kambara.yaml has no thrusters block" in capsys.readouterr().err
    assert cli.manoeuvre_main([*argv[:2], str(tmp_path / "l.mcap"), "--thrusters", "--lag", "0.1"]) == 2
    assert "--lag: not with --thrusters" in capsys.readouterr().err
