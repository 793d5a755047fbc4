"""The offline engine: one scenario in-process, in either coupling.

``sampled``: a digital controller. At t_k = k dt the controller reads the
state, updates its own states and computes tau_k; the plant integrates one
step with tau_k held (what the ROS node set does, step for step).

``continuous``: plant and controller states integrated together (the paper's
Simulink semantics), the controller evaluated at every integrator stage.

Both log every sample k = 0..n (n = round(T/dt)) with t_k = k dt.

With ``plant_thrusters`` the (box-clipped, if ``plant_saturation``) command is
allocated over the vessel's thrusters and drives the hull through their lag
(``iqv_vessel_sim.sim.plant.ThrusterPlant``; the delivered forces are plant
states). The applied wrench logged is the allocation's achieved wrench B c
(what thrust_allocator_node publishes on ``wrench_applied``), and per thruster
``thrust_<name>_cmd`` (the allocated command c, N) and ``thrust_<name>`` (the
force delivered at t_k, N) follow the controller's signals.

The loop's imperfections (``sensors``, ``control_period``, ``actuators``; sampled
coupling only) sit between the plant and the controller: the controller samples
every m = control_period / dt plant steps, from the measurement of
``iqv_vessel_sim.sim.sensors.SensorStream`` (noise, drift, latency, dropped
samples), and its command, after the saturation box and the dead zone, is held
for the m steps. The rows are then the controller's samples (t = k dt, k a
multiple of m), and x..r in them are the true state; with a sensor model the
pose errors x_E..y_e of the rows (and so every metric) are recomputed from the
true pose and the reference, so the metrics score the vessel, not what its
sensors said.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from iqv_controller.errors import PoseErrors, pose_error_values, reference_signal_values, tracking_signal_values
from iqv_controller.factory import Controller, sensed_velocity
from iqv_metrics.evaluation.metrics import (
    LimitEntry,
    ThrusterLimitEntry,
    compute_metrics,
    limit_report,
    thruster_report,
)
from iqv_metrics.evaluation.series import COMMON_SIGNALS
from iqv_metrics.scenario import Scenario
from iqv_trajectory.reference import Reference, ReferenceGenerator
from iqv_vessel_sim.model import clamp_wrench
from iqv_vessel_sim.sim.integrators import Integrator, get_integrator
from iqv_vessel_sim.sim.plant import Plant, ThrusterPlant, deadband, is_state_sane
from iqv_vessel_sim.sim.sensors import SensorStream


@dataclass
class RunResult:
    scenario: Scenario
    series: dict[str, NDArray[np.float64]]
    diverged_at: float | None = None
    metrics: dict[str, float] = field(default_factory=dict)
    limits: list[LimitEntry] = field(default_factory=list)
    thruster_limits: list[ThrusterLimitEntry] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.diverged_at is None


def thruster_signal_names(names: Sequence[str]) -> tuple[str, ...]:
    """Per thruster: the allocated command and the delivered force (N), in layout order."""
    return tuple(f"thrust_{n}{suffix}" for suffix in ("_cmd", "") for n in names)


def signal_names(controller: Controller, scenario: Scenario | None = None) -> tuple[str, ...]:
    names = COMMON_SIGNALS + tuple(controller.internal_names)
    if scenario is not None and scenario.plant_thrusters is not None:
        names += thruster_signal_names([t.name for t in scenario.vessel.thrusters])
    return names


def make_thruster_plant(scenario: Scenario, plant: Plant) -> ThrusterPlant | None:
    if scenario.plant_thrusters is None:
        return None
    return ThrusterPlant(plant, scenario.plant_thrusters, scenario.thruster_deadband)


def sample_row(
    t: float, s: Sequence[float], ref: Reference, out: Any, applied: tuple[float, float]
) -> tuple[float, ...]:
    """One logged row (order of signal_names(controller))."""
    row = (
        t,
        s[0],
        s[1],
        s[2],
        s[3],
        s[4],
        s[5],
        *reference_signal_values(ref),
        *tracking_signal_values(out),
        applied[0],
        applied[1],
    )
    return row + out.internals()


def plant_input(scenario: Scenario, tau_u: float, tau_r: float) -> tuple[float, float]:
    """The wrench the plant applies: the command, clipped to the thrust limits if enabled, then the dead zone."""
    if scenario.plant_saturation:
        lim = scenario.vessel.limits
        tau_u, tau_r = clamp_wrench(tau_u, tau_r, lim.tau_u_max, lim.tau_r_max)
    db_u, db_r = scenario.deadband
    if db_u > 0.0 or db_r > 0.0:
        return deadband(tau_u, db_u), deadband(tau_r, db_r)
    return tau_u, tau_r


class _TrueErrors:
    """A controller output with the pose errors of the true pose (the rows of a run with sensors)."""

    def __init__(self, out: Any, errors: PoseErrors) -> None:
        self._out, self.errors = out, errors
        self.tau_u, self.tau_r = out.tau_u, out.tau_r

    def internals(self) -> tuple[float, ...]:
        return self._out.internals()


def true_errors(scenario: Scenario, s: Sequence[float], ref: Reference) -> PoseErrors:
    """(x_E, y_E, psi_e, x_e, y_e) of the true pose s (the controller's own rotation of (17)-(18))."""
    degrees = scenario.controller_cfg.get("error_rotation") == "heading_degrees"
    return PoseErrors(*pose_error_values(s[0], s[1], s[2], ref.x_d, ref.y_d, ref.psi_d, degrees))


def run(scenario: Scenario) -> RunResult:
    """Run a scenario and compute its metrics (or report where it diverged)."""
    controller = scenario.make_controller()
    if scenario.coupling == "sampled":
        rows, diverged = _run_sampled(scenario, controller)
    else:
        rows, diverged = _run_continuous(scenario, controller)
    names = signal_names(controller, scenario)
    table = np.array(rows, dtype=float).reshape(len(rows), len(names))
    series = {name: table[:, i].copy() for i, name in enumerate(names)}
    result = RunResult(scenario, series, diverged)
    if diverged is None:
        result.metrics = compute_metrics(
            series, scenario.vessel, scenario.current, scenario.metrics_mean, scenario.metrics_after
        )
        result.limits = limit_report(series, scenario.vessel.limits)
        if scenario.plant_thrusters is not None:
            result.thruster_limits = thruster_report(
                series["t"],
                {t.name: series[f"thrust_{t.name}_cmd"] for t in scenario.vessel.thrusters},
                scenario.vessel.thrusters,
            )
    return result


def _initial_state(scenario: Scenario) -> list[float]:
    return list(scenario.start_pose) + list(scenario.start_velocity)


def loop_parts(scenario: Scenario) -> tuple[Plant, ThrusterPlant | None, ReferenceGenerator, Integrator]:
    """What a run of the scenario steps: the plant, its thrusters (None unless plant_thrusters), the
    reference and the integrator (the engine's loops and analysis.step_map build them here)."""
    plant = Plant(scenario.vessel, scenario.disturbance, scenario.current)
    thrusters = make_thruster_plant(scenario, plant)
    refgen = ReferenceGenerator(scenario.trajectory, initial_heading=scenario.start_pose[2])
    return plant, thrusters, refgen, get_integrator(scenario.integrator)


def _run_sampled(scenario: Scenario, controller: Controller) -> tuple[list[tuple[float, ...]], float | None]:
    plant, thrusters, refgen, step = loop_parts(scenario)
    dt, n = scenario.dt, scenario.steps
    m = scenario.control_steps  # the controller samples every m plant steps
    sensors = SensorStream(scenario.sensors) if scenario.sensors is not None else None
    s = _initial_state(scenario)
    if thrusters is not None:
        s += thrusters.initial_forces()
    states = None
    applied: tuple[float, float] = (0.0, 0.0)  # the held command (set at k = 0, a sample)
    alloc: Any = None
    rows: list[tuple[float, ...]] = []
    for k in range(n + 1):
        t = k * dt
        if sensors is not None:
            sensors.observe(k, s)
        if k % m:  # between samples: the command held
            s = _held_step(plant, thrusters, step, t, s, dt, applied, alloc)
            if not is_state_sane(s):
                return rows, (k + 1) * dt
            continue
        ref = refgen(t)
        xm = s if sensors is None else sensors.measure(k)
        um, vm = sensed_velocity(controller.measured_velocity, scenario.current, xm[2], xm[3], xm[4])
        out = controller.sampled_step(xm[0], xm[1], xm[2], um, vm, xm[5], ref, states, m * dt)
        states = out.states
        applied = plant_input(scenario, out.tau_u, out.tau_r)
        logged: Any = out if sensors is None else _TrueErrors(out, true_errors(scenario, s, ref))
        if thrusters is None:
            rows.append(sample_row(t, s, ref, logged, applied))
        else:
            alloc = thrusters.command(*applied)
            applied = (alloc.achieved[0], alloc.achieved[2])
            delivered = tuple(thrusters.delivered(s, alloc.forces))
            rows.append(sample_row(t, s, ref, logged, applied) + alloc.forces + delivered)
        if k == n:
            break
        if thrusters is None:
            s = step(plant.derivative, t, s, dt, applied[0], applied[1])
        else:
            s = thrusters.step(t, s, alloc.forces, dt, step)
        if not is_state_sane(s):
            return rows, (k + 1) * dt
    return rows, None


def _held_step(
    plant: Plant, thrusters: ThrusterPlant | None, step: Any, t: float, s: list[float], dt: float,
    applied: tuple[float, float], alloc: Any,
) -> list[float]:  # fmt: skip
    """One plant step between two controller samples, with the last sample's command held."""
    if thrusters is None:
        return step(plant.derivative, t, s, dt, applied[0], applied[1])
    return thrusters.step(t, s, alloc.forces, dt, step)


def continuous_loop(
    scenario: Scenario,
    controller: Controller,
    plant: Plant,
    thrusters: ThrusterPlant | None,
    refgen: ReferenceGenerator,
    m: int,
) -> tuple[
    Callable[[float, Sequence[float]], tuple[Reference, Any, bool, bool]],
    Callable[[float, Sequence[float]], list[float]],
]:
    """The continuous coupling's closed loop over y = the m plant states (hull, delivered thrust), then the
    controller's: (evaluate, derivative). evaluate(t, y) = (reference, the law's output at y, whether it
    saturates in surge, yaw); derivative(t, y) = dy/dt, the plant driven by that output, then the
    controller's rates (the engine integrates it, and analysis.step_map steps it)."""

    def evaluate(t: float, y: Sequence[float]) -> tuple[Reference, Any, bool, bool]:
        ref = refgen(t)
        um, vm = sensed_velocity(controller.measured_velocity, scenario.current, y[2], y[3], y[4])
        out, sat_u, sat_r = controller.output(y[0], y[1], y[2], um, vm, y[5], ref, y[m:])
        return ref, out, sat_u, sat_r

    def derivative(t: float, y: Sequence[float]) -> list[float]:
        _, out, sat_u, sat_r = evaluate(t, y)
        tu, tr = plant_input(scenario, out.tau_u, out.tau_r)
        if thrusters is None:
            d_plant = plant.derivative(t, y, tu, tr)
        else:
            d_plant = thrusters.continuous_derivative(t, y[:m], thrusters.command(tu, tr).forces)
        return d_plant + list(controller.rates(out, sat_u, sat_r))

    return evaluate, derivative


def _run_continuous(scenario: Scenario, controller: Controller) -> tuple[list[tuple[float, ...]], float | None]:
    plant, thrusters, refgen, step = loop_parts(scenario)
    dt, n = scenario.dt, scenario.steps
    m = 6 + (thrusters.n if thrusters is not None else 0)  # plant states (hull, delivered thrust), then controller
    evaluate, derivative = continuous_loop(scenario, controller, plant, thrusters, refgen, m)
    s0 = _initial_state(scenario)
    if thrusters is not None:
        s0 += thrusters.initial_forces()
    um0, vm0 = sensed_velocity(controller.measured_velocity, scenario.current, s0[2], s0[3], s0[4])
    y = s0 + controller.start_states(s0[0], s0[1], s0[2], um0, vm0, s0[5], refgen(0.0))
    rows = []
    for k in range(n + 1):
        t = k * dt
        ref, out, _, _ = evaluate(t, y)
        applied = plant_input(scenario, out.tau_u, out.tau_r)
        if thrusters is None:
            rows.append(sample_row(t, y, ref, out, applied))
        else:
            alloc = thrusters.command(*applied)
            rows.append(
                sample_row(t, y, ref, out, (alloc.achieved[0], alloc.achieved[2]))
                + alloc.forces
                + tuple(thrusters.delivered(y[:m], alloc.forces))
            )
        if k == n:
            break
        y = step(derivative, t, y, dt)
        if not is_state_sane(y):
            return rows, (k + 1) * dt
    return rows, None


def summary_json(result: RunResult) -> dict[str, Any]:
    out: dict[str, Any] = {"scenario": result.scenario.name, "coupling": result.scenario.coupling}
    if result.diverged_at is not None:
        out["diverged_at"] = result.diverged_at
    out.update(result.metrics)
    return out
