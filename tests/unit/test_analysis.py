"""iqv-analyze: the linearised closed loop against the engine, closed forms and the paper's set-ups."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from iqv_metrics.analysis.cli import main as analyze_main
from iqv_metrics.analysis.linearize import Analysis, analyze, jacobian, modes_of
from iqv_metrics.analysis.step_map import AnalysisError, EngineStep, PathFrame, relative_map, straight_path_variant
from iqv_metrics.analysis.sweep import parse_sweep, sweep
from iqv_metrics.offline.engine import run
from iqv_metrics.scenario import Scenario, load_scenario, load_scenario_dict, scenario_from_dict

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "config" / "scenarios"


def _scenario(name: str, sets: list[str] | None = None) -> Scenario:
    return load_scenario(SCENARIOS / name, sets or [])


# -- the step map is the engine's --------------------------------------------------------------------


@pytest.mark.parametrize(
    "name,sets",
    [
        ("sirene_linear_const.yaml", ["duration=6"]),
        ("sirene_linear_var.yaml", ["duration=6", "coupling=continuous"]),
        ("kambara_cycloid_const.yaml", ["duration=6", "controller.error_rotation=heading_degrees"]),
        ("catamaran_circle.yaml", ["duration=6", "plant_thrusters=true"]),
        ("cl_sirene_linear_current.yaml", ["duration=6"]),
    ],
)
def test_step_map_reproduces_the_engine_bit_for_bit(name: str, sets: list[str]) -> None:
    sc = _scenario(name, sets)
    series = run(sc).series
    step = EngineStep(sc)
    s, c = step.initial()
    ctrl_names = step.controller_states
    for k in range(sc.steps):
        s, c = step.advance(k * sc.dt, s, c)
        for i, key in enumerate(("x", "y", "psi", "u", "v", "r")):
            assert s[i] == series[key][k + 1], (key, k)
        if sc.coupling == "continuous":  # the engine logs the states at t_k (sampled: after sample k's update)
            for i, key in enumerate(ctrl_names):
                assert c[i] == series[key][k + 1], (key, k)
        else:
            for i, key in enumerate(ctrl_names):
                assert c[i] == series[key][k], (key, k)


# -- closed forms on a linear plant ------------------------------------------------------------------


def _rk3_factor(lam: complex, h: float) -> complex:
    """One Runge-Kutta (3 stages, order 3) step of y' = lam y multiplies y by this."""
    z = lam * h
    return 1 + z + z * z / 2 + z**3 / 6


def _closed_form_eigenvalues(sc: Scenario) -> list[complex]:
    """The IQV loop on a straight path with an exact model (W = 0), linear damping, no disturbance.

    Exact model: N1 S1' = -f~1 - Gamma1 gamma S1, f~1' = S1/beta1 (and yaw alike), int' = S - lambda int,
    x_e' = -k_x x_e + zeta_1e; with zeta_3e = 0 the cross-track part is r = -u_d y_e - k_psi psi_e,
    y_e' = v + u_d psi_e, psi_e' = r, m22 zeta_2' = -m11 u_d r - Y_v v - Y_r r, v = zeta_2 - (m23/m22) r.
    """
    g = sc.controller_cfg["gains"]
    p = sc.vessel
    traj = sc.trajectory
    u_d = math.hypot(*traj.velocity)  # type: ignore[attr-defined]
    N1, N3 = p.m11, p.m33 - p.m23**2 / p.m22
    out: list[complex] = [-g["k_x"], -g["lambda_1"], -g["lambda_2"]]
    for N, G, beta in ((N1, g["Gamma_1"], g["beta_1"]), (N3, g["Gamma_2"], g["beta_2"])):
        out += list(np.roots([N, G * g["gamma"], 1.0 / beta]))
    k_psi, c = g["k_psi"], p.m23 / p.m22
    # states (y_e, psi_e, zeta_2); r = R . state, v = zeta_2 - c r
    R = np.array([-u_d, -k_psi, 0.0])
    V = np.array([0.0, 0.0, 1.0]) - c * R
    A = np.vstack([V + np.array([0.0, u_d, 0.0]), R, (-p.m11 * u_d * R - p.Y_v * V - p.Y_r * R) / p.m22])
    out += list(np.linalg.eigvals(A))
    return out


def _match(found: list[complex], expected: list[complex]) -> list[tuple[complex, complex]]:
    pairs, rest = [], list(expected)
    for f in found:
        j = int(np.argmin([abs(f - e) for e in rest]))
        pairs.append((f, rest.pop(j)))
    return pairs


LINEAR_PLANT = [
    "vessel.damping_model=linear",
    "controller.W=0.0",
    "disturbance=null",
    "controller.gains.Gamma_2=0.3",
]


