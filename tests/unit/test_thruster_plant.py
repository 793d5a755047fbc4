"""The plant driven through the thrusters (plant_thrusters): allocation, lag states, engine and report.

References: scipy's solve_ivp of the full ODE (hull + T f' = c - f) for the
step; the twin-propeller closed form X = f_p + f_s, N = (b/2)(f_p - f_s) for
the achieved wrench; hand-counted saturation times for the report.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from iqv_metrics.evaluation.metrics import thruster_report
from iqv_metrics.offline.engine import run
from iqv_metrics.scenario import load_scenario
from iqv_vessel_sim.config_paths import config_dir
from iqv_vessel_sim.model import Thruster, load_vessel
from iqv_vessel_sim.sim.disturbances import disturbance_from_config
from iqv_vessel_sim.sim.plant import Plant, ThrusterPlant
from iqv_vessel_sim.thrusters import lag_mean

SCENARIOS = Path(__file__).resolve().parents[2] / "config" / "scenarios"
CATAMARAN = "catamaran_circle.yaml"
HALF_BEAM = 0.395  # m, the catamaran's propellers at y = -+0.395 m


def catamaran(time_constant: float | None = None) -> Plant:
    vessel = load_vessel(config_dir() / "vessels" / "catamaran_usv.yaml")
    if time_constant is not None:
        vessel = replace(vessel, thrusters=tuple(replace(t, time_constant=time_constant) for t in vessel.thrusters))
    dist = disturbance_from_config({"type": "constant", "f_u": -5.0, "f_v": 3.0, "f_r": 1.0}, "disturbance")
    return Plant(vessel, dist)


def test_step_matches_the_full_ode_solved_by_scipy():
    plant = catamaran()
    tp = ThrusterPlant(plant)
    T = np.array(tp.time_constants)
    s0 = [1.0, -2.0, 0.3, 0.8, 0.05, -0.02, 40.0, -20.0]
    c = [180.0, 60.0]

    def full(t, y):
        f = y[6:]
        X = f[0] + f[1]
        N = HALF_BEAM * (f[0] - f[1])  # port at y = -b/2 turns the bow to starboard (N > 0, FRD)
        return plant.derivative(t, y[:6], X, N) + list((np.array(c) - f) / T)

    ref = solve_ivp(full, (0.0, 0.5), s0, method="DOP853", rtol=1e-12, atol=1e-12).y[:, -1]
    s = s0
    h = 0.005
    for k in range(100):
        s = tp.step(k * h, s, c, h, "rk4")
    # the lag states are the exact exponential; the hull converges at the integrator's order
    assert s[6:] == pytest.approx(c + (np.array(s0[6:]) - c) * np.exp(-0.5 / T), rel=1e-13, abs=1e-12)
    assert np.max(np.abs(np.array(s[:6]) - ref[:6])) < 1e-9


def test_without_lag_the_step_is_the_plain_plant_with_the_achieved_wrench():
    plant = catamaran(time_constant=0.0)
    tp = ThrusterPlant(plant)
    s0 = [0.0, 0.0, 0.1, 1.0, 0.0, 0.0, 0.0, 0.0]
    alloc = tp.command(150.0, 30.0)
    got = tp.step(0.0, s0, alloc.forces, 0.05)
    want = plant.step(0.0, s0[:6], alloc.achieved[0], alloc.achieved[2], 0.05)
    assert got[:6] == pytest.approx(want, rel=1e-13, abs=1e-15)
    assert got[6:] == list(alloc.forces)  # no lag: delivered = commanded
    assert tp.delivered(s0, alloc.forces) == list(alloc.forces)


def test_lag_mean_is_the_integral_of_the_response():
    f0, c, T, h = -30.0, 120.0, 0.2, 0.05
    n = 20000
    s = (np.arange(n) + 0.5) * h / n
    midpoint = float(np.mean(c + (f0 - c) * np.exp(-s / T)))
    assert lag_mean(f0, c, T, h) == pytest.approx(midpoint, rel=1e-9)
    assert lag_mean(f0, c, 0.0, h) == c


@pytest.mark.parametrize("coupling", ["sampled", "continuous"])
def test_engine_logs_commands_delivered_thrust_and_the_achieved_wrench(coupling):
    sc = load_scenario(
        SCENARIOS / CATAMARAN, ["duration=10", "plant_thrusters=true", "plant_saturation=false", f"coupling={coupling}"]
    )
    res = run(sc)
    assert res.ok
    s = res.series
    fp, fs = s["thrust_port_cmd"], s["thrust_starboard_cmd"]
    assert s["tau_u_applied"] == pytest.approx(fp + fs, abs=1e-9)
    assert s["tau_r_applied"] == pytest.approx(HALF_BEAM * (fp - fs), abs=1e-9)
    # the thrusters start idle and lag behind their commands (T = 0.2 s)
    assert s["thrust_port"][0] == 0.0 and s["thrust_starboard"][0] == 0.0
    assert abs(s["thrust_port"][1] - fp[0]) > 0.1 * abs(fp[0])
    if coupling == "sampled":  # one held step: the exact response of the lag
        k = 50
        want = fp[k] + (s["thrust_port"][k] - fp[k]) * math.exp(-sc.dt / 0.2)
        assert s["thrust_port"][k + 1] == pytest.approx(want, rel=1e-12)
    assert [e.name for e in res.thruster_limits] == ["port", "starboard"]


def test_lag_changes_the_closed_loop():
    base = ["duration=20", "plant_saturation=false"]
    without = run(load_scenario(SCENARIOS / CATAMARAN, base))
    lagged = run(load_scenario(SCENARIOS / CATAMARAN, base + ["plant_thrusters=true"]))
    assert without.ok and lagged.ok
    assert lagged.metrics["RMS_e"] != pytest.approx(without.metrics["RMS_e"], rel=1e-3)


@pytest.mark.parametrize(
    "sets, message",
    [
        (["plant_thrusters=fast"], r"plant_thrusters: expected true, false or a mapping"),
        (["plant_thrusters={yaw_weight: 0}"], r"plant_thrusters\.yaw_weight: expected a number >= 1e-06"),
        (["plant_thrusters={speed: 1}"], r"plant_thrusters\.speed: unknown key"),
        (
            ["plant_thrusters=true", "coupling=continuous", "dt=0.5", "duration=5"],
            r"plant_thrusters: the continuous coupling .* thruster 'port' has 0\.2 s < dt = 0\.5 s",
        ),
    ],
)
def test_bad_plant_thrusters_named(sets, message):
    with pytest.raises(ValueError, match=message):
        load_scenario(SCENARIOS / CATAMARAN, sets)


def test_plant_thrusters_needs_a_thruster_layout():
    with pytest.raises(ValueError, match=r"plant_thrusters: the vessel file \(kambara\) has no thruster layout"):
        load_scenario(SCENARIOS / "kambara_linear_const.yaml", ["plant_thrusters=true"])


def test_thruster_report_counts_the_time_at_each_limit():
    th = (Thruster("port", -0.9, -0.4, 0.0, 239.0, 133.0), Thruster("starboard", -0.9, 0.4, 0.0, 239.0, 133.0))
    t = np.arange(0.0, 10.0 + 1e-9, 0.1)
    port = np.where((t >= 2.0 - 1e-9) & (t < 4.5 - 1e-9), 239.0, 50.0)  # 2.5 s ahead at the limit
    stbd = np.where((t >= 6.0 - 1e-9) & (t < 6.7 - 1e-9), -133.0, -10.0)  # 0.7 s astern at the limit
    stbd[-1] = -133.0  # the last sample holds for no time
    e = {x.name: x for x in thruster_report(t, {"port": port, "starboard": stbd}, th)}
    assert e["port"].time_forward == pytest.approx(2.5) and e["port"].time_reverse == 0.0
    assert e["starboard"].time_reverse == pytest.approx(0.7) and e["starboard"].time_forward == 0.0
    assert (e["port"].peak_forward, e["port"].peak_reverse) == (239.0, 0.0)
    assert (e["starboard"].peak_forward, e["starboard"].peak_reverse) == (0.0, 133.0)
    with pytest.raises(ValueError, match="thruster port: 3 forces for 101 times"):
        thruster_report(t, {"port": port[:3]}, th)
