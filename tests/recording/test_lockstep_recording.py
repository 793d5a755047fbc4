"""A lockstep run of the node set, recorded by recorder_node (iqv-experiment records every run):

- iqv-metrics on the recording gives the offline ``sampled`` metrics of the same scenario to 1e-9;
- the use case of replay: the controller re-run open loop against the recorded odometry (and the
  recorded reference and /clock) reproduces the recorded commands.
"""

from __future__ import annotations

import os
import time

import pytest

pytest.importorskip("rclpy")

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from iqv_metrics.bag.reader import read_recording
from iqv_metrics.evaluation.evaluate_cli import evaluate_recording
from iqv_metrics.evaluation.metrics import METRIC_KEYS
from iqv_metrics.offline import engine

from procs import ROOT, NodeProcess, child_env, wait_until

SCENARIO = ROOT / "config" / "scenarios" / "kambara_cycloid_var.yaml"
DURATION = 6.0  # s: 200 steps of 0.03 s


@pytest.fixture(scope="module")
def lockstep_run(tmp_path_factory):
    from iqv_metrics.nodeset.experiment import run_experiment

    try:
        from iqv_metrics.nodeset.processes import executable_path

        executable_path("iqv_metrics", "recorder_node")
    except (ValueError, ImportError) as exc:
        pytest.skip(f"the workspace is not built (colcon): {exc}")
    out = tmp_path_factory.mktemp("lockstep")
    result = run_experiment(
        SCENARIO, [f"duration={DURATION}"], out, domain_id=int(os.environ["ROS_DOMAIN_ID"]), command_timeout=10.0
    )  # a loaded machine slows lockstep down, never changes it
    assert result.ok, (result.error, result.problems, result.recording_error)
    assert result.recording is not None and result.recording.is_file()
    return result


@pytest.mark.full  # ~7 s with the run; tests/e2e/test_lockstep_sensors.py evaluates a recorded run in the default tier
def test_recording_gives_the_offline_sampled_metrics(lockstep_run) -> None:
    offline = engine.run(lockstep_run.scenario)
    assert lockstep_run.scenario.coupling == "sampled" and offline.ok
    ev = evaluate_recording(lockstep_run.recording)
    assert ev.ok and not ev.warnings, ev.warnings
    assert len(ev.series["t"]) == lockstep_run.scenario.steps + 1
    for k in METRIC_KEYS:
        rel = abs(ev.metrics[k] - offline.metrics[k]) / abs(offline.metrics[k])
        assert rel < 1e-9, (k, ev.metrics[k], offline.metrics[k])
    assert lockstep_run.recording_metrics == ev.metrics  # what iqv-experiment reported from the file
    rec = read_recording(lockstep_run.recording)
    assert rec.has_summary and not rec.truncated
    man = rec.manifest()
    assert man is not None
    assert man["scenario"] == "kambara_cycloid_var" and man["duration"] == DURATION
    assert man["pacing"] == "lockstep" and man["scenario_file"].endswith("kambara_cycloid_var.yaml")