def test_continuous_coupling_has_the_closed_form_eigenvalues() -> None:
    sc = _scenario("sirene_linear_const.yaml", LINEAR_PLANT + ["coupling=continuous"])
    a = analyze(sc)
    mus = [m.mu for m in a.modes] + [m.mu.conjugate() for m in a.modes if m.pair]
    expected = [_rk3_factor(lam, sc.dt) for lam in _closed_form_eigenvalues(sc)]
    assert len(mus) == len(expected) == 10
    for found, exp in _match(mus, expected):
        assert abs(found - exp) < 1e-7, (found, exp)


def test_sampled_coupling_approaches_the_closed_forms_as_dt_shrinks() -> None:
    sc = _scenario("kambara_linear_const.yaml", LINEAR_PLANT + ["dt=0.002"])
    a = analyze(sc)
    lams = [m.lam for m in a.modes] + [m.lam.conjugate() for m in a.modes if m.pair]
    for found, exp in _match(lams, _closed_form_eigenvalues(sc)):
        assert abs(found - exp) < abs(exp) ** 2 * sc.dt + 1e-4, (found, exp)  # first order in dt


# -- the paper's set-ups -----------------------------------------------------------------------------


@pytest.mark.parametrize("rotation", ["heading", "heading_degrees"])
@pytest.mark.parametrize("coupling", ["sampled", "continuous"])
def test_sirene_has_the_slightly_unstable_yaw_pair(rotation: str, coupling: str) -> None:
    a = analyze(
        _scenario("sirene_linear_const.yaml", [f"controller.error_rotation={rotation}", f"coupling={coupling}"])
    )
    m = a.slowest
    assert not a.stable
    assert m.pair and m.label == "yaw"
    assert 0.0013 < m.growth < 0.0018
    assert m.period == pytest.approx(74.0, abs=1.5)
    assert "f_zeta3_hat" in m.states
    assert all(other.growth < 0.0 for other in a.modes[1:])


@pytest.mark.parametrize("rotation", ["heading", "heading_degrees"])
def test_kambara_modes_are_all_stable(rotation: str) -> None:
    a = analyze(_scenario("kambara_linear_const.yaml", [f"controller.error_rotation={rotation}"]))
    assert a.stable
    assert -0.004 < a.slowest.growth < -0.002


def test_sirene_yaw_mode_decays_with_n_r_exact_in_the_model() -> None:
    a = analyze(_scenario("sirene_linear_const.yaml", ["vessel.plant_scale.N_r=0.8"]))  # plant N_r = (1 - W) N_r
    assert a.stable
    yaw = max((m for m in a.modes if m.label == "yaw" and m.pair), key=lambda m: m.growth)
    assert -0.0013 < yaw.growth < -0.0008


def _zero_estimate_scenario(name: str) -> tuple[Scenario, Analysis]:
    """The scenario with its constant disturbance shifted so that the operating point has f_hat = 0, so that
    the engine's own start (integrals by S(0) = 0, estimates 0) starts on it."""
    data, base = load_scenario_dict(SCENARIOS / name, ["disturbance.f_v=0.0"])
    for _ in range(6):
        sc = scenario_from_dict(data, base)
        a = analyze(sc)
        op = dict(zip(a.state_names, a.operating_point, strict=True))
        data["disturbance"]["f_u"] -= op["f_u_hat"]
        data["disturbance"]["f_r"] -= op["f_zeta3_hat"]
    assert abs(op["f_u_hat"]) < 1e-9 and abs(op["f_zeta3_hat"]) < 1e-9
    return sc, a


def test_predicted_growth_matches_a_small_perturbation_run_of_the_engine() -> None:
    sc, a = _zero_estimate_scenario("sirene_linear_const.yaml")
    yaw = a.slowest
    assert yaw.label == "yaw" and yaw.growth > 0.0
    step = EngineStep(sc)
    frame = PathFrame(step)
    plant, _ = frame.absolute(0.0, a.operating_point)
    psi_kick = 2e-3  # rad
    duration = 400.0
    data, base = load_scenario_dict(SCENARIOS / "sirene_linear_const.yaml")
    data.update(sc.raw)
    data["start_pose"] = [plant[0], plant[1], plant[2] + psi_kick]
    data["start_velocity"] = plant[3:6]
    data["duration"] = duration
    series = run(scenario_from_dict(data, base)).series
    # the path-frame state at each sample (controller states before the sample: logged at the previous one)
    names = step.controller_states
    amp, times = [], []
    for k in range(1, len(series["t"]), 10):
        t = series["t"][k]
        z = frame.relative(
            t,
            [series[n][k] for n in ("x", "y", "psi", "u", "v", "r")],
            [series[n][k - 1] for n in names],
        )
        amp.append(abs(yaw.left @ (z - a.operating_point)))  # the yaw mode's amplitude alone
        times.append(t)
    tt, la = np.array(times), np.log(amp)
    keep = tt > 100.0  # after the engine's start transient (the other modes' projections are zero anyway)
    slope = np.polyfit(tt[keep], la[keep], 1)[0]
    assert slope == pytest.approx(yaw.growth, rel=0.03)
    growth_seen = (la[-1] - la[keep][0]) / (tt[-1] - tt[keep][0])
    assert growth_seen > 0.0


