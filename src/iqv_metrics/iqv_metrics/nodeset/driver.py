"""Driver mode: the node set without the simulator, against a real vessel's driver on the wall clock
(docs/real-vessel.md).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from iqv_metrics.scenario import Scenario

if TYPE_CHECKING:  # rclpy is imported where the nodes start (open), not with the module
    pass

from iqv_metrics.nodeset.experiment import Experiment, ExperimentResult, load_and_run, stats_line
from iqv_metrics.nodeset.parameters import driver_node_parameters, write_params_file
from iqv_metrics.nodeset.processes import NODES, stop_process
from iqv_metrics.nodeset.recorder import Recorder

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
    return load_and_run(DriverExperiment, "driver", scenario_path, sets, out_dir, validate=False, **kwargs)


def driver_report(result: ExperimentResult) -> str:
    sc = result.scenario
    lines = [f"scenario {sc.name} against an external driver, {sc.duration} s of wall time ({result.out_dir})"]
    if result.error:
        lines.append(f"error: {result.error}")
    c, a = result.controller_stats, result.sim_stats
    if c:
        lines.append(
            stats_line(
                "controller",
                c,
                (
                    "samples",
                    "rejected_inputs",
                    "zero_wrenches",
                    "stale_odometry",
                    "stale_reference",
                    "interpolated",
                    "latency_p50_us",
                    "latency_p99_us",
                ),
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
