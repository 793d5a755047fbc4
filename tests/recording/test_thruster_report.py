"""iqv-metrics' per-thruster limit report on recordings, against runs whose thrusters saturate for a known time.

Catamaran closed form: a pure surge demand X gives f_port = f_starboard = X/2, so
X = 600 N holds both propellers at their 239 N forward limit and X = -300 N at
their 133 N reverse limit for exactly as long as the demand lasts.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")

from rclpy.serialization import serialize_message
from std_msgs.msg import Float64

from iqv_metrics.bag.writer import QosProfile
from iqv_metrics.evaluation import evaluate_cli
from iqv_metrics.offline.engine import run

from synth import short_scenario, write_run

DT = 0.05  # s, the catamaran scenario's
AHEAD = (2.0, 4.5)  # s, X = 600 N: both propellers at 239 N for 2.5 s
ASTERN = (6.0, 6.7)  # s, X = -300 N: both at -133 N for 0.7 s


def designed_run(tmp_path: Path, tamper_applied: bool = False) -> Path:
    sc = short_scenario("catamaran_circle", 10.0, plant_thrusters="true", plant_saturation="false")
    res = run(sc)
    s = res.series
    t = s["t"]
    ahead = (t >= AHEAD[0] - 1e-9) & (t < AHEAD[1] - 1e-9)
    astern = (t >= ASTERN[0] - 1e-9) & (t < ASTERN[1] - 1e-9)
    s["tau_u"] = np.where(ahead, 600.0, np.where(astern, -300.0, 100.0))
    s["tau_r"] = np.zeros_like(t)
    s["tau_u_applied"] = np.where(ahead, 478.0, np.where(astern, -266.0, 100.0))  # the achieved wrench
    s["tau_r_applied"] = np.zeros_like(t)
    if tamper_applied:
        s["tau_u_applied"][30] += 50.0
    path = tmp_path / "designed.mcap"
    write_run(path, sc, res)
    return path


def test_simulator_run_with_plant_thrusters_reports_the_known_saturation(tmp_path, capsys):
    ev = evaluate_cli.evaluate_recording(designed_run(tmp_path))
    assert ev.thruster_source == "reallocated"
    got = {e.name: e for e in ev.thruster_limits}
    for name in ("port", "starboard"):
        assert got[name].time_forward == pytest.approx(AHEAD[1] - AHEAD[0], abs=1e-9)
        assert got[name].time_reverse == pytest.approx(ASTERN[1] - ASTERN[0], abs=1e-9)
        assert (got[name].peak_forward, got[name].peak_reverse) == pytest.approx((239.0, 133.0))
    assert not [w for w in ev.warnings if "wrench_applied differs" in w]
    rc = evaluate_cli.main([str(tmp_path / "designed.mcap"), "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out["thrusters"]["source"] == "reallocated"
    assert out["thrusters"]["entries"][0]["time_forward"] == pytest.approx(2.5)
    assert evaluate_cli.main([str(tmp_path / "designed.mcap")]) == 0
    text = capsys.readouterr().out
    assert "the vessel's real envelope (the recorded command allocated again" in text and "2.500 (25.0 %)" in text


def test_a_wrench_applied_that_is_not_the_allocation_is_warned_about(tmp_path):
    ev = evaluate_cli.evaluate_recording(designed_run(tmp_path, tamper_applied=True))
    assert [w for w in ev.warnings if "wrench_applied differs from the re-allocated command at t = 1.5 s" in w]


def test_allocator_topics_are_used_on_their_receive_times(tmp_path):
    sc = short_scenario("catamaran_circle", 5.0)  # a run without plant_thrusters: only the topics can tell
    log0 = 1_700_000_000_000_000_000
    period = 50_000_000  # ns

    def thruster_topics(w):
        qos = [QosProfile(depth=10)]
        port = w.add_topic("/thrusters/port/cmd", "std_msgs/msg/Float64", offered_qos_profiles=qos)
        stbd = w.add_topic("/thrusters/starboard/cmd", "std_msgs/msg/Float64", offered_qos_profiles=qos)
        for k in range(101):  # 5 s of commands at 20 Hz
            t = k * period * 1e-9
            fp = 239.0 if 1.0 - 1e-9 <= t < 3.5 - 1e-9 else 100.0  # 2.5 s ahead at the limit
            fs = -133.0 if 2.0 - 1e-9 <= t < 2.4 - 1e-9 else 40.0  # 0.4 s astern at the limit
            for ch, f in ((port, fp), (stbd, fs)):
                w.write(ch, serialize_message(Float64(data=f)), log0 + k * period, log0 + k * period, k + 1)

    path = tmp_path / "driver.mcap"
    write_run(path, sc, extra=thruster_topics)
    ev = evaluate_cli.evaluate_recording(path)
    assert ev.thruster_source == "topics"
    got = {e.name: e for e in ev.thruster_limits}
    assert got["port"].time_forward == pytest.approx(2.5, abs=1e-9) and got["port"].time_reverse == 0.0
    assert got["starboard"].time_reverse == pytest.approx(0.4, abs=1e-9) and got["starboard"].time_forward == 0.0
    assert got["port"].duration == pytest.approx(5.0)


def test_no_source_no_per_thruster_report(tmp_path):
    path = tmp_path / "plain.mcap"
    write_run(path, short_scenario("catamaran_circle", 2.0))
    ev = evaluate_cli.evaluate_recording(path)
    assert ev.thruster_limits == [] and ev.thruster_source is None


def test_recording_of_a_saturating_engine_run_reports_what_the_engine_counted(tmp_path):
    sc = short_scenario(
        "catamaran_circle",
        20.0,
        plant_thrusters="true",
        plant_saturation="false",
        **{"controller.anti_windup": "false", "start_pose": "[20.0, 5.0, 0.0]"},
    )
    res = run(sc)
    assert res.ok and any(e.time_forward > 0 and e.time_reverse > 0 for e in res.thruster_limits)
    path = tmp_path / "saturating.mcap"
    write_run(path, sc, res)
    ev = evaluate_cli.evaluate_recording(path)
    assert ev.thruster_source == "reallocated"
    for a, b in zip(ev.thruster_limits, res.thruster_limits, strict=True):
        assert (a.name, a.time_forward, a.time_reverse) == (
            b.name,
            pytest.approx(b.time_forward, abs=1e-9),
            pytest.approx(b.time_reverse, abs=1e-9),
        )
