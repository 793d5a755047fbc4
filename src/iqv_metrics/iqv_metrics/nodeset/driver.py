"""Driver mode: the node set without the simulator, against a real vessel's driver on the wall clock
(docs/real-vessel.md); with a manoeuvre plan, manoeuvre_node in place of the controller and the trajectory
(docs/from-your-boat.md, step 1).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from iqv_controller.manoeuvres import Manoeuvre, Programme
from iqv_metrics.scenario import Scenario

if TYPE_CHECKING:  # rclpy is imported where the nodes start (open), not with the module
    pass

from iqv_metrics.nodeset.experiment import Experiment, ExperimentResult, load_and_run, stats_line
from iqv_metrics.nodeset.parameters import driver_node_parameters, write_params_file
from iqv_metrics.nodeset.processes import NODES, stop_process
from iqv_metrics.nodeset.recorder import Recorder

#: s between starting trajectory_node and its t = 0 in driver mode (discovery of the new publisher)
DRIVER_START_LEAD_S = 3.0
#: s beyond the plan's length that a manoeuvre run may take (manoeuvre_node's start and first odometry)
MANOEUVRE_SLACK_S = 30.0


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

    With ``manoeuvres`` (a plan, ``iqv_controller.manoeuvres``) manoeuvre_node runs it open loop in
    place of the controller and the trajectory, bounded by the scenario's vessel's limits box; the
    run lasts until the node reports the plan done, and the recording (every topic: odom,
    wrench_cmd, wrench_applied, thrusters/<name>/cmd) is what ``iqv-identify`` reads.
    """

    SERIES_FROM_RECORDING = False  # the tracking figures come from the internals received here (driver_tracking)

    def __init__(
        self,
        scenario: Scenario,
        base_dir: Path | None,
        out_dir: Path,
        driver_timeout: float = 30.0,
        start_lead: float = DRIVER_START_LEAD_S,
        manoeuvres: Sequence[Manoeuvre] | None = None,
        **kwargs: Any,
    ) -> None:
        overrides = kwargs.pop("param_overrides", None)
        super().__init__(scenario, base_dir, out_dir, **kwargs)
        self.params = driver_node_parameters(self.params, scenario)
        self.plan = tuple(manoeuvres or ())
        if self.plan:
            self.params = manoeuvre_node_parameters(self.params, scenario, self.plan)
            self._manifest_extra["manoeuvres"] = [m.to_dict() for m in self.plan]  # the recording names its plan
        for key, extra in (overrides or {}).items():
            self.params[key].update(extra)
        self.driver_timeout = driver_timeout
        self.start_lead = start_lead
        self.command_timeout = float(self.params.get("allocator", {}).get("command_timeout", 0.5))

    def open(self) -> None:
        super().open()
        rec = self.recorder
        assert rec is not None and self._ros_node is not None
        # this process reads controller/internals only: a driver's odometry is not its business
        for sub in [s for s in rec.subs if s.topic_name.endswith("odom")]:
            self._ros_node.destroy_subscription(sub)
            rec.subs.remove(sub)

    def _start_vessel_side(self) -> None:
        """Wait for the driver's odom, then start the recorder and the allocator (RuntimeError naming what failed)."""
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

    def _stop(self, commanders: Sequence[str]) -> None:
        """Stop the commanders, let the allocator's watchdog command 0 N, stop the allocator and the recorder."""
        for key in commanders:
            if key in self.processes:
                stop_process(self.processes[key])
        if "allocator" in self.processes:
            time.sleep(self.command_timeout + 0.3)  # the watchdog commands 0 N to every thruster first
            stop_process(self.processes["allocator"])
        if "recorder" in self.processes:
            stop_process(self.processes["recorder"])

    def _died(self) -> bool:
        for proc in self.processes.values():
            if not proc.alive():
                proc.died_early = True
        return any(p.died_early for p in self.processes.values())

    def run(self) -> ExperimentResult:
        if self.plan:
            return self.run_manoeuvres()
        t_wall = time.monotonic()
        rec = self.recorder
        assert rec is not None
        error = None
        completed = False
        try:
            self._start_vessel_side()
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
                if self._died():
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
        self._stop(("trajectory", "controller"))
        return self._result(completed, driver_tracking(rec), alloc_stats, ctrl_stats, t_wall, error)

    def _result(
        self,
        completed: bool,
        metrics: dict[str, float],
        alloc_stats: dict[str, str],
        commander_stats: dict[str, str],
        t_wall: float,
        error: str | None,
    ) -> ExperimentResult:
        return ExperimentResult(
            self.scenario,
            self.out_dir,
            completed,
            None,
            metrics,
            list(self.processes.values()),
            alloc_stats,
            commander_stats,
            [],
            time.monotonic() - t_wall,
            None,
            error,
            self.recording_path if self.record else None,
            {},
            None,
        )

    def run_manoeuvres(self) -> ExperimentResult:
        """The plan through manoeuvre_node until it reports the plan done (class doc)."""
        t_wall = time.monotonic()
        rec = self.recorder
        assert rec is not None
        error, completed = None, False
        name = NODES["manoeuvre"][2]
        duration = Programme(self.plan, self.scenario.vessel.limits).duration
        try:
            self._start_vessel_side()
            self.start("manoeuvre")
            if not self.wait_for_publishers("wrench_cmd"):
                raise RuntimeError("manoeuvre_node's topics did not appear within 30 s")
            end = time.monotonic() + duration + MANOEUVRE_SLACK_S
            while not completed:
                time.sleep(0.05)
                completed = (rec.diagnostics_of(name) or {}).get("done") == "True"
                if self._died():
                    error = "a node exited before the plan ended"
                    break
                if time.monotonic() > end:
                    plan_s = (rec.diagnostics_of(name) or {}).get("plan_s", "0")
                    error = f"the plan ({duration:g} s) was not done within {duration + MANOEUVRE_SLACK_S:g} s "
                    error += f"(manoeuvre_node had run {plan_s} s of it; see logs/manoeuvre.log)"
                    break
        except KeyboardInterrupt:
            error = "interrupted"
        except RuntimeError as exc:
            error = str(exc)
        stats = dict(rec.diagnostics_of(name) or {})
        alloc_stats = dict(rec.diagnostics_of(NODES["allocator"][2]) or {})
        self._stop(("manoeuvre",))
        return self._result(completed, {}, alloc_stats, stats, t_wall, error)


