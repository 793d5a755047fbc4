"""The CL comparison controller (docs/cl_controller.md) against independent references."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from iqv_controller.cl import ClGains, cl_gains_from_config, closed_loop_poles, hand_point
from iqv_metrics.offline.engine import run
from iqv_metrics.scenario import load_scenario
from iqv_vessel_sim.model import body_acceleration, load_vessel

ROOT = Path(__file__).resolve().parents[2]
SC = ROOT / "config" / "scenarios"


@pytest.mark.parametrize("vessel", ["sirene", "kambara"])
def test_torque_does_not_drive_the_pivot_point_sway(vessel: str) -> None:
    """x* = m23/m22: d/dt (v + x* r) is independent of tau_r (from M alone, not from the CL code)."""
    p = load_vessel(ROOT / f"config/vessels/{vessel}.yaml")
    pivot = p.m23 / p.m22
    for tau_r in (-50.0, 0.0, 80.0):
        du, dv, dr = body_acceleration(p, 0.7, -0.1, 0.05, 10.0, 0.0, tau_r)
        base = body_acceleration(p, 0.7, -0.1, 0.05, 10.0, 0.0, 0.0)
        assert dv + pivot * dr == pytest.approx(base[1] + pivot * base[2], rel=1e-12, abs=1e-12)
        if tau_r != 0.0:
            assert dr != base[2]  # tau_r does act on yaw


def test_hand_point_velocity_matches_finite_differences_of_position() -> None:
    """zeta1' = zeta3 + V_x, zeta2' = zeta4 + V_y along a run with a current (velocity through the water)."""
    res = run(load_scenario(SC / "cl_kambara_cycloid_current.yaml", ["duration=60"]))
    s, dt = res.series, 0.03
    for pos, vel, V in (("zeta1", "zeta3", 0.1), ("zeta2", "zeta4", -0.1)):
        fd = (s[pos][2:] - s[pos][:-2]) / (2 * dt)
        analytic = s[vel][1:-1] + V
        window = s["t"][1:-1] > 2.0
        assert np.max(np.abs(fd[window] - analytic[window])) < 1e-4 * max(1.0, np.max(np.abs(analytic)))
    # and zeta1 is the hand point of the logged pose
    h = hand_point(s["x"][100], s["y"][100], s["psi"][100], 0.0, 0.0, 0.0, 1.2)
    assert (h.zeta1, h.zeta2) == pytest.approx((s["zeta1"][100], s["zeta2"][100]), rel=1e-12)


@pytest.mark.parametrize(
    "gains", [ClGains(), ClGains(5.5, 5.5, 1.0, 1.4, 0.02, 0.02, 1.5)], ids=["kambara79", "sirene78"]
)
def test_closed_loop_poles_are_stable_and_match_the_polynomial(gains: ClGains) -> None:
    for kv, kp, ki in ((gains.k_vx, gains.k_px, gains.k_Ix), (gains.k_vy, gains.k_py, gains.k_Iy)):
        poles = closed_loop_poles(kv, kp, ki)
        assert all(z.real < 0 for z in poles)
        # Vieta: sum = -k_v, product = -k_I
        assert sum(poles).real == pytest.approx(-kv, rel=1e-9)
        assert np.prod(poles).real == pytest.approx(-ki, rel=1e-9)
    slowest = min(abs(z.real) for z in closed_loop_poles(gains.k_vx, gains.k_px, gains.k_Ix))
    assert 1.0 / slowest > 10.0  # "tracking time is very long": time constants beyond 10 s


def test_hand_point_error_obeys_the_third_order_error_dynamics() -> None:
    """Exact model, no current: e''' + k_v e'' + k_p e' + k_I e = 0 with e' etc. by finite differences."""
    res = run(
        load_scenario(
            SC / "cl_kambara_linear_current.yaml",
            ["current={V_x: 0.0, V_y: 0.0}", "vessel.damping_model=full", "duration=40", "start_pose=[-1.0, 0.5, 0.2]"],
        )
    )
    s, dt = res.series, 0.03
    g = ClGains()
    e = s["zeta1"] - s["zeta1d"]
    I = s["I1"]  # the integral state: I' = e, so e = I', e' = I'' ...
    d1 = np.gradient(I, dt)
    d2 = np.gradient(d1, dt)
    d3 = np.gradient(d2, dt)
    d4 = np.gradient(d3, dt)
    residual = d4 + g.k_vx * d3 + g.k_px * d2 + g.k_Ix * d1  # applied to e = I'
    window = (s["t"] > 1.0) & (s["t"] < 39.0)
    scale = np.max(np.abs(g.k_px * d2[window]))
    assert scale > 1e-3  # the error is not trivially zero
    assert np.max(np.abs(residual[window])) < 0.02 * scale
    assert np.max(np.abs(e - d1)[window]) < 1e-3 * max(1e-3, np.max(np.abs(e)))


def test_table_4_kambara_within_ten_percent_of_the_paper() -> None:
    paper = {
        "cl_kambara_linear_current": (0.5464, 0.4637, 0.3167, 0.3051, 0.9804),
        "cl_kambara_cycloid_current": (0.0953, 0.2962, 0.1988, 0.3627, 0.4147),
    }
    for name, expected in paper.items():
        m = run(load_scenario(SC / f"{name}.yaml")).metrics
        ours = (m["MIA_xE"], m["MIA_yE"], m["MIA_psie"], m["MIAC_tu_norm"], m["RMS_e"])
        for o, p in zip(ours, expected, strict=True):
            assert o == pytest.approx(p, rel=0.10), name


def test_cl_gain_validation() -> None:
    with pytest.raises(ValueError, match=r"gains\.k_Ix: .*k_vx k_px > k_Ix"):
        cl_gains_from_config({"k_vx": 0.1, "k_px": 0.1, "k_Ix": 0.5})
    with pytest.raises(ValueError, match=r"gains\.k_px: expected a number > 0"):
        cl_gains_from_config({"k_px": -1.0})
    with pytest.raises(ValueError, match=r"gains\.k_x: unknown key"):
        cl_gains_from_config({"k_x": 1.0})


def test_hand_offset_at_the_pivot_point_is_refused() -> None:
    pivot = 35.0 / 140.8  # x* = m23/m22 with m23 = +35 kg m (W = 0: nominal = true)
    with pytest.raises(ValueError, match="hand_offset: must differ from the pivot point"):
        load_scenario(
            SC / "cl_kambara_linear_current.yaml",
            ["vessel.overrides={m23: 35.0}", f"controller.gains.hand_offset={pivot!r}"],
        )


def test_start_velocity_water_means_at_rest_in_the_water() -> None:
    sc = load_scenario(SC / "cl_kambara_linear_current.yaml", ["start_pose=[0.0, 0.0, 0.5]"])
    c, s = math.cos(0.5), math.sin(0.5)
    assert sc.start_velocity == pytest.approx((0.1 * c - 0.1 * s, -0.1 * s - 0.1 * c, 0.0))


@pytest.mark.timeout(300)  # a full figure set through matplotlib
@pytest.mark.full  # ~7 s of matplotlib (png and svg of every figure): the long tier
def test_iqv_and_cl_overlay_plots(tmp_path) -> None:
    from iqv_metrics.reproduction.comparison import Comparison, plot_comparison

    cond = "current V = (0.1, -0.1) m/s"
    runs = {
        ("kambara_linear", cond, "IQV"): run(
            load_scenario(SC / "kambara_linear_const.yaml", ["duration=5", "current={V_x: 0.1, V_y: -0.1}"])
        ),
        ("kambara_linear", cond, "CL"): run(load_scenario(SC / "cl_kambara_linear_current.yaml", ["duration=5"])),
    }
    folders = plot_comparison(Comparison({}, runs), str(tmp_path), conditions=(cond,))
    assert len(folders) == 1
    files = sorted(p.name for p in Path(folders[0]).iterdir())
    assert "overview.png" in files and "fig_a_path.svg" in files
    assert Path(folders[0], "fig_g_wrench.png").stat().st_size > 10_000
