"""iqv-experiment: run a scenario through the ROS 2 node set, as separate processes.

    iqv-experiment SCENARIO.yaml [--set key=value ...] [--pacing lockstep|realtime]
                   [--real-time-factor F] [--frames enu|ned] [--domain-id N|auto]
                   [--enclave-root /ENCLAVES] [--out DIR] [--compare-offline] [--json]

Writes each node's parameters to ``<out>/params/<node>.yaml`` (ros__parameters
format), resolves each executable through the ament index exactly as
``ros2 run`` does (``get_package_prefix(pkg)/lib/<pkg>/<exe>``), starts
vessel_sim_node, trajectory_node and controller_node with
``--ros-args --params-file``, records odom, controller/internals,
wrench_applied and /diagnostics with an in-process subscriber, waits for the
scenario's last sample t_n, stops every process with SIGINT and reports any
that misbehaved (exit code != 0, died early, had to be killed), then prints
the metrics of eq. (68) computed from the recorded series.

Every run is also recorded by recorder_node (started first, stopped last)
into ``<out>/run.mcap`` with the scenario manifest; the report adds the
metrics that iqv-metrics computes from that file (``--no-record`` turns
this off, ``--record FILE`` chooses the file).

``--no-sim`` (driver mode, docs/real-vessel.md) starts everything but the
simulator, on the wall clock, against an external vessel driver that
publishes ``odom`` (and, for a vessel file with thrusters, reads
``thrusters/<name>/cmd`` from thrust_allocator_node): see DriverExperiment.

Before anything starts, each node's parameters are checked by the node's own
constructor (built in-process, discovery off, then destroyed), so a scenario
a node would refuse is refused with the node's message. A node that exits
while the run starts is reported at once with the last lines of its log.

SROS2: the ROS_SECURITY_* variables of the environment reach every node
unchanged; ``--enclave-root /iqv`` starts each node with ``--enclave
/iqv/<node name>`` and the in-process recorder with ``/iqv/iqv_experiment``
(docs/security.md; config/security/iqv_policy.xml lists the permissions).

Exit code: 0 when the run completed and every node behaved, 1 otherwise,
2 for a bad scenario (one a node would refuse included) or command line.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from iqv_metrics.evaluation.metrics import compute_metrics, format_metrics_table
from iqv_metrics.evaluation.series import SeriesResult, build_series
from iqv_metrics.nodeset import domains
from iqv_metrics.scenario import Scenario, load_scenario_dict, scenario_from_dict
from iqv_vessel_sim.config_paths import resolve_config_file
from iqv_vessel_sim.thrusters import AllocatorWeights

if TYPE_CHECKING:  # rclpy is imported where the nodes start (open), not with the module
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

#: node key -> (package, executable, node name)
NODES: dict[str, tuple[str, str, str]] = {
    "sim": ("iqv_vessel_sim", "vessel_sim_node", "vessel_sim"),
    "trajectory": ("iqv_trajectory", "trajectory_node", "trajectory"),
    "controller": ("iqv_controller", "controller_node", "iqv_controller"),
    # --- recording: recorder_node writes <out>/run.mcap, started first, stopped last
    "recorder": ("iqv_metrics", "recorder_node", "recorder"),
    # --- driver mode (--no-sim): between the controller and a real vessel's thrusters
    "allocator": ("iqv_controller", "thrust_allocator_node", "thrust_allocator"),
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


def records_applied(scenario: Scenario, pacing: str) -> bool:
    """Whether the in-process recorder subscribes wrench_applied: it differs from the command under
    saturation, through the thrusters, and in real time wherever a late command made the simulator
    hold the previous one (otherwise it is the command, which the internals carry)."""
    return scenario.plant_saturation or pacing == "realtime" or scenario.plant_thrusters is not None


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


# ---------------------------------------------------------------------------
# Parameters of each node for a scenario
# ---------------------------------------------------------------------------
def _flow(block: Any) -> str:
    """A YAML block as a one-line YAML string parameter ('' for none)."""
    if block is None:
        return ""
    return yaml.safe_dump(block, default_flow_style=True, sort_keys=False).strip()


def _floats(values: Sequence[Any]) -> list[float]:
    return [float(v) for v in values]


def node_parameters(
    scenario: Scenario,
    base_dir: Path | None = None,
    pacing: str = "lockstep",
    real_time_factor: float = 1.0,
    convention: str = "enu",
    command_timeout: float = 1.0,
    qos_depth: int = 1000,
    clock_every: int = 1,
) -> dict[str, dict[str, Any]]:
    """{node key: ros__parameters} for the scenario (every accepted scenario key honoured)."""
    raw = scenario.raw
    vcfg = raw["vessel"] if isinstance(raw["vessel"], dict) else {"file": raw["vessel"]}
    vessel_file = str(resolve_config_file(vcfg["file"], "vessels", base_dir))
    vessel = {
        "vessel_file": vessel_file,
        "vessel_overrides": _flow(vcfg.get("overrides")) if vcfg.get("overrides") else "",
        "damping_model": str(vcfg.get("damping_model", "full")),
    }
    frames = {"frame_convention": convention}
    current = raw.get("current") or {}
    # vessel.plant_scale changes the simulated plant only: the simulator gets the scaled values
    plant_values = {k: float(getattr(scenario.vessel, k)) for k in (vcfg.get("plant_scale") or {})}
    plant_overrides = {**(vcfg.get("overrides") or {}), **plant_values}
    sim = {
        **vessel,
        "vessel_overrides": _flow(plant_overrides) if plant_overrides else "",
        "dt": float(scenario.dt),
        "duration": float(scenario.duration),
        "start_pose": _floats(scenario.start_pose),
        "start_velocity": _floats(scenario.start_velocity),
        "disturbance": _flow(raw.get("disturbance")),
        "current": [float(current.get("V_x", 0.0)), float(current.get("V_y", 0.0))],
        "integrator": scenario.integrator,
        "plant_saturation": bool(scenario.plant_saturation),
        "plant_thrusters": scenario.plant_thrusters is not None,
        "thruster_yaw_weight": float((scenario.plant_thrusters or AllocatorWeights()).yaw_weight),
        "thruster_sway_weight": float((scenario.plant_thrusters or AllocatorWeights()).sway_weight),
        "pacing": pacing,
        "real_time_factor": float(real_time_factor),
        "command_timeout": float(command_timeout),
        "qos_depth": int(qos_depth),
        "wait_for_subscribers": 2,  # odom: the controller and the experiment's recorder
        "clock_every": int(clock_every),
        **frames,
    }
    trajectory = {
        "use_sim_time": True,
        "trajectory": _flow(raw["trajectory"]),
        "sample_period": float(scenario.dt),
        "initial_heading": float(scenario.start_pose[2]),
        "publish_path": False,
        **frames,
    }
    ccfg = scenario.controller_cfg
    ctype = str(ccfg.get("type", "iqv"))
    controller: dict[str, Any] = {
        "use_sim_time": True,
        **vessel,
        "controller_type": ctype,
        "W": float(ccfg.get("W", 0.2)),
        "anti_windup": bool(ccfg.get("anti_windup", False)),
        "sample_period": float(scenario.dt),
        "qos_depth": int(qos_depth),
        "wait_for_subscribers": 1,  # the experiment's recorder
        **frames,
    }
    if ccfg.get("measured_velocity", "ground") != "ground":
        controller["measured_velocity"] = str(ccfg["measured_velocity"])
        controller["current"] = [float(current.get("V_x", 0.0)), float(current.get("V_y", 0.0))]
    for k, v in (ccfg.get("gains") or {}).items():
        controller[f"gains.{k}"] = v if isinstance(v, str) else float(v)
    if ctype == "iqv":
        controller["sampled_order"] = str(ccfg.get("sampled_order", "update_then_act"))
        controller["integral_init"] = str(ccfg.get("integral_init", "zero_surface"))
        controller["error_rotation"] = str(ccfg.get("error_rotation", "heading"))
    return {"sim": sim, "trajectory": trajectory, "controller": controller}


def _nest(flat: Mapping[str, Any]) -> dict[str, Any]:
    """{'gains.k_x': 1} -> {'gains': {'k_x': 1}} (the params-file layout of dotted names)."""
    out: dict[str, Any] = {}
    for key, value in flat.items():
        node = out
        parts = key.split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = value
    return out


def write_params_file(path: Path, node_name: str, params: Mapping[str, Any]) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    doc = {node_name: {"ros__parameters": _nest(params)}}
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


# ---------------------------------------------------------------------------
# The in-process recorder
# ---------------------------------------------------------------------------
def cdr_stamp_ns(data: bytes) -> int:
    """header.stamp of a serialised message whose first field is a std_msgs/Header (CDR)."""
    little = data[1] & 1  # encapsulation id 0x0001 (CDR_LE) / 0x0000 (CDR_BE)
    sec, nsec = struct.unpack_from("<iI" if little else ">iI", data, 4)
    return sec * 1_000_000_000 + nsec


class Recorder:
    """Subscribes (raw, so the callbacks are cheap) and keeps every message of the run."""

    def __init__(self, node: Any, applied: bool = True) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import WrenchStamped
        from nav_msgs.msg import Odometry
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState

        from iqv_vessel_sim.ros.conversions import decode_diagnostics

        self._decode_diag = decode_diagnostics
        self.node = node
        qos = QoSProfile(
            depth=5000,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
            history=HistoryPolicy.KEEP_LAST,
        )
        self.raw: dict[str, list[bytes]] = {"odom": [], "internals": [], "applied": []}
        self.last_ns: dict[str, int] = {"odom": -1, "internals": -1, "applied": -1}
        self.types = {"odom": Odometry, "internals": JointState, "applied": WrenchStamped}
        topics = {"odom": "odom", "internals": "controller/internals", "applied": "wrench_applied"}
        if not applied:  # lockstep without saturation: the applied wrench is the command (in internals)
            del topics["applied"]
        self.topics = topics
        self.subs = [node.create_subscription(self.types[k], topics[k], self._cb(k), qos, raw=True) for k in topics]
        self.diagnostics: dict[str, dict[str, str]] = {}
        self.diag_times: dict[str, float] = {}
        self.sub_diag = node.create_subscription(
            DiagnosticArray,
            "/diagnostics",
            self._on_diag,
            QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST),
        )
        self.lock = threading.Lock()

    def _cb(self, key: str):
        store = self.raw[key]
        last = self.last_ns

        def callback(data: bytes) -> None:
            store.append(data)
            ns = cdr_stamp_ns(data)
            if ns > last[key]:
                last[key] = ns

        return callback

    def _on_diag(self, msg: Any) -> None:
        now = time.monotonic()
        for name, values in self._decode_diag(msg).items():
            self.diagnostics[name] = values
            self.diag_times[name] = now

    def diagnostics_of(self, node_name: str) -> dict[str, str] | None:
        for name, values in self.diagnostics.items():
            if name.rstrip("/").endswith("/" + node_name) or name == node_name:
                return values
        return None

    def diag_time_of(self, node_name: str) -> float:
        for name, t in self.diag_times.items():
            if name.rstrip("/").endswith("/" + node_name) or name == node_name:
                return t
        return -1.0

    def messages(self, key: str) -> list[Any]:
        from rclpy.serialization import deserialize_message

        return [deserialize_message(b, self.types[key]) for b in self.raw[key]]

    def series(self) -> SeriesResult:
        applied = self.messages("applied") if "applied" in self.topics else None
        return build_series(self.messages("odom"), self.messages("internals"), applied)


# ---------------------------------------------------------------------------
# One run
# ---------------------------------------------------------------------------
@dataclass
class ExperimentResult:
    scenario: Scenario
    out_dir: Path
    completed: bool
    series: SeriesResult | None
    metrics: dict[str, float]
    processes: list[NodeProcess]
    sim_stats: dict[str, str]
    controller_stats: dict[str, str]
    missing_samples: list[int]
    wall_s: float
    diverged_at: float | None = None
    error: str | None = None
    # --- recording
    recording: Path | None = None
    recording_metrics: dict[str, float] = field(default_factory=dict)
    recording_error: str | None = None

    @property
    def problems(self) -> dict[str, list[str]]:
        return {p.key: p.problems() for p in self.processes if p.problems()}

    @property
    def ok(self) -> bool:
        return (
            self.completed
            and not self.problems
            and not self.missing_samples
            and self.error is None
            and self.recording_error is None
        )


class Experiment:
    """Start the node set for a scenario, record, stop; reusable pieces for tests."""

    def __init__(
        self,
        scenario: Scenario,
        base_dir: Path | None,
        out_dir: Path,
        pacing: str = "lockstep",
        real_time_factor: float = 1.0,
        convention: str = "enu",
        domain_id: int | None = None,
        command_timeout: float = 1.0,
        stall_timeout: float = 30.0,
        param_overrides: Mapping[str, Mapping[str, Any]] | None = None,
        record: bool = True,
        recording: Path | None = None,
        overwrite: bool = False,
        scenario_file: str = "",
        enclave_root: str | None = None,
    ) -> None:
        self.enclave_root = enclave_root
        self.scenario = scenario
        self.out_dir = out_dir
        self.domain_id = domain_id
        self.stall_timeout = stall_timeout
        self.pacing = pacing
        self.params = node_parameters(scenario, base_dir, pacing, real_time_factor, convention, command_timeout)
        # --- recording: every run is recorded unless record=False
        self.record = record
        self.recording_path = (recording or out_dir / "run.mcap").resolve()
        self.params["recorder"] = {
            "output": str(self.recording_path),
            "overwrite": bool(overwrite),
            "manifest_file": str((out_dir / "manifest.json").resolve()),
        }
        self._manifest_extra: dict[str, Any] = {
            "scenario_file": scenario_file,
            "pacing": pacing,
            "frame_convention": convention,
            "real_time_factor": float(real_time_factor),
        }
        if getattr(self, "record", False):  # recorder_node listens too: hold the start for both recorders
            self.params["sim"]["wait_for_subscribers"] = 3
            self.params["controller"]["wait_for_subscribers"] = 2
        # wrench_applied's subscribers to hold the start for: the in-process recorder when it records
        # the topic, recorder_node, and the controller when it uses the applied wrench (anti_windup)
        self.params["sim"]["wait_for_applied_subscribers"] = (
            int(records_applied(scenario, pacing))
            + int(bool(getattr(self, "record", False)))
            + int(bool(self.params["controller"].get("anti_windup", False)))
        )
        for key, extra in (param_overrides or {}).items():
            self.params[key].update(extra)
        self.env = node_environment(domain_id)  # ROS_SECURITY_* included, unchanged
        check_security(enclave_root, self.env)
        self.processes: dict[str, NodeProcess] = {}
        self.params_files: dict[str, Path] = {}
        self._ros_node: Node | None = None
        self._executor: SingleThreadedExecutor | None = None
        self._thread: threading.Thread | None = None
        self.recorder: Recorder | None = None
        self._context: Context | None = None

    # -- ROS side ----------------------------------------------------------------
    def write_params_files(self) -> None:
        for key, (_, _, node_name) in NODES.items():
            if key not in self.params:
                continue  # a node this mode does not start
            self.params_files[key] = write_params_file(
                self.out_dir / "params" / f"{node_name}.yaml", node_name, self.params[key]
            )

    def validate(self) -> None:
        """Each node's own validation of its parameters, before anything starts (ValueError naming them)."""
        self.write_params_files()
        for key in START_ORDER:
            if key not in self.params_files:
                continue  # a node this mode does not start
            executable_path(*NODES[key][:2])
            validate_node_parameters(key, self.params_files[key], self.domain_id)

    def open(self) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.write_params_files()
        if self.record:  # --- recording
            from iqv_metrics.bag.reader import write_manifest_file

            write_manifest_file(
                self.params["recorder"]["manifest_file"],
                self.scenario,
                self._manifest_extra["scenario_file"] or None,
                self._manifest_extra,
            )
        from rclpy.signals import SignalHandlerOptions

        os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        self._context = rclpy.Context()
        rclpy.init(
            args=["--ros-args", *enclave_arguments(self.enclave_root, EXPERIMENT_NODE)] if self.enclave_root else None,
            context=self._context,
            domain_id=self.domain_id,
            signal_handler_options=SignalHandlerOptions.NO,
        )
        self._ros_node = rclpy.create_node(EXPERIMENT_NODE, context=self._context)
        self.recorder = Recorder(self._ros_node, applied=records_applied(self.scenario, self.pacing))
        self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self._ros_node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        from rclpy.executors import ExternalShutdownException

        if self._executor is None:
            return  # not opened
        try:
            self._executor.spin()
        except (ExternalShutdownException, Exception):  # stopped by close()
            pass

    def close(self) -> None:
        for proc in list(self.processes.values()):
            stop_process(proc)
        if self._executor is not None:
            self._executor.shutdown(timeout_sec=2.0)
        if self._ros_node is not None:
            self._ros_node.destroy_node()
        if self._context is not None:
            self._context.try_shutdown()
        if self._thread is not None:
            self._thread.join(timeout=5.0)

    def start(self, key: str, extra_args: Sequence[str] = ()) -> NodeProcess:
        package, exe, node_name = NODES[key]
        proc = start_node(
            key,
            package,
            exe,
            self.params_files[key],
            self.out_dir / "logs" / f"{node_name}.log",
            self.env,
            [*enclave_arguments(self.enclave_root, node_name), *extra_args],
        )
        self.processes[key] = proc
        return proc

    def check_started(self) -> None:
        """Raise NodeStartError at once when a started node has exited (with its log's last lines)."""
        for proc in self.processes.values():
            if not proc.alive():
                proc.died_early = True
                tail = log_tail(proc.log_path)
                raise NodeStartError(
                    f"{proc.key} ({NODES[proc.key][1]}) exited at start-up with code {proc.popen.returncode}; "
                    f"last lines of {proc.log_path}:\n{tail or '(empty log)'}"
                )

    def _opened_node(self) -> Node:
        if self._ros_node is None:
            raise RuntimeError("the experiment's ROS node does not exist before open()")
        return self._ros_node

    def wait_for_publishers(self, topic: str, count: int = 1, timeout: float = 30.0) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if self._opened_node().count_publishers(topic) >= count:
                return True
            self.check_started()
            time.sleep(0.02)
        return False

    # -- the run -------------------------------------------------------------------
    def run(self) -> ExperimentResult:
        t_wall = time.monotonic()
        sc = self.scenario
        dt_ns = int(round(sc.dt * 1e9))
        n = sc.steps
        end_ns = n * dt_ns
        error = None
        completed = False
        diverged = None
        rec = self.recorder
        assert rec is not None
        try:
            if self.record:  # --- recording: subscribed before any publisher exists
                self.start("recorder")
                if not self.wait_for_subscribers("controller/internals", 2):
                    raise RuntimeError("recorder_node did not subscribe within 30 s (see logs/recorder.log)")
            self.start("sim")
            self.start("trajectory")
            # the recorder must see the simulator's streams before the controller can start the run
            if not (self.wait_for_publishers("odom") and self.wait_for_publishers("wrench_applied")):
                raise RuntimeError("the simulator's topics did not appear within 30 s")
            # ... and receive t_0 (re-published until the controller answers): then it is matched
            end = time.monotonic() + 30.0
            while rec.last_ns["odom"] < 0 and time.monotonic() < end:
                self.check_started()
                time.sleep(0.02)
            self.start("controller")
            if not self.wait_for_publishers("controller/internals"):
                raise RuntimeError("the controller's topics did not appear within 30 s")
            last_progress = (time.monotonic(), -1)
            while True:
                time.sleep(0.05)
                now = time.monotonic()
                applied_done = rec.last_ns["applied"] >= end_ns or "applied" not in rec.topics
                if applied_done and rec.last_ns["internals"] >= end_ns and rec.last_ns["odom"] >= end_ns:
                    completed = True
                    break
                sim_diag = rec.diagnostics_of(NODES["sim"][2])
                if sim_diag and "diverged_at" in sim_diag:
                    diverged = float(sim_diag["diverged_at"])
                    break
                for proc in self.processes.values():
                    if not proc.alive():
                        proc.died_early = True
                dead = [p for p in self.processes.values() if p.died_early]
                if dead:
                    error = "a node exited before the run ended: " + "; ".join(
                        f"{p.key} (code {p.popen.returncode}), last lines of {p.log_path}:\n{log_tail(p.log_path)}"
                        for p in dead
                    )
                    break
                progress = rec.last_ns["odom"]
                if progress != last_progress[1]:
                    last_progress = (now, progress)
                elif now - last_progress[0] > self.stall_timeout:
                    error = f"no progress for {self.stall_timeout} s at t = {max(progress, 0) * 1e-9:.3f} s"
                    break
            # final statistics: the simulator publishes them when done; wait for the controller's next ones
            t_end = time.monotonic()
            ctrl_name = NODES["controller"][2]
            while time.monotonic() - t_end < 3.0 and rec.diag_time_of(ctrl_name) < t_end:
                time.sleep(0.05)
        except KeyboardInterrupt:
            error = "interrupted"
        except RuntimeError as exc:
            error = str(exc)
        sim_stats = dict(rec.diagnostics_of(NODES["sim"][2]) or {})
        ctrl_stats = dict(rec.diagnostics_of(NODES["controller"][2]) or {})
        for key in ("controller", "trajectory", "sim"):
            if key in self.processes:
                stop_process(self.processes[key])
        rec_metrics, rec_error = self._stop_and_evaluate_recording()  # --- recording
        wall = time.monotonic() - t_wall
        series = None
        metrics: dict[str, float] = {}
        missing: list[int] = []
        if completed or diverged is not None:
            series = rec.series()
            if completed:
                missing = series.check_grid(sc.dt, n)
                if not missing:
                    metrics = compute_metrics(series.series, sc.vessel, sc.current)
        return ExperimentResult(
            sc,
            self.out_dir,
            completed,
            series,
            metrics,
            list(self.processes.values()),
            sim_stats,
            ctrl_stats,
            missing,
            wall,
            diverged,
            error,
            self.recording_path if self.record else None,
            rec_metrics,
            rec_error,
        )

    # --- recording --------------------------------------------------------
    def wait_for_subscribers(self, topic: str, count: int = 1, timeout: float = 30.0) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if self._opened_node().count_subscribers(topic) >= count:
                return True
            self.check_started()
            time.sleep(0.02)
        return False

    def _stop_and_evaluate_recording(self) -> tuple[dict[str, float], str | None]:
        """Stop recorder_node (it finishes the file) and evaluate the MCAP with iqv-metrics' evaluator."""
        proc = self.processes.get("recorder")
        if proc is None:
            return {}, None
        stop_process(proc)
        from iqv_metrics.evaluation.evaluate_cli import EvaluationError, evaluate_recording

        try:
            ev = evaluate_recording(self.recording_path)
        except EvaluationError as exc:
            return {}, str(exc)
        if ev.diverged_at is not None:
            return {}, f"the recording diverged at t = {ev.diverged_at:.6g} s"
        if not ev.recording.intact:  # the recorder lost data: the file is truncated, damaged or unfinished
            return ev.metrics, "the recording is not intact: " + "; ".join(ev.recording.problems or ["no summary"])
        return ev.metrics, None


