"""The node set's processes: executables through the ament index, environment, SROS2 enclaves,
start-up checks, starting and stopping.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # rclpy is imported where the nodes start (open), not with the module
    pass


#: node key -> (package, executable, node name)
NODES: dict[str, tuple[str, str, str]] = {
    "sim": ("iqv_vessel_sim", "vessel_sim_node", "vessel_sim"),
    "trajectory": ("iqv_trajectory", "trajectory_node", "trajectory"),
    "controller": ("iqv_controller", "controller_node", "iqv_controller"),
    # --- recording: recorder_node writes <out>/run.mcap, started first, stopped last
    "recorder": ("iqv_metrics", "recorder_node", "recorder"),
    # --- driver mode (--no-sim): between the controller and a real vessel's thrusters
    "allocator": ("iqv_controller", "thrust_allocator_node", "thrust_allocator"),
    # --- driver mode with --manoeuvre: an open-loop plan in place of the controller and the trajectory
    "manoeuvre": ("iqv_controller", "manoeuvre_node", "manoeuvre"),
    # --- replay (the replay launch file): a recording back onto the topics
    "replay": ("iqv_metrics", "replay_node", "replay"),
}
START_ORDER = ("sim", "trajectory", "controller")
#: node key -> (module, class) of the node, whose constructor validates its parameters
NODE_CLASSES: dict[str, tuple[str, str]] = {
    "sim": ("iqv_vessel_sim.sim.sim_node", "VesselSimNode"),
    "trajectory": ("iqv_trajectory.trajectory_node", "TrajectoryNode"),
    "controller": ("iqv_controller.controller_node", "ControllerNode"),
}
#: Lines of a node's log quoted when it exits at start-up.
LOG_TAIL_LINES = 12


# ---------------------------------------------------------------------------
# Executables and processes
# ---------------------------------------------------------------------------
def executable_path(package: str, executable: str) -> Path:
    """``ros2 run PACKAGE EXECUTABLE``'s lookup: <ament prefix of PACKAGE>/lib/PACKAGE/EXECUTABLE."""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix

    try:
        prefix = get_package_prefix(package)
    except PackageNotFoundError:
        raise ValueError(
            f"package {package!r} not found in the ament index (AMENT_PREFIX_PATH); build the workspace and "
            "source install/setup.bash (here: tools/ros-env)"
        ) from None
    path = Path(prefix) / "lib" / package / executable
    if not (path.is_file() and os.access(path, os.X_OK)):
        raise ValueError(f"executable {executable!r} of package {package!r} not found at {path}")
    return path


def node_environment(domain_id: int | None, base: Mapping[str, str] | None = None) -> dict[str, str]:
    """A clean copy of the environment for a node process: own domain, localhost discovery."""
    env = dict(os.environ if base is None else base)
    if domain_id is not None:
        env["ROS_DOMAIN_ID"] = str(domain_id)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("PYTHONUNBUFFERED", "1")
    env.setdefault("RCUTILS_COLORIZED_OUTPUT", "0")
    return env


SECURITY_VARIABLES = (
    "ROS_SECURITY_ENABLE",
    "ROS_SECURITY_STRATEGY",
    "ROS_SECURITY_KEYSTORE",
    "ROS_SECURITY_ENCLAVE_OVERRIDE",
)
EXPERIMENT_NODE = "iqv_experiment"  # the in-process node that records the series


def enclave_arguments(enclave_root: str | None, node_name: str) -> list[str]:
    """``--enclave <root>/<node name>`` (ROS arguments) for one node; none without a root."""
    if not enclave_root:
        return []
    return ["--enclave", enclave_root.rstrip("/") + "/" + node_name]


def check_security(enclave_root: str | None, env: Mapping[str, str]) -> None:
    """ValueError naming the setting when the SROS2 settings cannot work."""
    if enclave_root is not None and not (enclave_root.startswith("/") and len(enclave_root) > 1):
        raise ValueError(f"--enclave-root: expected an absolute enclave path such as /iqv, got {enclave_root!r}")
    if env.get("ROS_SECURITY_ENABLE", "").lower() == "true" and not env.get("ROS_SECURITY_KEYSTORE"):
        raise ValueError("ROS_SECURITY_ENABLE is true but ROS_SECURITY_KEYSTORE is not set (the keystore directory)")
    strategy = env.get("ROS_SECURITY_STRATEGY", "")
    if strategy and strategy not in ("Enforce", "Permissive"):
        raise ValueError(f"ROS_SECURITY_STRATEGY: expected Enforce or Permissive, got {strategy!r}")


