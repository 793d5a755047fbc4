"""iqv-metrics on recordings of real runs: wall-clock stamps and scoring another odometry topic."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from rclpy.serialization import serialize_message

from iqv_metrics.bag.reader import build_manifest
from iqv_metrics.bag.writer import QosProfile, Rosbag2McapWriter
from iqv_metrics.evaluation import evaluate_cli
from iqv_metrics.evaluation.metrics import METRIC_KEYS, compute_metrics
from iqv_metrics.offline.engine import run
from iqv_vessel_sim import frames
from iqv_vessel_sim.ros import conversions as conv

from synth import STATE, short_scenario

T0_NS = 1_797_406_400_123_456_789  # a wall-clock instant (2026), the trajectory's start
QOS = [QosProfile(history="keep_last", depth=100)]


def _write(
    path: Path,
    scenario,
    series: dict,
    stamps_ns: np.ndarray,
    *,
    noisy: dict | None = None,
    ground_truth: tuple[np.ndarray, dict] | None = None,
    reference_at: int | None = None,
) -> None:
    """odom and controller/internals at ``stamps_ns`` (internals and odom from ``noisy`` where given),
    optionally /ground_truth/odom at its own stamps and one reference window starting at ``reference_at``."""
    names = [k for k in series if k not in STATE]
    w = Rosbag2McapWriter(path)
    w.add_manifest(build_manifest(scenario, "synthetic"))
    ch_odom = w.add_topic("/odom", "nav_msgs/msg/Odometry", offered_qos_profiles=QOS)
    ch_int = w.add_topic("/controller/internals", "sensor_msgs/msg/JointState", offered_qos_profiles=QOS)
    odom = conv.new_odometry("odom", "base_link")
    internals = conv.new_named_scalars(names)
    seen = noisy or series
    if reference_at is not None:
        ch_ref = w.add_topic("/reference", "trajectory_msgs/msg/MultiDOFJointTrajectory", offered_qos_profiles=QOS)
        pts = [
            conv.ReferencePoint(reference_at + j * 30_000_000, 0.0, 0.0, 0.4, 0.2, 0.0, 0.0, 0.46, 0.0, 0.0)
            for j in range(3)
        ]
        w.write(ch_ref, serialize_message(conv.encode_reference_window(pts, frames.ENU, "odom")), reference_at)
    for k, ns in enumerate(stamps_ns):
        ns = int(ns)
        conv.fill_odometry(odom, ns, frames.ENU, *(seen[c][k] for c in ("x", "y", "psi", "u", "v", "r")))
        w.write(ch_odom, serialize_message(odom), ns + 1000)
        conv.fill_named_scalars(internals, ns, [seen[n][k] for n in names])
        w.write(ch_int, serialize_message(internals), ns + 2000)
    if ground_truth is not None:
        ch_gt = w.add_topic("/ground_truth/odom", "nav_msgs/msg/Odometry", offered_qos_profiles=QOS)
        gt_ns, gt = ground_truth
        for k, ns in enumerate(gt_ns):
            conv.fill_odometry(odom, int(ns), frames.ENU, *(gt[c][k] for c in ("x", "y", "psi", "u", "v", "r")))
            w.write(ch_gt, serialize_message(odom), int(ns) + 3000)
    w.finish()


def _json(capsys, argv: list[str]) -> tuple[int, dict]:
    rc = evaluate_cli.main(argv)
    return rc, json.loads(capsys.readouterr().out)


@pytest.fixture(scope="module")
def engine_run():
    sc = short_scenario(duration=6.0)
    return sc, run(sc)


def test_wall_clock_recording_is_timed_from_the_trajectory_start(tmp_path: Path, capsys, engine_run) -> None:
    sc, res = engine_run
    n = len(res.series["t"])
    rng = np.random.default_rng(7)
    jitter_ns = rng.integers(-2_000_000, 2_000_000, n)  # +-2 ms, a loaded driver
    jitter_ns[0] = 0
    stamps = T0_NS + np.arange(n, dtype=np.int64) * 30_000_000 + jitter_ns
    path = tmp_path / "wall.mcap"
    _write(path, sc, res.series, stamps, reference_at=T0_NS)
    rc, out = _json(capsys, [str(path), "--json"])
    assert rc == 0, out["recording"]["warnings"]
    assert out["time_origin"] == pytest.approx(T0_NS * 1e-9, abs=1e-6)
    t = (stamps - T0_NS) * 1e-9
    assert out["t0"] == pytest.approx(0.0, abs=1e-12) and out["tf"] == pytest.approx(t[-1], abs=1e-9)
    d = np.diff(t)
    cov = out["coverage"]
    assert cov["expected"] is None and cov["gaps"] == [] and out["complete"] is True
    assert cov["period"] == pytest.approx(float(np.median(d)), abs=1e-12)
    assert cov["jitter_rms"] == pytest.approx(float(np.sqrt(np.mean((d - np.median(d)) ** 2))), rel=1e-9)
    assert cov["jitter_max"] == pytest.approx(float(np.max(np.abs(d - np.median(d)))), rel=1e-9)
    expected = compute_metrics({**res.series, "t": np.asarray(t, dtype=np.float64)}, sc.vessel)
    assert all(abs(out[k] - expected[k]) <= 1e-9 * abs(expected[k]) for k in METRIC_KEYS)
    # the text report: time since the start, the measured period, no "dt = ?"
    assert evaluate_cli.main([str(path)]) == 0
    text = capsys.readouterr().out
    period = re.search(r"sample period ([0-9.]+) ms measured \(jitter ([0-9.]+) ms rms", text)
    assert period and float(period[1]) == pytest.approx(cov["period"] * 1e3, rel=1e-3) and "dt = ?" not in text
    assert float(period[2]) == pytest.approx(cov["jitter_rms"] * 1e3, rel=1e-2)
    assert "after the trajectory's start (2026-" in text and "e+09" not in text
    # without a reference topic the first sample is t = 0
    _write(tmp_path / "noref.mcap", sc, res.series, stamps + 5_000_000_000)
    rc, out = _json(capsys, [str(tmp_path / "noref.mcap"), "--json"])
    assert rc == 0 and out["t0"] == 0.0 and out["time_origin"] == pytest.approx(T0_NS * 1e-9 + 5.0, abs=1e-6)


def test_wall_clock_gap_is_found_from_the_measured_period(tmp_path: Path, capsys, engine_run) -> None:
    sc, res = engine_run
    n = len(res.series["t"])
    keep = np.ones(n, dtype=bool)
    keep[80:90] = False  # the driver stalled for 0.3 s
    series = {k: v[keep] for k, v in res.series.items()}
    stamps = T0_NS + np.arange(n, dtype=np.int64)[keep] * 30_000_000
    _write(tmp_path / "stall.mcap", sc, series, stamps)
    rc, out = _json(capsys, [str(tmp_path / "stall.mcap"), "--json"])
    assert rc == 4 and out["complete"] is False
    assert out["coverage"]["gaps"] == [[pytest.approx(79 * 0.03), pytest.approx(90 * 0.03)]]


def test_odom_topic_scores_the_ground_truth(tmp_path: Path, capsys, engine_run) -> None:
    sc, res = engine_run
    s = res.series
    n = len(s["t"])
    dt_ns = int(round(sc.dt * 1e9))
    stamps = np.arange(n, dtype=np.int64) * dt_ns
    # the controller saw noisy odometry: its logged errors carry the noise
    rng = np.random.default_rng(3)
    nx, ny = rng.normal(0.0, 0.3, n), rng.normal(0.0, 0.3, n)
    noisy = dict(s)
    noisy["x"], noisy["y"] = s["x"] + nx, s["y"] + ny
    noisy["x_E"], noisy["y_E"] = s["x_E"] + nx, s["y_E"] + ny
    c, sn = np.cos(s["psi"]), np.sin(s["psi"])
    noisy["x_e"], noisy["y_e"] = c * noisy["x_E"] + sn * noisy["y_E"], -sn * noisy["x_E"] + c * noisy["y_E"]
    # the ground truth at twice the rate, shifted by a quarter step (its own clock): the true states at
    # the controller's stamps are reproduced by linear interpolation exactly where the truth is linear,
    # so give it the midpoints of the true samples
    gt_ns = np.concatenate([stamps, stamps[:-1] + dt_ns // 2])
    order = np.argsort(gt_ns)
    gt = {}
    for k in ("x", "y", "psi", "u", "v", "r"):
        mid = 0.5 * (s[k][:-1] + s[k][1:])
        gt[k] = np.concatenate([s[k], mid])[order]
    path = tmp_path / "gt.mcap"
    _write(path, sc, s, stamps, noisy=noisy, ground_truth=(gt_ns[order], gt))
    rc, seen = _json(capsys, [str(path), "--json"])
    rc_gt, truth = _json(capsys, [str(path), "--json", "--odom-topic", "/ground_truth/odom"])
    assert rc == rc_gt == 0 and truth["odom_topic"] == "/ground_truth/odom"
    true_metrics = compute_metrics(s, sc.vessel)
    for k in METRIC_KEYS:
        assert abs(truth[k] - true_metrics[k]) <= 1e-9 * abs(true_metrics[k]), k
    # by default the controller's own (noisy) odometry and errors are scored
    noisy_metrics = compute_metrics(noisy, sc.vessel)
    for k in METRIC_KEYS:
        assert abs(seen[k] - noisy_metrics[k]) <= 1e-9 * abs(noisy_metrics[k]), k
    assert max(abs(seen[k] - truth[k]) / abs(truth[k]) for k in ("MIA_xE", "MIA_yE", "RMS_e")) > 1e-3
    assert evaluate_cli.main([str(path), "--odom-topic", "/nowhere"]) == 2
    assert "no odometry topic (/nowhere)" in capsys.readouterr().err