def test_circle_operating_point_is_where_a_stable_run_settles() -> None:
    sc = _scenario("catamaran_circle.yaml", ["duration=150"])
    a = analyze(sc)
    assert a.path == "circle" and a.stable
    series = run(sc).series
    step = EngineStep(sc)
    frame = PathFrame(step)
    k = len(series["t"]) - 1
    z = frame.relative(
        series["t"][k],
        [series[n][k] for n in ("x", "y", "psi", "u", "v", "r")],
        [series[n][k - 1] for n in step.controller_states],
    )
    scale = np.maximum(1.0, np.abs(a.operating_point))
    assert np.max(np.abs(z - a.operating_point) / scale) < 1e-5


def test_jacobian_is_independent_of_the_finite_difference_step() -> None:
    sc = _scenario("sirene_linear_const.yaml")
    a = analyze(sc)
    step = EngineStep(sc)
    G = relative_map(step, PathFrame(step))
    for rel_step in (1e-5, 1e-7):
        m = modes_of(jacobian(G, a.operating_point, rel_step), sc.dt, a.state_names)[0]
        # |r| r and |r| v terms are not differentiable at r = 0 to every order: O(h) in J, 1e-7 1/s here
        assert abs(m.lam - a.slowest.lam) < 2e-6


# -- paths without an operating point, and the command line ------------------------------------------


@pytest.mark.parametrize(
    "name,sets,field",
    [
        ("sirene_cycloid_const.yaml", [], "trajectory.type"),
        ("sirene_linear_var.yaml", [], "disturbance"),
        ("catamaran_circle.yaml", ["controller.error_rotation=heading_degrees"], "controller.error_rotation"),
        ("cl_sirene_linear_current.yaml", ["trajectory={type: circle, radius: 20.0, omega: 0.02}"], "trajectory"),
        ("catamaran_circle.yaml", ["current={V_x: 0.1, V_y: 0.0}"], "current"),
    ],
)
def test_no_operating_point_is_an_error_naming_the_field(name: str, sets: list[str], field: str) -> None:
    with pytest.raises(AnalysisError, match=field):
        analyze(_scenario(name, sets))