@dataclass
class NodeProcess:
    key: str
    command: list[str]
    log_path: Path
    popen: subprocess.Popen[bytes]
    started: float = field(default_factory=time.monotonic)
    exit_code: int | None = None
    killed: bool = False
    died_early: bool = False

    @property
    def name(self) -> str:
        return self.key

    def alive(self) -> bool:
        return self.popen.poll() is None

    def problems(self) -> list[str]:
        out = []
        if self.died_early:
            out.append(f"exited before the run ended (code {self.popen.returncode})")
        if self.killed:
            out.append("did not stop on SIGINT: killed")
        if self.exit_code not in (0, None):
            out.append(f"exit code {self.exit_code}")
        return out


def log_tail(path: Path, lines: int = LOG_TAIL_LINES) -> str:
    """The last ``lines`` lines of a node's log ('' if there is none)."""
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return ""
    return "\n".join(text.rstrip().splitlines()[-lines:])


class NodeStartError(RuntimeError):
    """A node process exited while the run was starting (message: which, its code, its log's last lines)."""


def validate_node_parameters(key: str, params_file: Path, domain_id: int | None = None) -> None:
    """Build the node of ``key`` in-process from ``params_file`` and destroy it again: the node's own
    start-up validation (parameter ranges, vessel, blocks) without starting anything.

    The node lives in a private context with automatic discovery off, so nothing on the domain
    sees it. Raises ValueError naming the node and the parameter it refuses.
    """
    import importlib

    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from iqv_vessel_sim.ros.node_support import check_no_unknown_parameters

    module, cls_name = NODE_CLASSES[key]
    node_cls = getattr(importlib.import_module(module), cls_name)
    # read by rcl at init: this context discovers nobody, so it needs no SROS2 enclave either
    isolated = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "OFF", "ROS_SECURITY_ENABLE": "false"}
    saved = {k: os.environ.get(k) for k in isolated}
    os.environ.update(isolated)
    context = rclpy.Context()
    try:
        rclpy.init(context=context, domain_id=domain_id, args=[], signal_handler_options=SignalHandlerOptions.NO)
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    # the node's start-up report belongs to the real start: here only its refusal matters
    rclpy.logging.set_logger_level(NODES[key][2], rclpy.logging.LoggingSeverity.WARN)
    node = None
    try:
        node = node_cls(
            context=context,
            cli_args=["--ros-args", "--params-file", str(params_file)],
            use_global_arguments=False,
            start_parameter_services=False,
            enable_rosout=False,
        )
        check_no_unknown_parameters(node)
    except Exception as exc:  # whatever stops the node from starting
        raise ValueError(f"{NODES[key][1]} would refuse the scenario: {exc}") from None
    finally:
        if node is not None:
            node.destroy_node()
        context.try_shutdown()


def start_node(
    key: str,
    package: str,
    executable: str,
    params_file: Path | None,
    log_path: Path,
    env: Mapping[str, str],
    extra_args: Sequence[str] = (),
) -> NodeProcess:
    exe = executable_path(package, executable)
    cmd = [str(exe)]
    ros_args = list(extra_args)
    if params_file is not None:
        ros_args = ["--params-file", str(params_file)] + ros_args
    if ros_args:
        cmd += ["--ros-args"] + ros_args
    log_path.parent.mkdir(parents=True, exist_ok=True)
    log = open(log_path, "wb")
    try:
        popen = subprocess.Popen(cmd, env=dict(env), stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
    finally:
        log.close()
    return NodeProcess(key, cmd, log_path, popen)


def stop_process(proc: NodeProcess, timeout: float = 10.0) -> int | None:
    """SIGINT, wait; SIGTERM, then SIGKILL only if it does not stop (and say so)."""
    if proc.popen.poll() is None:
        proc.popen.send_signal(signal.SIGINT)
        try:
            proc.popen.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.killed = True
            proc.popen.terminate()
            try:
                proc.popen.wait(3.0)
            except subprocess.TimeoutExpired:
                proc.popen.kill()
                proc.popen.wait()
    proc.exit_code = proc.popen.returncode
    return proc.exit_code
