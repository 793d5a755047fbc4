"""IQV controller: structure checks against closed forms and finite differences."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from iqv_controller.iqv import IqvController, IqvGains, gains_from_config, tracking_errors, wrap_angle
from iqv_metrics.offline.engine import run
from iqv_metrics.scenario import load_scenario
from iqv_trajectory.reference import ReferenceGenerator
from iqv_trajectory.trajectories import Cycloid
from iqv_vessel_sim.model import load_vessel

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize(
    "a,expected",
    [
        (0.0, 0.0),
        (math.pi, math.pi),
        (-math.pi, math.pi),
        (3 * math.pi, math.pi),
        (2 * math.pi + 0.1, 0.1),
        (-2 * math.pi - 0.1, -0.1),
        (7.0, 7.0 - 2 * math.pi),
    ],
)
def test_wrap_angle_half_open_interval(a: float, expected: float) -> None:
    assert wrap_angle(a) == pytest.approx(expected, abs=1e-12)
    assert -math.pi < wrap_angle(a) <= math.pi


def test_virtual_velocity_derivatives_match_finite_differences() -> None:
    """zeta_1d_dot, zeta_3d_dot (analytic) vs central differences along a continuous run."""
    scenario = ROOT / "config/scenarios/kambara_cycloid_var.yaml"
    result = run(load_scenario(scenario, ["coupling=continuous", "duration=60"]))
    s = result.series
    t, dt = s["t"], 0.03
    for name in ("zeta_1d", "zeta_3d"):
        fd = (s[name][2:] - s[name][:-2]) / (2 * dt)
        analytic = s[name + "_dot"][1:-1]
        window = t[1:-1] > 5.0  # after the initial transient, where signals are smooth on the grid
        scale = np.max(np.abs(analytic[window]))
        assert np.max(np.abs(fd[window] - analytic[window])) < 2e-3 * scale, name


def test_exact_model_without_disturbance_keeps_sliding_surfaces_at_zero() -> None:
    """With W = 0 and no disturbance, N S' = -Gamma tanh(gamma S) - f_hat with S(0) = 0: S stays ~0."""
    result = run(
        load_scenario(
            ROOT / "config/scenarios/kambara_linear_const.yaml",
            ["coupling=continuous", "controller.W=0.0", "disturbance={type: none}", "duration=40"],
        )
    )
    assert np.max(np.abs(result.series["S1"])) < 1e-6
    assert np.max(np.abs(result.series["S2"])) < 1e-6
    # the adaptive estimate stays near zero too
    assert np.max(np.abs(result.series["f_u_hat"])) < 1e-4


def test_adaptive_estimate_converges_to_constant_disturbance() -> None:
    """Kambara, exact model, constant f_u = 12 N: f_u_hat oscillates about f_u with a decaying envelope.

    With Gamma = 0.1 the loop N S' = f_tilde - Gamma tanh(gamma S), f_hat' = S/beta is a lightly
    damped oscillator (docs/interpretation.md), so the estimate circles 12 N rather than settling fast.
    """
    result = run(
        load_scenario(
            ROOT / "config/scenarios/kambara_linear_const.yaml",
            ["coupling=continuous", "controller.W=0.0", "duration=1000"],
        )
    )
    t, f = result.series["t"], result.series["f_u_hat"]
    late = t > 200.0
    assert np.mean(f[late]) == pytest.approx(12.0, rel=0.05)
    first, last = (t < 100.0), (t > 900.0)
    assert np.ptp(f[last]) < 0.5 * np.ptp(f[first])


def test_sampled_step_update_then_act_order() -> None:
    """States after the first sample: int = -zeta_e/lambda + dt zeta_e, f_hat = dt S/beta = 0."""
    vessel = load_vessel(ROOT / "config/vessels/kambara.yaml")
    gains = IqvGains()
    ctrl = IqvController(vessel.scaled(0.8), gains)
    ref = ReferenceGenerator(Cycloid())(0.0)
    out = ctrl.sampled_step(-5.0, 12.0, 0.0, 0.0, 0.0, 0.0, ref, None, 0.03)
    e = tracking_errors(gains, -5.0, 12.0, 0.0, 0.0, 0.0, 0.0, ref)
    assert out.states[0] == pytest.approx(-e.zeta_1e / gains.lambda_1 + 0.03 * e.zeta_1e, rel=1e-15)
    assert out.states[2] == 0.0 and out.states[3] == 0.0
    assert out.S1 == pytest.approx(0.03 * gains.lambda_1 * e.zeta_1e, rel=1e-12)


def test_gains_must_be_positive() -> None:
    with pytest.raises(ValueError, match=r"gains\.beta_1: expected a number > 0"):
        gains_from_config({"beta_1": 0.0})
    with pytest.raises(ValueError, match=r"gains\.gamma_mode: expected one of constant, bounds"):
        gains_from_config({"gamma_mode": "adaptive"})