# ---------------------------------------------------------------------------
# Driver mode (--no-sim): the node set without the simulator, on the wall clock
# ---------------------------------------------------------------------------
def driver_node_parameters(params: Mapping[str, Mapping[str, Any]], scenario: Scenario) -> dict[str, dict[str, Any]]:
    """The sim-mode parameters turned into driver mode: no simulator, wall clock, the allocator if any."""
    out = {k: dict(v) for k, v in params.items() if k != "sim"}
    sim = params["sim"]
    out["trajectory"].update(use_sim_time=False, start_time=0.0)  # t = 0 when trajectory_node starts
    out["controller"].update(use_sim_time=False, wait_for_subscribers=0)
    if scenario.vessel.thrusters:
        out["allocator"] = {
            "use_sim_time": False,
            "vessel_file": sim["vessel_file"],
            "vessel_overrides": sim["vessel_overrides"],
            "frame_convention": sim["frame_convention"],
        }
    if "recorder" in out:
        out["recorder"]["all_topics"] = True  # the driver's topics too (thruster commands, its own odometry)
    return out


#: s between starting trajectory_node and its t = 0 in driver mode (discovery of the new publisher)
DRIVER_START_LEAD_S = 3.0


class DriverExperiment(Experiment):
    """Driver mode: trajectory, controller (and thrust allocator) on the wall clock, no simulator.

    Start-up (docs/real-vessel.md): wait for the driver's ``odom`` publisher; start
    the recorder, the allocator, the controller, then the trajectory with its t = 0
    ``start_lead`` s after its start (an absolute ``start_time``, so that the
    controller has matched its publisher by then); run ``duration`` s of wall time
    from t = 0; stop the trajectory and
    the controller, let the allocator's watchdog command 0 N to every thruster,
    stop the allocator and the recorder. The scenario's start_pose, disturbance and
    current describe a simulation and are not used.
    """

    def __init__(
        self,
        scenario: Scenario,
        base_dir: Path | None,
        out_dir: Path,
        driver_timeout: float = 30.0,
        start_lead: float = DRIVER_START_LEAD_S,
        **kwargs: Any,
    ) -> None:
        overrides = kwargs.pop("param_overrides", None)
        super().__init__(scenario, base_dir, out_dir, **kwargs)
        self.params = driver_node_parameters(self.params, scenario)
        for key, extra in (overrides or {}).items():
            self.params[key].update(extra)
        self.driver_timeout = driver_timeout
        self.start_lead = start_lead
        self.command_timeout = float(self.params.get("allocator", {}).get("command_timeout", 0.5))

    def open(self) -> None:
        super().open()
        rec = self.recorder
        assert rec is not None and self._ros_node is not None
        # the driver's odometry need not be transient-local: this process reads controller/internals only
        for sub in [s for s in rec.subs if s.topic_name.endswith("odom")]:
            self._ros_node.destroy_subscription(sub)
            rec.subs.remove(sub)

    def run(self) -> ExperimentResult:
        t_wall = time.monotonic()
        rec = self.recorder
        assert rec is not None
        error = None
        completed = False
        try:
            if not self.wait_for_publishers("odom", 1, self.driver_timeout):
                raise RuntimeError(
                    f"no vessel driver: nothing published odom within {self.driver_timeout} s (start the driver "
                    "first, in the same ROS_DOMAIN_ID; docs/real-vessel.md)"
                )
            if self.record:
                self.start("recorder")
                if not self.wait_for_subscribers("controller/internals", 2):  # recorder_node and this process
                    raise RuntimeError("recorder_node did not subscribe within 30 s (see logs/recorder.log)")
            if "allocator" in self.params:
                self.start("allocator")
                if not self.wait_for_publishers("wrench_applied"):
                    raise RuntimeError("thrust_allocator_node's topics did not appear within 30 s")
            self.start("controller")
            if not self.wait_for_publishers("wrench_cmd"):
                raise RuntimeError("the controller's topics did not appear within 30 s")
            # t = 0 of the trajectory a little in the future (system clock, as the nodes read it), so that
            # the controller has matched the trajectory's publisher before the first window is due
            start_time = time.time() + self.start_lead
            self.params["trajectory"]["start_time"] = float(start_time)
            write_params_file(self.params_files["trajectory"], NODES["trajectory"][2], self.params["trajectory"])
            self.start("trajectory")
            if not self.wait_for_publishers("reference"):
                raise RuntimeError("the trajectory's topics did not appear within 30 s")
            while time.time() < start_time + self.scenario.duration:
                time.sleep(0.05)
                for proc in self.processes.values():
                    if not proc.alive():
                        proc.died_early = True
                if any(p.died_early for p in self.processes.values()):
                    error = "a node exited before the run ended"
                    break
            else:
                completed = True
        except KeyboardInterrupt:
            error = "interrupted"
        except RuntimeError as exc:
            error = str(exc)
        ctrl_stats = dict(rec.diagnostics_of(NODES["controller"][2]) or {})
        alloc_stats = dict(rec.diagnostics_of(NODES["allocator"][2]) or {})
        for key in ("trajectory", "controller"):
            if key in self.processes:
                stop_process(self.processes[key])
        if "allocator" in self.processes:
            time.sleep(self.command_timeout + 0.3)  # the watchdog commands 0 N to every thruster first
            stop_process(self.processes["allocator"])
        rec_metrics: dict[str, float] = {}
        rec_error: str | None = None
        if "recorder" in self.processes:
            stop_process(self.processes["recorder"])
        result = ExperimentResult(
            self.scenario,
            self.out_dir,
            completed,
            None,
            driver_tracking(rec),
            list(self.processes.values()),
            alloc_stats,
            ctrl_stats,
            [],
            time.monotonic() - t_wall,
            None,
            error,
            self.recording_path if self.record else None,
            rec_metrics,
            rec_error,
        )
        return result


