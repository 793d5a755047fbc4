"""The simulated node set's run: start the nodes, record, wait for the scenario's end, stop, report."""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from iqv_metrics.evaluation.metrics import compute_metrics
from iqv_metrics.evaluation.series import SeriesResult
from iqv_metrics.scenario import Scenario, load_scenario_dict, scenario_from_dict

if TYPE_CHECKING:  # rclpy is imported where the nodes start (open), not with the module
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from iqv_metrics.evaluation.evaluate_cli import Evaluation

from iqv_metrics.nodeset.description import nodeset_parameters
from iqv_metrics.nodeset.parameters import records_applied, write_params_file
from iqv_metrics.nodeset.processes import (
    EXPERIMENT_NODE,
    NODES,
    START_ORDER,
    NodeProcess,
    NodeStartError,
    check_security,
    enclave_arguments,
    executable_path,
    log_tail,
    node_environment,
    start_node,
    stop_process,
    validate_node_parameters,
)
from iqv_metrics.nodeset.recorder import DiagnosticsWatch, RecordedStreams, Recorder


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


#: s: the longest wait, after the run, for recorder_node to take what the nodes published
RECORDER_SETTLE_TIMEOUT = 30.0


class Experiment:
    """Start the node set for a scenario, record, stop; reusable pieces for tests.

    When recorder_node records the run, this process subscribes /diagnostics only (the nodes'
    statistics, the simulator's progress and its end) and reads the run's series from the file
    after the run; without recorder_node its in-process Recorder keeps the streams.
    """

    #: False keeps the in-process recorder beside recorder_node (driver mode reads the internals live)
    SERIES_FROM_RECORDING = True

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
        # --- recording: every run is recorded unless record=False
        self.record = record
        #: this process subscribes the streams itself (no recorder_node to read them from)
        self.streams_in_process = not (record and self.SERIES_FROM_RECORDING)
        self.recording_path = (recording or out_dir / "run.mcap").resolve()
        recorder = {
            "output": str(self.recording_path),
            "overwrite": bool(overwrite),
            "manifest_file": str((out_dir / "manifest.json").resolve()),
        }
        # the node set as the launch files start it too, with this process's recorder (if any) as one more subscriber
        self.params = nodeset_parameters(
            scenario,
            base_dir,
            pacing=pacing,
            real_time_factor=real_time_factor,
            convention=convention,
            command_timeout=command_timeout,
            record=record,
            recorder=recorder,
            observers=int(self.streams_in_process),
            overrides=param_overrides,
        )
        self._manifest_extra: dict[str, Any] = {
            "scenario_file": scenario_file,
            "pacing": pacing,
            "frame_convention": convention,
            "real_time_factor": float(real_time_factor),
        }
        self.env = node_environment(domain_id)  # ROS_SECURITY_* included, unchanged
        check_security(enclave_root, self.env)
        self.processes: dict[str, NodeProcess] = {}
        self.params_files: dict[str, Path] = {}
        self._ros_node: Node | None = None
        self._executor: SingleThreadedExecutor | None = None
        self._thread: threading.Thread | None = None
        self.recorder: Recorder | None = None  # the in-process streams (streams_in_process)
        self.diagnostics: DiagnosticsWatch | None = None  # /diagnostics (the recorder's own when there is one)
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
        if self.streams_in_process:
            self.recorder = Recorder(self._ros_node, **self._stream_options())
            self.diagnostics = self.recorder
        else:
            self.diagnostics = DiagnosticsWatch(self._ros_node)
        self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self._ros_node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _stream_options(self) -> dict[str, Any]:
        """Which streams make the series, for the in-process Recorder and RecordedStreams alike."""
        return {
            "applied": records_applied(self.scenario, self.pacing),
            "truth": self.scenario.sensors is not None,  # the metrics score odom_true, the plant's state
            "error_rotation": str(self.scenario.controller_cfg.get("error_rotation", "heading")),
        }

    def _watch(self) -> DiagnosticsWatch:
        if self.diagnostics is None:
            raise RuntimeError("the experiment's ROS node does not exist before open()")
        return self.diagnostics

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
        n = sc.steps
        end_ns = n * int(round(sc.dt * 1e9))
        diag = self._watch()
        error: str | None = None
        ended, diverged = False, None
        try:
            self._start_run()
            ended, diverged, error = self._wait_for_end(end_ns)
            # final statistics: the simulator publishes them when done; wait for the controller's next ones
            t_end = time.monotonic()
            ctrl_name = NODES["controller"][2]
            while time.monotonic() - t_end < 3.0 and diag.diag_time_of(ctrl_name) < t_end:
                time.sleep(0.05)
            if self.recorder is None and "recorder" in self.processes:
                self._wait_for_the_recorder(diag, t_end)
        except KeyboardInterrupt:
            error = "interrupted"
        except RuntimeError as exc:
            error = str(exc)
        sim_stats = dict(diag.diagnostics_of(NODES["sim"][2]) or {})
        ctrl_stats = dict(diag.diagnostics_of(NODES["controller"][2]) or {})
        for key in ("controller", "trajectory", "sim"):
            if key in self.processes:
                stop_process(self.processes[key])
        evaluation, rec_metrics, rec_error = self._stop_and_evaluate_recording()  # --- recording
        wall = time.monotonic() - t_wall
        series: SeriesResult | None = None
        completed = False
        if ended or diverged is not None:
            series, completed, problem = self.series_of_run(ended, end_ns, evaluation)
            error = error or problem
        metrics: dict[str, float] = {}
        missing: list[int] = []
        if series is not None and completed:
            missing = [k for k in series.check_grid(sc.dt, n) if k % sc.control_steps == 0]
            if not missing:
                metrics = compute_metrics(series.series, sc.vessel, sc.current, sc.metrics_mean, sc.metrics_after)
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

    def _start_run(self) -> None:
        """Start recorder_node, the simulator, the trajectory and the controller, each once what it needs is
        there (RuntimeError naming what did not come)."""
        rec = self.recorder
        if self.record:  # --- recording: subscribed before any publisher exists
            self.start("recorder")
            # recorder_node, and this process when it keeps the streams too
            if not self.wait_for_subscribers("controller/internals", 1 + int(rec is not None)):
                raise RuntimeError("recorder_node did not subscribe within 30 s (see logs/recorder.log)")
        self.start("sim")
        self.start("trajectory")
        if not (self.wait_for_publishers("odom") and self.wait_for_publishers("wrench_applied")):
            raise RuntimeError("the simulator's topics did not appear within 30 s")
        if rec is not None:
            # the in-process recorder must see the simulator's streams before the controller can start the
            # run: it receives t_0 (re-published until the controller answers), then it is matched. The
            # simulator itself holds its first step until recorder_node's subscriptions have matched.
            end = time.monotonic() + 30.0
            while rec.last_ns["odom"] < 0 and time.monotonic() < end:
                self.check_started()
                time.sleep(0.02)
        self.start("controller")
        if not self.wait_for_publishers("controller/internals"):
            raise RuntimeError("the controller's topics did not appear within 30 s")

    def _progress(self, sim_diag: Mapping[str, str]) -> float:
        """Sim time reached (s; -1 before any): the in-process odometry's last stamp, else the simulator's
        own count in /diagnostics (once a second)."""
        if self.recorder is not None:
            last = self.recorder.last_ns["odom"]
            return last * 1e-9 if last >= 0 else -1.0
        try:
            return float(sim_diag["t"])
        except (KeyError, ValueError):
            return -1.0

    def _wait_for_the_recorder(self, diag: DiagnosticsWatch, since: float) -> None:
        """Keep the nodes up until recorder_node has taken what they published: its received counts (its
        /diagnostics, once a second) the same in two reports after ``since``. A reliable, volatile stream
        loses what its publisher had not delivered when that process exits, and a busy recorder can be
        hundreds of messages behind a fast lockstep run. At most RECORDER_SETTLE_TIMEOUT s."""
        name = NODES["recorder"][2]
        seen, last = since, None
        deadline = time.monotonic() + RECORDER_SETTLE_TIMEOUT
        while time.monotonic() < deadline:
            t = diag.diag_time_of(name)
            if t > seen:
                seen = t
                values = diag.diagnostics_of(name) or {}
                counts = sorted(
                    (k, v) for k, v in values.items() if k.endswith(".received") and "/diagnostics" not in k
                )
                if counts == last:
                    return
                last = counts
            time.sleep(0.05)

    def _wait_for_end(self, end_ns: int) -> tuple[bool, float | None, str | None]:
        """(ended, diverged_at, error) once the run ended, diverged, lost a node or stalled. It ended when the
        in-process streams hold t_n, or, read from the file afterwards, when the simulator reports done."""
        rec, diag = self.recorder, self._watch()
        last_progress = (time.monotonic(), -1.0)
        while True:
            time.sleep(0.05)
            now = time.monotonic()
            if rec is not None and all(rec.last_ns[k] >= end_ns for k in rec.topics):
                return True, None, None
            sim_diag = diag.diagnostics_of(NODES["sim"][2]) or {}
            if "diverged_at" in sim_diag:
                return False, float(sim_diag["diverged_at"]), None
            if rec is None and sim_diag.get("done") == "True":
                return True, None, None
            for proc in self.processes.values():
                if not proc.alive():
                    proc.died_early = True
            dead = [p for p in self.processes.values() if p.died_early]
            if dead:
                return (
                    False,
                    None,
                    "a node exited before the run ended: "
                    + "; ".join(
                        f"{p.key} (code {p.popen.returncode}), last lines of {p.log_path}:\n{log_tail(p.log_path)}"
                        for p in dead
                    ),
                )
            progress = self._progress(sim_diag)
            if progress != last_progress[1]:
                last_progress = (now, progress)
            elif now - last_progress[0] > self.stall_timeout:
                return False, None, f"no progress for {self.stall_timeout} s at t = {max(progress, 0.0):.3f} s"

    def series_of_run(
        self, ended: bool, end_ns: int, evaluation: Evaluation | None = None
    ) -> tuple[SeriesResult | None, bool, str | None]:
        """(series, completed, problem) of a run that ended or diverged: the in-process streams', or those
        recorder_node's file holds, which must reach t_n on every stream for the run to be complete."""
        if self.recorder is not None:
            return self.recorder.series(), ended, None
        from iqv_metrics.bag.reader import read_recording

        try:  # the file evaluate_recording read, or (when it refused it) the file once more
            recording = evaluation.recording if evaluation is not None else read_recording(self.recording_path)
            streams = RecordedStreams(recording, **self._stream_options())
        except Exception as exc:  # an unreadable file, undecodable messages
            return None, False, f"no series: {self.recording_path} cannot be read ({type(exc).__name__}: {exc})"
        short = streams.short_of(end_ns) if ended else []
        if short:
            problem = f"the simulator reached t_n but {self.recording_path} holds " + ", ".join(short)
            return streams.series(), False, problem
        return streams.series(), ended, None

    # --- recording --------------------------------------------------------
    def wait_for_subscribers(self, topic: str, count: int = 1, timeout: float = 30.0) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if self._opened_node().count_subscribers(topic) >= count:
                return True
            self.check_started()
            time.sleep(0.02)
        return False

    def _stop_and_evaluate_recording(self) -> tuple[Evaluation | None, dict[str, float], str | None]:
        """Stop recorder_node (it finishes the file) and evaluate the MCAP with iqv-metrics' evaluator:
        (the evaluation, its metrics, why they are not the run's)."""
        proc = self.processes.get("recorder")
        if proc is None:
            return None, {}, None
        stop_process(proc)
        from iqv_metrics.evaluation.evaluate_cli import EvaluationError, evaluate_recording

        try:
            ev = evaluate_recording(self.recording_path)
        except EvaluationError as exc:
            return None, {}, str(exc)
        if ev.diverged_at is not None:
            return ev, {}, f"the recording diverged at t = {ev.diverged_at:.6g} s"
        if not ev.recording.intact:  # the recorder lost data: the file is truncated, damaged or unfinished
            problems = "; ".join(ev.recording.problems or ["no summary"])
            return ev, ev.metrics, "the recording is not intact: " + problems
        return ev, ev.metrics, None


def run_experiment(
    scenario_path: str | Path,
    sets: list[str] | None = None,
    out_dir: Path | None = None,
    **kwargs: Any,
) -> ExperimentResult:
    return load_and_run(Experiment, "experiments", scenario_path, sets, out_dir, validate=True, **kwargs)


def load_and_run(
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


def stats_line(label: str, stats: Mapping[str, Any], keys: Sequence[str]) -> str:
    """'label: key value, key value' for the keys a node's run statistics hold, in the given order."""
    return f"{label}: " + ", ".join(f"{k} {stats[k]}" for k in keys if k in stats)
