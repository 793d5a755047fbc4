"""IQV controller: structure checks against closed forms and finite differences."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from iqv_controller.iqv import IqvController, IqvGains, tracking_errors, wrap_angle, gains_from_config
from iqv_metrics.experiments.engine import run
from iqv_metrics.experiments.scenario import load_scenario
from iqv_trajectory.reference import ReferenceGenerator
from iqv_trajectory.trajectories import Cycloid
from iqv_vessel_sim.model import load_vessel

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize(
    "a,expected",
    [(0.0, 0.0), (math.pi, math.pi), (-math.pi, math.pi), (3 * math.pi, math.pi), (2 * math.pi + 0.1, 0.1),
     (-2 * math.pi - 0.1, -0.1), (7.0, 7.0 - 2 * math.pi)],
)
def test_wrap_angle_half_open_interval(a: float, expected: float) -> None:
    assert wrap_angle(a) == pytest.approx(expected, abs=1e-12)
    assert -math.pi < wrap_angle(a) <= math.pi


def test_virtual_velocity_derivatives_match_finite_differences() -> None:
    """zeta_1d_dot, zeta_3d_dot (analytic) vs central differences along a continuous run."""
    result = run(load_scenario(ROOT / "config/scenarios/kambara_cycloid_var.yaml", ["coupling=continuous", "duration=60"]))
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
    result = run(load_scenario(
        ROOT / "config/scenarios/kambara_linear_const.yaml",
        ["coupling=continuous", "controller.W=0.0", "disturbance={type: none}", "duration=40"],
    ))
    assert np.max(np.abs(result.series["S1"])) < 1e-6
    assert np.max(np.abs(result.series["S2"])) < 1e-6
    # the adaptive estimate stays near zero too
    assert np.max(np.abs(result.series["f_u_hat"])) < 1e-4


def test_adaptive_estimate_converges_to_constant_disturbance() -> None:
    """Kambara, exact model, constant f_u = 12 N: f_u_hat oscillates about f_u with a decaying envelope.

    With Gamma = 0.1 the loop N S' = f_tilde - Gamma tanh(gamma S), f_hat' = S/beta is a lightly
    damped oscillator (spec/interpretation.md), so the estimate circles 12 N rather than settling fast.
    """
    result = run(load_scenario(
        ROOT / "config/scenarios/kambara_linear_const.yaml", ["coupling=continuous", "controller.W=0.0", "duration=1000"]
    ))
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
    result = run(load_scenario(
        ROOT / "config/scenarios/kambara_cycloid_const.yaml",
        ["controller.gains.gamma_mode=bounds", "duration=100"],
    ))
    assert result.ok
    assert result.metrics["RMS_e"] < 1.0