def driver_tracking(rec: Recorder) -> dict[str, float]:
    """Tracking figures from controller/internals: the errors as the controller saw them (driver odometry)."""
    import numpy as np

    from iqv_vessel_sim.ros.conversions import decode_named_scalars, stamp_ns

    msgs = rec.messages("internals")
    if not msgs:
        return {}
    rows = [decode_named_scalars(m) for m in msgs]
    t = np.array([stamp_ns(m.header.stamp) for m in msgs], dtype=float) * 1e-9
    e = np.hypot([r["x_E"] for r in rows], [r["y_E"] for r in rows])
    out = {
        "samples": float(len(rows)),
        "duration_s": float(t[-1] - t[0]) if len(t) > 1 else 0.0,
        "rms_position_error_m": float(np.sqrt(np.mean(e * e))),
        "max_position_error_m": float(np.max(e)),
    }
    if len(t) > 2:
        dt = np.diff(t)
        out["sample_period_s"] = float(np.median(dt))
        out["sample_period_jitter_s"] = float(np.std(dt))
    return out


def run_driver_experiment(
    scenario_path: str | Path,
    sets: list[str] | None = None,
    out_dir: Path | None = None,
    **kwargs: Any,
) -> ExperimentResult:
    """The node set but the simulator against an external driver (no up-front node check: no simulator)."""
    return _load_and_run(DriverExperiment, "driver", scenario_path, sets, out_dir, validate=False, **kwargs)


