"""The launch tier: the real ``ros2`` command line, ``ros2 launch`` and ``launch_testing`` against the nodes.

The tools are the machine's (a stock ROS 2 install: ``ros2`` on PATH) or else the ones
tools/bootstrap.sh installs from ../shared/ros2-tools into .venv/ros2-tools (tools/ros-env puts
them on PATH). Without either every test here skips, saying so; under CI a skip fails the run
(tests/suite_rules.py), so CI always runs them.

- ``launch_test`` of tests/nodes/launch_sim_nodeset.py: sim.launch.py in real time; odom,
  wrench_cmd, /tf and the markers flow, /tf is the odometry, every viewer topic exists, exit 0;
- ``ros2 launch`` of each launch file: sim.launch.py in lockstep with recorder_node (the run
  completes and is recorded with its manifest), replay.launch.py of that recording (/tf from
  the replayed odometry, the launch ends by itself), real_vessel.launch.py against the test
  driver (tests/nodes/fake_driver.py: commands flow through the allocator; the long tier) with
  ``ros2 param set`` on its controller (a gain changed; a bad one refused with the node's reason); each
  stopped with SIGINT (the simulated set with Ctrl-C as a terminal sends it, to the whole
  group: each node gets it from the terminal and again from ros2 launch) and exiting 0 with
  no traceback;
- ``ros2 run`` of the controller with its installed params file, driven by ``ros2 lifecycle``, and
  ``ros2 param set`` on it (a gain changed; a bad one refused with the node's reason).
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from node_harness import Probe, fresh_domain, node_env, wait_for

HERE = Path(__file__).resolve().parent
WHERE = "a ROS 2 installation, or ../shared/ros2-tools installed by tools/bootstrap.sh (tools/ros-env)"


def tool(name: str) -> str:
    path = shutil.which(name)
    if path is None:
        pytest.skip(f"{name} not found: the launch tier needs {WHERE}")
    return path


class Command:
    """A ROS tool in its own session (its own process group, as a terminal's foreground job), logged to a file."""

    def __init__(self, args: list[str], env: dict[str, str], log: Path) -> None:
        self.log = log
        with open(log, "wb") as out:
            self.popen = subprocess.Popen(
                args, env=env, stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, start_new_session=True
            )

    def text(self) -> str:
        return self.log.read_text(errors="replace")

    def wait_text(self, needle: str, timeout: float) -> None:
        try:
            wait_for(lambda: needle in self.text() or self.popen.poll() is not None, timeout, repr(needle))
        except AssertionError:
            raise AssertionError(f"{needle!r} not seen within {timeout} s:\n{self.text()[-4000:]}") from None
        assert needle in self.text(), f"exited ({self.popen.returncode}) before {needle!r}:\n{self.text()[-4000:]}"

    def interrupt(self, timeout: float = 30.0, group: bool = False) -> int:
        """SIGINT and the exit code; killed (and the test failed) if it does not stop. ``group``: to the
        whole process group, as a terminal's Ctrl-C (``ros2 run`` leaves it to its node to get it so);
        else to the tool alone (``ros2 launch`` sends it on to each node)."""
        if self.popen.poll() is None:
            if group:
                os.killpg(self.popen.pid, signal.SIGINT)
            else:
                self.popen.send_signal(signal.SIGINT)
        return self.wait(timeout)

    def wait(self, timeout: float) -> int:
        try:
            return self.popen.wait(timeout)
        except subprocess.TimeoutExpired:
            os.killpg(self.popen.pid, signal.SIGKILL)
            self.popen.wait()
            raise AssertionError(f"did not exit within {timeout} s:\n{self.text()[-4000:]}") from None


def run_cli(ros2: str, env: dict[str, str], *args: str, patience: float = 20.0) -> subprocess.CompletedProcess[str]:
    """``ros2 ARGS``; again while the CLI's graph does not know the node yet (discovery), up to ``patience`` s."""
    end = time.monotonic() + patience
    while True:
        got = subprocess.run(
            [ros2, *args], env=env, capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL
        )
        if "Node not found" not in got.stderr or time.monotonic() > end:
            return got
        time.sleep(0.2)


def assert_clean(cmd: Command, code: int) -> None:
    text = cmd.text()
    assert code == 0, f"exit code {code}:\n{text[-4000:]}"
    assert "process has died" not in text and "Traceback" not in text, text[-4000:]


@pytest.fixture
def env() -> dict[str, str]:
    return node_env(fresh_domain())


@pytest.mark.timeout(150)
def test_launch_testing_sim_node_set(env: dict[str, str], tmp_path: Path) -> None:
    launch_test = tool("launch_test")
    proc = subprocess.run(
        [launch_test, str(HERE / "launch_sim_nodeset.py")],
        env=env,
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=140,
        stdin=subprocess.DEVNULL,
    )
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out[-6000:]
    ran = [int(n) for n in re.findall(r"^Ran (\d+) tests? in", out, flags=re.MULTILINE)]
    assert ran == [2, 1] and "FAILED" not in out, out[-6000:]  # two tests on the running set, one on the exits


@pytest.mark.timeout(150)
def test_ros2_launch_sim_recorded_then_replay(env: dict[str, str], tmp_path: Path) -> None:
    ros2 = tool("ros2")
    from nav_msgs.msg import Odometry
    from tf2_msgs.msg import TFMessage

    from iqv_metrics.bag.reader import read_recording

    recording = tmp_path / "run.mcap"
    sim = Command(
        [ros2, "launch", "iqv_metrics", "sim.launch.py", "record:=true", f"recording:={recording}", "duration:=1.5"],
        env,
        tmp_path / "sim.log",
    )
    sim.wait_text("run complete at t = 1.5", 60.0)
    assert "[recorder_node-1]: process started" in sim.text()  # recorder first: it sees t_0
    assert_clean(sim, sim.interrupt(group=True))  # Ctrl-C in a terminal: every node gets two SIGINTs
    rec = read_recording(recording)
    odom = rec.decoded(rec.find_topic("odom") or "odom")
    stamps = sorted({m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in odom})
    assert stamps == [k * 30_000_000 for k in range(51)]  # t_k = k dt, k = 0..n, n = 1.5 / 0.03
    manifest = rec.manifest()
    assert manifest is not None and (manifest["scenario"], manifest["duration"]) == ("kambara_cycloid_var", 1.5)

    probe = Probe(int(env["ROS_DOMAIN_ID"]))
    try:
        tf = probe.listen("/tf", TFMessage)
        replayed = probe.listen("/odom", Odometry)
        replay = Command(
            [ros2, "launch", "iqv_metrics", "replay.launch.py", f"recording:={recording}", "wait_for:=/odom,/tf"],
            env,
            tmp_path / "replay.log",
        )
        code = replay.wait(60.0)  # the playback ends, and with it the launch
    finally:
        probe.close()
    assert_clean(replay, code)
    assert "replay finished" in replay.text()
    assert len(replayed) >= 40 and len(tf) >= 40, (len(replayed), len(tf))
    poses = {(o.header.stamp.sec, o.header.stamp.nanosec): o.pose.pose.position for o in replayed}
    for msg in tf:
        t = msg.transforms[0]
        assert (t.header.frame_id, t.child_frame_id) == ("odom", "base_link")
        p = poses[(t.header.stamp.sec, t.header.stamp.nanosec)]
        assert (t.transform.translation.x, t.transform.translation.y) == (p.x, p.y)


@pytest.mark.full  # ~25 s (a wall-clock driver, three ros2 param calls); the default tier's ros2 param set: below
@pytest.mark.timeout(120)
def test_ros2_launch_real_vessel_then_param_set(env: dict[str, str], tmp_path: Path) -> None:
    ros2 = tool("ros2")
    from geometry_msgs.msg import WrenchStamped
    from std_msgs.msg import Float64

    driver_args = ["--vessel", "catamaran_usv.yaml", "--start", "9.0", "-1.0", "1.5708", "--rate", "20"]
    driver_args += ["--truth", str(tmp_path / "truth.jsonl")]
    driver = Command([sys.executable, str(HERE / "fake_driver.py"), *driver_args], env, tmp_path / "driver.log")
    probe = Probe(int(env["ROS_DOMAIN_ID"]))
    launched = None
    try:
        wrench = probe.listen("/wrench_cmd", WrenchStamped)
        thrust = probe.listen("/thrusters/port/cmd", Float64)
        launched = Command(
            [ros2, "launch", "iqv_metrics", "real_vessel.launch.py", "record:=false"], env, tmp_path / "real.log"
        )
        wait_for(lambda: len(wrench) >= 10 and len(thrust) >= 10, 60.0, "wrench_cmd and thruster commands")
        text = launched.text()
        for exe in ("thrust_allocator_node", "controller_node", "trajectory_node"):
            assert f"[{exe}-" in text, text[-4000:]
        assert "vessel_sim_node" not in text
        # ros2 param against the running controller: a gain changed, a bad one refused with the reason
        name = "/iqv_controller"
        got = run_cli(ros2, env, "param", "set", name, "gains.k_x", "0.6", "--no-daemon")
        assert "Set parameter successful" in got.stdout, got
        got = run_cli(ros2, env, "param", "set", name, "gains.k_x", "-5.0", "--no-daemon")
        assert "Setting parameter failed" in got.stderr and "gains.k_x" in got.stderr, got  # (ros2 param exits 0)
        got = run_cli(ros2, env, "param", "get", name, "gains.k_x", "--no-daemon")
        assert got.stdout.split()[-1] == "0.6", got  # the first landed, the refused one did not
        code = launched.interrupt()
    finally:
        probe.close()
        if launched is not None and launched.popen.poll() is None:
            launched.interrupt()
        driver.interrupt(group=True)
    assert_clean(launched, code)


@pytest.mark.timeout(120)
def test_ros2_run_then_ros2_lifecycle_and_param_set(env: dict[str, str], tmp_path: Path) -> None:
    ros2 = tool("ros2")
    from ament_index_python.packages import get_package_share_directory

    params = Path(get_package_share_directory("iqv_controller")) / "config" / "nodes" / "kambara_controller.yaml"
    assert params.is_file()
    node = Command(
        [ros2, "run", "iqv_controller", "controller_node", "--ros-args", "--params-file", str(params),
         "-p", "autostart:=false", "-p", "use_sim_time:=false"],
        env,
        tmp_path / "controller.log",
    )  # fmt: skip
    try:
        name = "/iqv_controller"
        got = run_cli(ros2, env, "lifecycle", "get", name, "--no-daemon", patience=30.0)
        assert got.stdout.startswith("unconfigured"), (got, node.text())
        got = run_cli(ros2, env, "lifecycle", "set", name, "configure", "--no-daemon")
        assert "Transitioning successful" in got.stdout, got
        node.wait_text("configured: IQV controller", 10.0)  # the node's own word: its vessel and gains loaded
        # ros2 param set on the running node: a gain changed, and a bad one refused with the node's reason
        got = run_cli(ros2, env, "param", "set", name, "gains.k_x", "0.6", "--no-daemon")
        assert "Set parameter successful" in got.stdout, got
        got = run_cli(ros2, env, "param", "set", name, "gains.k_x", "-5.0", "--no-daemon")
        assert "Setting parameter failed" in got.stderr and "gains.k_x" in got.stderr, got  # (ros2 param exits 0)
    finally:
        code = node.interrupt(group=True)
    assert code == 0, node.text()[-4000:]
    assert "Traceback" not in node.text(), node.text()[-4000:]