def test_bounds_mode_gamma_is_at_least_the_margin() -> None:
    """Gamma by (46)/(55) is >= delta and grows with the velocities."""
    vessel = load_vessel(ROOT / "config/vessels/kambara.yaml")
    gains = IqvGains(gamma_mode="bounds", delta_1=0.5, delta_2=0.2)
    ctrl = IqvController(vessel.scaled(0.8), gains, uncertainty=0.2)
    ref = ReferenceGenerator(Cycloid())(10.0)
    e0 = tracking_errors(gains, ref.x_d, ref.y_d, ref.psi_d, 0.0, 0.0, 0.0, ref)
    G1, G2 = ctrl._robust_gains(0.0, 0.0, 0.0, e0)
    assert G1 >= 0.5 and G2 >= 0.2
    G1b, G2b = ctrl._robust_gains(1.0, 0.3, 0.2, e0)
    assert G1b > G1 and G2b > G2


def test_bounds_mode_runs_and_tracks() -> None:
    result = run(
        load_scenario(
            ROOT / "config/scenarios/kambara_cycloid_const.yaml",
            ["controller.gains.gamma_mode=bounds", "duration=100"],
        )
    )
    assert result.ok
    assert result.metrics["RMS_e"] < 1.0


# -- the rotation of (17)-(18): heading (body frame) or heading in degrees --------------------------------
ROTATIONS = ("heading", "heading_degrees")
STATES = [  # (x m, y m, psi rad, u m/s, v m/s, r rad/s, t s): near the paper's headings and further out
    (-5.0, 12.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    (3.1, 9.2, 0.46, 0.55, -0.04, 0.03, 7.0),
    (10.4, 7.9, -0.3, 0.7, 0.1, -0.2, 21.0),
    (-1.0, 14.0, 2.5, 0.2, 0.3, 0.5, 60.0),
]


def _pose_rate(psi: float, u: float, v: float, r: float) -> tuple[float, float, float]:
    """eta' = R(psi) nu (NED kinematics)."""
    return u * math.cos(psi) - v * math.sin(psi), u * math.sin(psi) + v * math.cos(psi), r


@pytest.mark.parametrize("rotation", ROTATIONS)
@pytest.mark.parametrize("state", STATES)
def test_virtual_velocity_derivatives_match_central_differences_pointwise(rotation: str, state) -> None:
    """zeta_1d_dot, zeta_3d_dot vs central differences of zeta_1d, zeta_3d along eta' = R nu and the reference.

    Both depend on the pose and the reference only, so moving the pose by +-h eta' and the reference to
    t +- h gives their total derivative to O(h^2): this checks (19)-(20) and, for heading_degrees, the
    derivative of the rotation by theta = psi pi/180 (theta' = r pi/180).
    """
    x, y, psi, u, v, r, t = state
    gains = IqvGains(k_x=20.0, k_psi=2.0)
    refgen = ReferenceGenerator(Cycloid())
    dx, dy, dpsi = _pose_rate(psi, u, v, r)
    h = 1e-5

    def at(sign: float):
        return tracking_errors(
            gains, x + sign * h * dx, y + sign * h * dy, psi + sign * h * dpsi, u, v, r, refgen(t + sign * h), rotation
        )

    e, ep, em = at(0.0), at(1.0), at(-1.0)
    for name in ("zeta_1d", "zeta_3d"):
        fd = (getattr(ep, name) - getattr(em, name)) / (2 * h)
        analytic = getattr(e, name + "_dot")
        assert analytic == pytest.approx(fd, rel=1e-6, abs=1e-8), name


def test_degrees_rotation_by_psi_pi_over_180() -> None:
    """x_e = cos(theta) x_E + sin(theta) y_E, y_e = -sin(theta) x_E + cos(theta) y_E, theta = psi pi/180."""
    ref = ReferenceGenerator(Cycloid())(5.0)
    psi = 0.46
    e = tracking_errors(IqvGains(), 1.0, 11.0, psi, 0.5, 0.0, 0.0, ref, "heading_degrees")
    th = math.radians(psi)
    assert e.x_e == pytest.approx(math.cos(th) * e.x_E + math.sin(th) * e.y_E, rel=1e-15)
    assert e.y_e == pytest.approx(-math.sin(th) * e.x_E + math.cos(th) * e.y_E, rel=1e-15)
    body = tracking_errors(IqvGains(), 1.0, 11.0, psi, 0.5, 0.0, 0.0, ref, "heading")
    assert abs(e.x_e - e.x_E) < 0.02 * abs(e.x_E) < abs(body.x_e - body.x_E)  # x_e ~ x_E, unlike the body frame
    # psi is wrapped to (-pi, pi] first: a full turn later the rotation is the same
    e2 = tracking_errors(IqvGains(), 1.0, 11.0, psi + 2 * math.pi, 0.5, 0.0, 0.0, ref, "heading_degrees")
    assert e2.x_e == pytest.approx(e.x_e, rel=1e-12) and e2.y_e == pytest.approx(e.y_e, rel=1e-12)


def test_degrees_rotation_has_no_effect_at_zero_heading() -> None:
    """At psi = 0 both rotations are the identity; with r = 0 the derivatives agree too."""
    ref = ReferenceGenerator(Cycloid())(12.0)
    a = tracking_errors(IqvGains(), -2.0, 13.0, 0.0, 0.6, 0.05, 0.0, ref, "heading")
    b = tracking_errors(IqvGains(), -2.0, 13.0, 0.0, 0.6, 0.05, 0.0, ref, "heading_degrees")
    assert a.x_e == b.x_e == a.x_E and a.y_e == b.y_e == a.y_E
    for name in a._fields:
        assert getattr(b, name) == pytest.approx(getattr(a, name), rel=1e-12, abs=1e-15), name


@pytest.mark.parametrize("coupling", ["sampled", "continuous"])
def test_degrees_rotation_leaves_a_run_at_zero_heading_unchanged(coupling: str) -> None:
    """A path along north from a start on it, surge disturbance only: psi, v, r stay 0 and both runs agree."""
    sets = [
        f"coupling={coupling}",
        "duration=30",
        "trajectory={type: linear, start: [0.0, 0.0], velocity: [0.4, 0.0]}",
        "start_pose=[-5.0, 0.0, 0.0]",
        "disturbance={type: constant, f_u: 12.0, f_v: 0.0, f_r: 0.0}",
    ]
    body = run(load_scenario(ROOT / "config/scenarios/kambara_linear_const.yaml", sets))
    degrees = run(
        load_scenario(
            ROOT / "config/scenarios/kambara_linear_const.yaml", sets + ["controller.error_rotation=heading_degrees"]
        )
    )
    assert body.ok and degrees.ok
    assert np.all(body.series["psi"] == 0.0)
    for name, values in body.series.items():
        np.testing.assert_array_equal(degrees.series[name], values, err_msg=name)
    assert degrees.scenario.raw["controller"]["error_rotation"] == "heading_degrees"


def test_degrees_rotation_changes_a_run_with_heading() -> None:
    """On the paper's linear path (psi ~ 0.46 rad) MIA(x_e) moves towards MIA(x_E)."""
    sets = ["coupling=continuous", "duration=60"]
    body = run(load_scenario(ROOT / "config/scenarios/kambara_linear_const.yaml", sets))
    degrees = run(
        load_scenario(
            ROOT / "config/scenarios/kambara_linear_const.yaml", sets + ["controller.error_rotation=heading_degrees"]
        )
    )
    m_b, m_d = body.metrics, degrees.metrics
    assert abs(m_d["MIA_xe"] / m_d["MIA_xE"] - 1.0) < 0.01 < abs(m_b["MIA_xe"] / m_b["MIA_xE"] - 1.0)


def test_error_rotation_is_validated() -> None:
    vessel = load_vessel(ROOT / "config/vessels/kambara.yaml")
    with pytest.raises(ValueError, match=r"controller\.error_rotation: expected one of heading, heading_degrees"):
        IqvController(vessel.scaled(0.8), IqvGains(), error_rotation="degrees")


def test_bounds_yaw_mode_takes_gamma_1_constant_and_gamma_2_by_55() -> None:
    """bounds_yaw: tau_u as in the constant mode, tau_r as in the bounds mode (the yaw loop alone by (55))."""
    vessel = load_vessel(ROOT / "config/vessels/sirene.yaml")
    ref = ReferenceGenerator(Cycloid())(10.0)
    state = (ref.x_d + 0.3, ref.y_d - 0.2, ref.psi_d + 0.1, 0.5, 0.05, 0.02)
    states = (1.0, -0.5, 2.0, 0.3)
    taus = {}
    for mode in ("constant", "bounds", "bounds_yaw"):
        gains = IqvGains(k_x=20.0, k_psi=2.0, gamma_mode=mode, Gamma_1=0.1, Gamma_2=0.1)
        ctrl = IqvController(vessel.scaled(0.8), gains, uncertainty=0.2)
        out, _, _ = ctrl.output(*state, ref, states)
        taus[mode] = (out.tau_u, out.tau_r)
    assert taus["bounds_yaw"][0] == taus["constant"][0] != taus["bounds"][0]
    assert taus["bounds_yaw"][1] == taus["bounds"][1] != taus["constant"][1]


def test_degrees_rotation_far_from_zero_heading_diverges_on_a_circle() -> None:
    """The degrees reading holds up only near psi = 0 (docs/reproduction.md): on a circle it diverges."""
    sets = ["trajectory={type: circle, radius: 5.0, omega: 0.1}", "start_pose=[5.0, 0.0, 1.5708]", "duration=25"]
    body = run(load_scenario(ROOT / "config/scenarios/kambara_linear_const.yaml", sets))
    degrees = run(
        load_scenario(
            ROOT / "config/scenarios/kambara_linear_const.yaml", sets + ["controller.error_rotation=heading_degrees"]
        )
    )
    assert body.ok and body.metrics["RMS_e"] < 1.0
    assert not degrees.ok and degrees.diverged_at is not None and degrees.diverged_at < 3.0