def _driver_report(result: ExperimentResult) -> str:
    sc = result.scenario
    lines = [f"scenario {sc.name} against an external driver, {sc.duration} s of wall time ({result.out_dir})"]
    if result.error:
        lines.append(f"error: {result.error}")
    c, a = result.controller_stats, result.sim_stats
    if c:
        lines.append(
            "controller: "
            + ", ".join(
                f"{k} {c[k]}"
                for k in (
                    "samples",
                    "rejected_inputs",
                    "zero_wrenches",
                    "stale_odometry",
                    "stale_reference",
                    "interpolated",
                    "latency_p50_us",
                    "latency_p99_us",
                )
                if k in c
            )
        )
    if a:
        lines.append(
            "thrust allocator: " + ", ".join(f"{k} {v}" for k, v in a.items() if k not in ("level", "message"))
        )
    for key, probs in result.problems.items():
        lines.append(f"MISBEHAVED {key}: {'; '.join(probs)} (log: {result.out_dir / 'logs'})")
    m = result.metrics
    if m:
        lines.append(
            "tracking as the controller saw it (driver odometry, noise included): "
            f"RMS {m['rms_position_error_m']:.3f} m, "
            f"max {m['max_position_error_m']:.3f} m over {int(m['samples'])} samples"
            + (
                f", period {m['sample_period_s']:.4f} s +- {m['sample_period_jitter_s']:.4f} s"
                if "sample_period_s" in m
                else ""
            )
        )
    if result.recording is not None:
        lines.append(f"recording: {result.recording}")
    return "\n".join(lines)