def manoeuvre_node_parameters(
    params: dict[str, dict[str, Any]], scenario: Scenario, plan: Sequence[Manoeuvre]
) -> dict[str, dict[str, Any]]:
    """Driver-mode parameters with manoeuvre_node (the plan, the controller's vessel and frames, the scenario's
    control period) in place of the controller and the trajectory."""
    out = {k: v for k, v in params.items() if k not in ("controller", "trajectory")}
    ctrl = params["controller"]
    out["manoeuvre"] = {
        "use_sim_time": False,
        **{k: ctrl[k] for k in ("vessel_file", "vessel_overrides", "damping_model", "frame_convention")},
        "plan": yaml.safe_dump([m.to_dict() for m in plan], default_flow_style=True, sort_keys=False).strip(),
        "sample_period": float(scenario.control_period),
    }
    return out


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
    c, a = result.controller_stats, result.sim_stats
    plan = "plan_duration_s" in c  # manoeuvre_node's statistics
    span = f"a {c['plan_duration_s']} s manoeuvre plan" if plan else f"{sc.duration} s of wall time"
    lines = [f"scenario {sc.name} against an external driver, {span} ({result.out_dir})"]
    if result.error:
        lines.append(f"error: {result.error}")
    if plan:
        keys = ("plan_s", "samples", "zero_wrenches", "rejected_odometry")
        lines.append(stats_line("manoeuvre", c, keys))
    elif c:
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
        if plan:
            lines.append(
                f"identify: iqv-identify {result.recording} --out my_boat.yaml --prior VESSEL (docs/identification.md)"
            )
    return "\n".join(lines)