@pytest.mark.full  # ~7 s
def test_open_loop_controller_rerun_reproduces_the_recorded_commands(lockstep_run, ros_node) -> None:
    """Replay odom, reference and /clock into a fresh controller_node (same parameters) and compare
    the commands it computes, sample by sample, with the recorded ones. The replay goes by the
    publishers' timestamps and waits for the controller's answer to each odometry sample
    (lockstep_reply), so no sample is lost however loaded the machine is."""
    from sensor_msgs.msg import JointState

    from iqv_metrics.nodeset.processes import executable_path

    rec = read_recording(lockstep_run.recording)
    recorded: dict[int, dict[str, float]] = {}
    for _raw, msg in rec.decoded("/controller/internals"):
        stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        recorded.setdefault(stamp, dict(zip(msg.name, msg.position, strict=True)))
    got: dict[int, dict[str, float]] = {}

    def on_internals(msg) -> None:
        stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        got.setdefault(stamp, dict(zip(msg.name, msg.position, strict=True)))

    qos = QoSProfile(  # the internals are volatile: the controller waits for this subscription (below)
        depth=1000,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
        history=HistoryPolicy.KEEP_LAST,
    )
    ros_node.create_subscription(JointState, "/controller/internals", on_internals, qos)

    import subprocess

    params = lockstep_run.out_dir / "params" / "iqv_controller.yaml"
    exe = executable_path("iqv_controller", "controller_node")
    # the run's parameters; the start-up wait is for this test's subscription instead of the run's recorders
    ctrl = subprocess.Popen(
        [str(exe), "--ros-args", "--params-file", str(params), "-p", "wait_for_subscribers:=1"],
        env=child_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    replay = None
    try:
        replay = NodeProcess(
            "iqv_metrics.bag.replay_node",
            {
                "recording": str(lockstep_run.recording),
                "rate": 1.0,
                "timing": "publish_time",
                "topics": ["/odom", "/reference", "/clock"],
                "lockstep_reply": "/wrench_cmd",
                "wait_for_topics": ["/odom", "/reference", "/clock"],
                "wait_timeout": 20.0,
            },
        )
        spin = lambda: ros_node.test_executor.spin_once(timeout_sec=0.02)  # noqa: E731
        wait_until(lambda: replay.proc.poll() is not None, 60.0, spin, "the replay to finish")
        assert replay.wait() == 0, replay.output
        end = time.monotonic() + 10.0
        while not set(recorded) <= set(got) and time.monotonic() < end:
            spin()
    finally:
        if replay is not None:
            replay.kill()
        ctrl.send_signal(2)
        try:
            out, _ = ctrl.communicate(timeout=10.0)
        except subprocess.TimeoutExpired:
            ctrl.kill()
            out, _ = ctrl.communicate()
    missing = sorted(set(recorded) - set(got))
    assert not missing, (
        f"{len(missing)} of {len(recorded)} samples unanswered, first {missing[:5]}",
        out[-3000:],
        replay.output[-2000:] if replay is not None else "",
    )
    worst = 0.0
    for stamp, values in recorded.items():
        for name in ("tau_u", "tau_r", "S1", "S2", "f_u_hat", "f_zeta3_hat"):
            a, b = got[stamp][name], values[name]
            worst = max(worst, abs(a - b) / max(abs(b), 1e-12))
    assert worst < 1e-12, worst


@pytest.mark.full  # a slow replay into a recorder killed half way; test_recorder_node covers SIGKILL in seconds
def test_sigkilled_recorder_file_is_evaluated_over_what_it_holds(lockstep_run, ros_node, tmp_path) -> None:
    """Replay the lockstep run into a fresh recorder, SIGKILL the recorder half way, evaluate its file."""
    import signal

    import numpy as np

    from iqv_metrics.evaluation.metrics import compute_metrics

    killed = tmp_path / "killed.mcap"
    recorder = NodeProcess(
        "iqv_metrics.bag.recorder_node",
        {
            "output": str(killed),
            "flush_interval": 0.1,
            "topics": ["/odom", "/controller/internals", "/wrench_applied"],
            "manifest_file": str(lockstep_run.out_dir / "manifest.json"),
        },
    )
    replay = None
    try:
        recorder.wait_for("topics subscribed")
        src = read_recording(lockstep_run.recording)
        first = min(m.publish_time for m in src.messages)
        first_odom = min(m.publish_time for m in src.messages if m.topic == "/odom")
        replay = NodeProcess(
            "iqv_metrics.bag.replay_node",
            {
                "recording": str(lockstep_run.recording),
                "rate": 0.25,
                "timing": "publish_time",
                "start_offset": max(0.0, (first_odom - first) * 1e-9 - 0.001),
                "clock": "none",
                "topics": ["/odom", "/controller/internals", "/wrench_applied"],
                "wait_for_topics": ["/odom", "/controller/internals", "/wrench_applied"],
            },
        )
        # kill once a few chunks are on disk, long before the replay ends
        wait_until(lambda: killed.exists() and killed.stat().st_size > 60_000, 30.0, what="chunks on disk")
        os.killpg(recorder.proc.pid, signal.SIGKILL)
        recorder.proc.wait(timeout=5.0)
    finally:
        recorder.kill()
        if replay is not None:
            replay.kill()
    rec = read_recording(killed)
    assert rec.truncated and not rec.has_summary
    ev = evaluate_recording(killed)
    n = len(ev.series["t"])
    full = engine.run(lockstep_run.scenario).series
    assert 2 < n < len(full["t"]), n
    assert np.allclose(ev.series["t"], full["t"][:n], rtol=0, atol=1e-12)
    expected = compute_metrics({k: v[:n] for k, v in full.items()}, lockstep_run.scenario.vessel)
    for k in METRIC_KEYS:
        assert abs(ev.metrics[k] - expected[k]) <= 1e-9 * abs(expected[k]), k
    assert any("incomplete" in w for w in ev.warnings)