def run_experiment(
    scenario_path: str | Path,
    sets: list[str] | None = None,
    out_dir: Path | None = None,
    **kwargs: Any,
) -> ExperimentResult:
    return _load_and_run(Experiment, "experiments", scenario_path, sets, out_dir, validate=True, **kwargs)


def _load_and_run(
    kind: Any,
    out_root: str,
    scenario_path: str | Path,
    sets: list[str] | None,
    out_dir: Path | None,
    validate: bool,
    **kwargs: Any,
) -> ExperimentResult:
    """Load the scenario, make the output folder (default out/<out_root>/...), run ``kind`` and close it."""
    data, base = load_scenario_dict(scenario_path, sets)
    scenario = scenario_from_dict(data, base, where=str(scenario_path))
    if out_dir is None:
        out_dir = Path("out") / out_root / f"{scenario.name}-{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}"
    out_dir.mkdir(parents=True, exist_ok=True)
    kwargs.setdefault("scenario_file", str(scenario_path))  # --- recording: for the manifest
    exp = kind(scenario, base, out_dir, **kwargs)
    if validate:
        exp.validate()  # the nodes' own checks: a scenario a node would refuse starts nothing
    exp.open()
    try:
        result: ExperimentResult = exp.run()
        return result
    finally:
        exp.close()


