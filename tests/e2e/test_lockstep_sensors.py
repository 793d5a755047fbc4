"""The loop's imperfections through the node set: a noisy, drifting, latent 20 Hz controller on a 100 Hz
plant with dropped samples, a dead zone and the thrust box, lockstep over DDS, equals the offline sampled
run of the same seed (metrics to 1e-12 relative, the true state sample for sample), and the metrics score
the true state.

The simulator publishes the measurement on odom every fifth step and the plant's state on odom_true every
step; the experiment's series is odom_true's, its pose errors recomputed from it, and iqv-metrics
scores a recording's odom_true by default.
"""

from __future__ import annotations

import numpy as np
import pytest

from iqv_metrics.evaluation.evaluate_cli import evaluate_recording
from iqv_metrics.offline import engine
from iqv_metrics.scenario import load_scenario

from e2e_util import SCENARIOS, describe, max_rel_diff, offline_metrics, run_nodes

SENSORS = (
    "sensors={seed: 11, position_noise: 0.3, position_drift: 0.2, position_drift_tau: 20.0, "
    "heading_noise: 0.0087, velocity_noise: 0.05, yaw_rate_noise: 0.01, latency: 0.1, dropout: 0.05}"
)
SETS = [
    "dt=0.01",
    "control_period=0.05",
    SENSORS,
    "actuators={deadband_tau_u: 1.0, deadband_tau_r: 0.2}",
    # the thrust box keeps the latent loop plausible (without it Kambara's paper gains reach 14 m/s here,
    # and the controller node rejects such odometry where the engine has no such guard)
    "plant_saturation=true",
]


def _check(tmp_path, duration: float) -> None:
    sets = [f"duration={duration}", *SETS]
    res = run_nodes("kambara_cycloid_var", tmp_path, sets, record=True)
    assert res.ok, describe(res)
    assert int(res.sim_stats["timeouts"]) == 0, describe(res)
    sc = res.scenario
    assert sc.control_steps == 5 and sc.sensors is not None and sc.sensors.latency_steps == 10
    assert int(res.sim_stats["steps"]) == sc.steps == round(duration * 100)
    offline = offline_metrics("kambara_cycloid_var", sets)
    worst, key = max_rel_diff(res.metrics, offline)
    print(f"noisy 20 Hz loop on a 100 Hz plant: max relative difference {worst:.3g} ({key})")
    assert worst <= 1e-12, f"{key}: node set {res.metrics[key]!r} vs offline {offline[key]!r}"
    # the series: the controller's samples (every fifth step), of the true state (odom_true), as the engine logs them
    run = engine.run(load_scenario(SCENARIOS / "kambara_cycloid_var.yaml", sets))
    assert res.series is not None
    got, off = res.series.series, run.series
    assert len(got["t"]) == len(off["t"]) == round(duration * 20) + 1
    for name in ("t", "x", "y", "psi", "u", "r", "x_E", "y_e", "tau_u", "tau_r"):
        assert np.max(np.abs(got[name] - off[name])) <= 1e-12 * max(1.0, float(np.max(np.abs(off[name])))), name
    # the recording (recorder_node): iqv-metrics scores its odom_true by default, as the experiment did
    assert res.recording is not None and res.recording_error is None, res.recording_error
    ev = evaluate_recording(res.recording)
    assert ev.odom_topic.lstrip("/") == "odom_true"
    worst, key = max_rel_diff(ev.metrics, offline)
    assert worst <= 1e-12, f"{key}: recording {ev.metrics[key]!r} vs offline {offline[key]!r}"
    measured = evaluate_recording(res.recording, odom_topic="odom")  # what the controller saw: another score
    assert measured.metrics["RMS_e"] != ev.metrics["RMS_e"]
    # the noise acted: the same run without sensors tracks differently
    ideal = offline_metrics("kambara_cycloid_var", [s for s in sets if not s.startswith("sensors")])
    assert abs(ideal["RMS_e"] - offline["RMS_e"]) > 1e-3 * ideal["RMS_e"]


def test_noisy_latent_20hz_loop_lockstep_equals_offline(tmp_path):
    _check(tmp_path, 5.0)


@pytest.mark.full  # 20 s of the loop (2,000 plant steps, 400 round trips): the long tier
def test_noisy_latent_20hz_loop_lockstep_equals_offline_over_20_s(tmp_path):
    _check(tmp_path, 20.0)


@pytest.mark.full  # through the thrusters: the long tier
def test_thrusters_dead_zone_and_sensors_lockstep_equals_offline(tmp_path):
    """The catamaran through its propellers (allocation, lag) with a 40 N dead zone per propeller, 20 Hz
    control on a 100 Hz plant and GNSS-grade sensors."""
    sets = [
        "duration=10",
        "dt=0.01",
        "control_period=0.05",
        "plant_thrusters={yaw_weight: 2.0}",
        # the node's anti-windup reads wrench_applied, the engine's its own box (test_lockstep_thrusters.py)
        "controller.anti_windup=false",
        "actuators={thruster_deadband: 40.0}",
        "sensors={seed: 3, position_noise: 0.3, heading_noise: 0.0087, velocity_noise: 0.05, latency: 0.1}",
    ]
    res = run_nodes("catamaran_circle", tmp_path, sets)
    assert res.ok, describe(res)
    assert int(res.sim_stats["timeouts"]) == 0, describe(res)
    offline = offline_metrics("catamaran_circle", sets)
    worst, key = max_rel_diff(res.metrics, offline)
    print(f"catamaran, thruster dead zone and sensors: max relative difference {worst:.3g} ({key})")
    assert worst <= 1e-12, f"{key}: node set {res.metrics[key]!r} vs offline {offline[key]!r}"
    plain = offline_metrics("catamaran_circle", [s for s in sets if not s.startswith("actuators")])
    assert plain["RMS_e"] != offline["RMS_e"]