def test_cli_table_json_plot_and_exit_codes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    plot = tmp_path / "eig.png"
    assert analyze_main([str(SCENARIOS / "sirene_linear_const.yaml"), "--plot", str(plot)]) == 1  # unstable
    out = capsys.readouterr().out
    assert "UNSTABLE: the yaw mode grows at +0.0016" in out and "f_zeta3_hat" in out
    assert plot.stat().st_size > 10_000
    assert analyze_main([str(SCENARIOS / "kambara_linear_const.yaml"), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["stable"] is True and doc["path"] == "straight"
    assert len(doc["states"]) == 10 and len(doc["operating_point"]) == 10
    growth = [m["growth_per_s"] for m in doc["modes"]]
    assert growth == sorted(growth, reverse=True) and growth[0] < 0.0
    for m in doc["modes"]:
        assert sum(m["participation"].values()) == pytest.approx(1.0)
    assert analyze_main([str(SCENARIOS / "sirene_cycloid_const.yaml")]) == 2
    assert "no steady operating point: trajectory.type" in capsys.readouterr().err
    assert analyze_main([str(SCENARIOS / "sirene_linear_const.yaml"), "--set", "controller.W=2"]) == 2
    assert "controller.W" in capsys.readouterr().err


# -- sweeps --------------------------------------------------------------------------------------------


def test_parse_sweep_forms_and_errors() -> None:
    assert parse_sweep("controller.W=0.1:0.3:3").values == pytest.approx((0.1, 0.2, 0.3))
    assert parse_sweep("vessel.plant_scale.N_r = 0.8,1.0").values == (0.8, 1.0)
    for bad in ("controller.W", "controller.W=0.1:0.3", "controller.W=0.1:0.3:1", "=1,2", "controller.W=a,b"):
        with pytest.raises(ValueError, match="--sweep"):
            parse_sweep(bad)


def test_w_sweep_finds_where_the_yaw_mode_crosses() -> None:
    path = SCENARIOS / "sirene_linear_const.yaml"
    sw = sweep(path, [], [parse_sweep("controller.W=0.0:0.3:4")])
    growth = [p.slowest.growth for p in sw.points if p.slowest is not None]
    assert growth[0] < 0.0 < growth[2] < growth[3]  # rises with W (0.2 and 0.3 unstable)
    (cross,) = sw.crossings
    assert cross.becomes == "unstable" and cross.mode.label == "yaw"
    assert 0.0 < cross.value < 0.1
    below = analyze(_scenario("sirene_linear_const.yaml", [f"controller.W={cross.value - 2e-3}"]))
    above = analyze(_scenario("sirene_linear_const.yaml", [f"controller.W={cross.value + 2e-3}"]))
    assert below.stable and not above.stable


def test_two_parameter_sweep_and_its_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    plot = tmp_path / "map.png"
    argv = [
        str(SCENARIOS / "sirene_linear_const.yaml"),
        "--sweep",
        "vessel.plant_scale.N_r=0.8:1.0:3",
        "--sweep",
        "controller.W=0.1,0.2",
        "--json",
        "--plot",
        str(plot),
    ]
    assert analyze_main(argv) == 0
    doc = json.loads(capsys.readouterr().out)
    assert len(doc["points"]) == 6
    # N_r exact (plant_scale 0.8 at W = 0.2) is stable, the printed N_r is not: one crossing in that row
    at_02 = [c for c in doc["crossings"] if c["fixed"] == {"controller.W": 0.2}]
    assert len(at_02) == 1 and 0.8 < at_02[0]["value"] < 1.0 and at_02[0]["label"] == "yaw"
    assert plot.stat().st_size > 10_000
    assert analyze_main([argv[0], "--sweep", "controller.W=0.1,0.2", "--sweep", "controller.W=0.3,0.4"]) == 2
    assert "the same key twice" in capsys.readouterr().err


# -- the reproduction report's stability section ----------------------------------------------------


def test_stability_section_claims_hold(monkeypatch: pytest.MonkeyPatch) -> None:
    """What docs/reproduction.md says in words about SIRENE's yaw mode, checked on its own figures."""
    from iqv_metrics.reproduction import reproduce, stability

    monkeypatch.setattr(stability, "CYCLE_DURATION", 200.0)  # the paper's run length (the report: 1000 s)
    st = stability.run_stability(reproduce.WHAT_IFS, progress=False)
    for reading in stability.READINGS:
        sirene, kambara = st.modes["sirene", reading], st.modes["kambara", reading]
        assert sirene.slowest.label == "yaw" and 0.0013 < sirene.slowest.growth < 0.0018
        assert kambara.stable
    assert stability._yaw_pair(st.n_r_exact).growth < 0.0  # N_r exact: the pair decays
    growth = [stability._yaw_pair(p.analysis).growth for p in st.w_sweep.points if p.analysis is not None]
    assert growth == sorted(growth)  # rises with W
    (cross,) = st.w_sweep.crossings
    assert 0.0 < cross.value < 0.1
    beta, gamma55 = (stability._yaw_pair(st.what_ifs[k]) for k in ("beta_2 = 0.5", "Gamma_2 by (55), Gamma_1 = 0.1"))
    assert beta.growth < 0.0 < gamma55.growth < sirene.slowest.growth  # (55) leaves the pair unstable
    const, none = (stability._window_stats(st.cycles[k], 100.0, 200.0) for k in ("constant", "none"))
    assert const[0] == pytest.approx(none[0], rel=0.05) and const[1] == pytest.approx(none[1], rel=0.05)
    assert 14.0 < const[1] < 19.0  # f_zeta3_hat swings by about +-15 to 17 N m over the paper's 200 s
    text = stability.stability_markdown(st)
    assert "| 100-200 |" in text and f"W = {cross.value:.3f}" in text


def test_straight_path_variant_of_a_cycloid_run_is_the_linear_scenario() -> None:
    """A cycloid run with a plant error, moved to the straight path (nominal: without the error)."""
    from iqv_trajectory.trajectories import Linear

    sc = _scenario("sirene_cycloid_var.yaml", ["vessel.plant_scale={N_r: 1.1}", "current={V_x: 0.05, V_y: 0.0}"])
    with pytest.raises(AnalysisError):
        analyze(sc)
    path = Linear(start=(0.0, 0.0), velocity=(0.4, 0.2))
    nominal = analyze(straight_path_variant(sc, path, nominal=True)).slowest
    linear = analyze(_scenario("sirene_linear_const.yaml", ["disturbance=null"])).slowest
    assert nominal.lam == pytest.approx(linear.lam, abs=1e-9)
    drawn = analyze(straight_path_variant(sc, path)).slowest  # N_r 10 % larger: further from the model's
    exact = analyze(_scenario("sirene_linear_const.yaml", ["disturbance=null", "vessel.plant_scale={N_r: 1.1}"]))
    assert drawn.lam == pytest.approx(exact.slowest.lam, abs=1e-9) and drawn.growth > nominal.growth