# ---------------------------------------------------------------------------
# CLI
# ---------------------------------------------------------------------------
def _report(result: ExperimentResult, offline: dict[str, float] | None) -> str:
    sc = result.scenario
    lines = [f"scenario {sc.name}: {sc.steps} steps of {sc.dt} s through the node set ({result.out_dir})"]
    if sc.coupling != "sampled":
        lines.append(
            f"note: the scenario's coupling is {sc.coupling}; the node set is a digital controller "
            "(the sampled coupling), so compare with the offline sampled run"
        )
    if result.diverged_at is not None:
        lines.append(f"diverged at t = {result.diverged_at} s")
    if result.error:
        lines.append(f"error: {result.error}")
    if result.missing_samples:
        lines.append(f"missing samples: {len(result.missing_samples)} (first k = {result.missing_samples[:5]})")
    s, c = result.sim_stats, result.controller_stats
    if s:
        lines.append(
            "simulator: "
            + ", ".join(
                f"{k} {s[k]}"
                for k in (
                    "steps",
                    "steps_per_s",
                    "real_time_factor",
                    "timeouts",
                    "deadline_misses",
                    "overruns",
                    "rejected_commands",
                    "late_commands",
                )
                if k in s
            )
        )
    if c:
        lines.append(
            "controller: "
            + ", ".join(
                f"{k} {c[k]}"
                for k in (
                    "samples",
                    "latency_p50_us",
                    "latency_p99_us",
                    "latency_max_us",
                    "rejected_inputs",
                    "zero_wrenches",
                    "queued",
                    "interpolated",
                )
                if k in c
            )
        )
    for key, probs in result.problems.items():
        lines.append(f"MISBEHAVED {key}: {'; '.join(probs)} (log: {result.out_dir / 'logs'})")
    if result.recording is not None:  # --- recording
        lines.append(
            f"recording: {result.recording}"
            + (f" (not evaluated: {result.recording_error})" if result.recording_error else "")
        )
    if result.metrics:
        cols = {"node set": result.metrics}
        if result.recording_metrics:
            cols["recording"] = result.recording_metrics
        if offline:
            cols["offline"] = offline
        lines.append(format_metrics_table(cols))
        if offline:
            worst = max(
                abs(result.metrics[k] - offline[k]) / max(abs(offline[k]), 1e-300)
                for k in result.metrics
                if k in offline
            )
            lines.append(f"max relative difference to the offline sampled run: {worst:.3g}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="iqv-experiment", description=__doc__.split("\n\n")[0])
    ap.add_argument("scenario", help="scenario YAML (a path or a name in config/scenarios)")
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario key, e.g. --set duration=20",
    )
    ap.add_argument("--pacing", choices=("lockstep", "realtime"), default="lockstep")
    ap.add_argument("--real-time-factor", type=float, default=1.0)
    ap.add_argument("--frames", choices=("enu", "ned"), default="enu", help="frame convention of the topics")
    ap.add_argument(
        "--domain-id",
        default=None,
        help="ROS_DOMAIN_ID for the run: a number, or 'auto' (a free id, locked on this host while the run lives)",
    )
    ap.add_argument("--command-timeout", type=float, default=1.0, help="simulator's command timeout (s)")
    ap.add_argument(
        "--clock-every",
        type=int,
        default=1,
        metavar="N",
        help="the simulator publishes /clock every N steps (odometry every step; default 1)",
    )
    ap.add_argument("--out", type=Path, default=None, help="output directory (default out/experiments/...)")
    ap.add_argument("--compare-offline", action="store_true", help="also run the offline sampled engine")
    ap.add_argument("--json", action="store_true", help="print the result as JSON")
    ap.add_argument("--no-record", action="store_true", help="do not record the run (default: <out>/run.mcap)")
    ap.add_argument(
        "--record", type=Path, default=None, metavar="FILE", help="record to FILE instead of <out>/run.mcap"
    )
    ap.add_argument("--overwrite", action="store_true", help="replace an existing recording file")
    ap.add_argument(
        "--no-sim",
        action="store_true",
        help="driver mode: start everything but the simulator, on the wall clock, against an external "
        "vessel driver publishing odom (docs/real-vessel.md)",
    )
    ap.add_argument(
        "--driver-timeout",
        type=float,
        default=30.0,
        metavar="S",
        help="--no-sim: how long to wait for the driver's odom publisher (s)",
    )
    ap.add_argument(
        "--enclave-root",
        default=None,
        metavar="/PATH",
        help="SROS2: start each node with --enclave PATH/<node name> (see docs/security.md); the "
        "ROS_SECURITY_* variables are passed to the nodes as they are",
    )
    args = ap.parse_args(argv)
    signal.signal(signal.SIGINT, signal.default_int_handler)  # even when started in a shell's background
    domain: int | None
    if args.domain_id is None:
        domain = None
    elif args.domain_id == "auto":
        domain = domains.free_domain(os.getpid())  # held (flock) until this process ends
    else:
        try:
            domain = int(args.domain_id)
        except ValueError:
            print(f"iqv-experiment: --domain-id: expected a number or 'auto', got {args.domain_id!r}", file=sys.stderr)
            return 2
    if not args.real_time_factor > 0:
        print("iqv-experiment: --real-time-factor: expected a number > 0", file=sys.stderr)
        return 2
    if args.no_sim:
        try:
            result = run_driver_experiment(
                args.scenario,
                args.set,
                args.out,
                convention=args.frames,
                domain_id=domain,
                record=not args.no_record,
                recording=args.record,
                overwrite=args.overwrite,
                driver_timeout=args.driver_timeout,
                enclave_root=args.enclave_root,
            )
        except ValueError as exc:
            print(f"iqv-experiment: {exc}", file=sys.stderr)
            return 2
        print(_driver_report(result))
        return 0 if (result.completed and not result.problems and result.error is None) else 1
    try:
        result = run_experiment(
            args.scenario,
            args.set,
            args.out,
            pacing=args.pacing,
            real_time_factor=args.real_time_factor,
            convention=args.frames,
            domain_id=domain,
            command_timeout=args.command_timeout,
            param_overrides={"sim": {"clock_every": args.clock_every}} if args.clock_every != 1 else None,
            record=not args.no_record,
            recording=args.record,
            overwrite=args.overwrite,
            enclave_root=args.enclave_root,
        )
    except ValueError as exc:
        print(f"iqv-experiment: {exc}", file=sys.stderr)
        return 2
    offline = None
    if args.compare_offline and result.metrics:
        from iqv_metrics.offline import engine

        sc = result.scenario
        if sc.coupling != "sampled":
            from dataclasses import replace

            sc = replace(sc, coupling="sampled")
        offline = engine.run(sc).metrics
    out_json = {
        "scenario": result.scenario.name,
        "ok": result.ok,
        "completed": result.completed,
        "metrics": result.metrics,
        "simulator": result.sim_stats,
        "controller": result.controller_stats,
        "problems": result.problems,
        "missing_samples": len(result.missing_samples),
        "diverged_at": result.diverged_at,
        "error": result.error,
        "wall_s": result.wall_s,
        "recording": str(result.recording) if result.recording else None,
        "recording_metrics": result.recording_metrics,
        "recording_error": result.recording_error,
    }
    if offline is not None:
        out_json["offline"] = offline
    (result.out_dir / "result.json").write_text(json.dumps(out_json, indent=2))
    print(json.dumps(out_json, indent=2) if args.json else _report(result, offline))
    return 0 if result.ok else 1


if __name__ == "__main__":
    sys.exit(main())
