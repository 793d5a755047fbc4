"""colcon-build the workspace into a fresh install space, resolve each executable through
ament_index_python (what ``ros2 run`` does), start it with ``--ros-args --params-file`` and see it
publish; SIGINT stops each with exit code 0."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

from iqv_metrics.nodeset import processes

from node_harness import ROOT, Probe, fresh_domain, wait_for

EXECUTABLES = {
    "sim": ("iqv_vessel_sim", "vessel_sim_node", "kambara_sim.yaml"),
    "trajectory": ("iqv_trajectory", "trajectory_node", "cycloid_trajectory.yaml"),
    "controller": ("iqv_controller", "controller_node", "kambara_controller.yaml"),
}


def _without_workspace(value: str) -> str:
    keep = [p for p in value.split(os.pathsep) if p and not p.startswith(str(ROOT / "install"))]
    return os.pathsep.join(keep)


def sourced_env(install: Path) -> dict[str, str]:
    """This environment minus the checkout's install space, plus ``source <install>/setup.bash``."""
    env = dict(os.environ)
    for key in ("AMENT_PREFIX_PATH", "PYTHONPATH", "PATH", "COLCON_PREFIX_PATH", "LD_LIBRARY_PATH"):
        if key in env:
            env[key] = _without_workspace(env[key])
    venv = env.get("VIRTUAL_ENV", "")
    script = f'export AMENT_PREFIX_PATH="{venv}"; source "{install}/setup.bash"; env -0'
    out = subprocess.run(["bash", "-c", script], env=env, capture_output=True, check=True, timeout=60).stdout
    return dict(item.split("=", 1) for item in out.decode().split("\0") if "=" in item)


@pytest.fixture(scope="module")
def install(tmp_path_factory):
    colcon = shutil.which("colcon")
    if colcon is None:
        pytest.skip("colcon is not installed (run inside tools/ros-env)")
    base = tmp_path_factory.mktemp("ws")
    proc = subprocess.run(
        [
            colcon,
            "--log-base",
            str(base / "log"),
            "build",
            "--base-paths",
            str(ROOT / "src"),
            "--build-base",
            str(base / "build"),
            "--install-base",
            str(base / "install"),
            "--event-handlers",
            "status-",
        ],
        cwd=base,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return base / "install"


@pytest.mark.full  # ~8 s: a second colcon build
def test_build_resolve_start_and_publish(install, tmp_path):
    env = sourced_env(install)
    code = (
        "import sys\nfrom ament_index_python.packages import get_package_prefix\n"
        "for p in sys.argv[1:]: print(get_package_prefix(p))"
    )
    pkgs = [v[0] for v in EXECUTABLES.values()]
    prefixes = subprocess.run(
        [env.get("VIRTUAL_ENV", "") + "/bin/python", "-c", code, *pkgs],
        env=env,
        capture_output=True,
        text=True,
        check=True,
        timeout=60,
    ).stdout.split()
    assert prefixes == [str(install / p) for p in pkgs]
    domain = fresh_domain()
    env["ROS_DOMAIN_ID"] = str(domain)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_PYTHON_CHECK_FIELDS"] = "1"
    probe = Probe(domain)
    from geometry_msgs.msg import WrenchStamped
    from nav_msgs.msg import Odometry
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import MultiDOFJointTrajectory

    got = {
        "/clock": probe.listen("/clock", Clock),
        "odom": probe.listen("odom", Odometry),
        "reference": probe.listen(
            "reference",
            MultiDOFJointTrajectory,
            QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL),
        ),
        "wrench_cmd": probe.listen("wrench_cmd", WrenchStamped),
        "controller/internals": probe.listen("controller/internals", JointState),
    }
    procs = {}
    try:
        for key, (pkg, exe, params) in EXECUTABLES.items():
            path = Path(prefixes[pkgs.index(pkg)]) / "lib" / pkg / exe  # ros2 run's lookup
            assert path.is_file() and os.access(path, os.X_OK)
            log = open(tmp_path / f"{exe}.log", "wb")
            procs[key] = subprocess.Popen(
                [str(path), "--ros-args", "--params-file", str(ROOT / "config" / "nodes" / params)],
                env=env,
                stdout=log,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
            )
            log.close()
        for topic, store in got.items():
            wait_for(
                lambda store=store, topic=topic: len(store) >= 3 or (topic == "reference" and store),
                60.0,
                f"messages on {topic}",
            )
        assert got["odom"][-1].header.frame_id == "odom" and got["odom"][-1].child_frame_id == "base_link"
        assert got["wrench_cmd"][-1].header.frame_id == "base_link"
    finally:
        codes = {}
        for key, p in procs.items():
            nodeproc = processes.NodeProcess(key, [], tmp_path / f"{key}.log", p)
            codes[key] = processes.stop_process(nodeproc)
        probe.close()
    logs = {k: (tmp_path / f"{EXECUTABLES[k][1]}.log").read_text() for k in procs}
    assert codes == {"sim": 0, "trajectory": 0, "controller": 0}, (codes, logs)
