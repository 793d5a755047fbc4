"""The offline engine's step map x_{k+1} = F(t_k, x_k), with every state exposed (docs/analysis.md).

The state is what the engine carries from one sample to the next: the plant
(x, y, psi, u, v, r, and the delivered thruster forces with ``plant_thrusters``)
followed by the controller's own states (IQV: int zeta_1e, int zeta_3e,
f_u_hat, f_zeta3_hat; CL: I1, I2). ``EngineStep.advance`` is the body of the
engine's loops (``iqv_metrics.offline.engine``) with the same objects and the
same calls in the same order (in the continuous coupling the engine's own
derivative, ``engine.continuous_loop``); tests/unit/test_analysis.py iterates it against
``engine.run`` and requires the logged states bit for bit, so the analysis
linearises the engine itself, not a second model of it.

``PathFrame`` expresses a state relative to the reference: position error in
the path's axes (along, cross), heading relative to psi_d, everything else as
is. On a straight path (and on a circle, for a controller and plant that are
invariant under rotation) the step map in this frame does not depend on t_k,
so a steady operating point is a fixed point of it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from iqv_controller.factory import sensed_velocity
from iqv_metrics.offline.engine import continuous_loop, loop_parts, plant_input
from iqv_metrics.scenario import Scenario
from iqv_trajectory.reference import Reference
from iqv_trajectory.trajectories import Circle, Linear
from iqv_vessel_sim.current import OceanCurrent
from iqv_vessel_sim.sim.disturbances import NO_DISTURBANCE

#: The controller's own states, by controller type (order of IqvOutput.states / ClOutput.states).
CONTROLLER_STATES = {
    "iqv": ("int_zeta_1e", "int_zeta_3e", "f_u_hat", "f_zeta3_hat"),
    "cl": ("I1", "I2"),
}
#: The plant's states in the path frame: along-track and cross-track position error (m), heading
#: relative to psi_d (rad), body velocities (m/s, rad/s).
PATH_STATES = ("x_p", "y_p", "psi_p", "u", "v", "r")

Vector = NDArray[np.float64]


class AnalysisError(ValueError):
    """The scenario has no operating point the linearisation can use (the message says why)."""


class EngineStep:
    """One sample of the offline engine for a scenario, in its coupling (module doc)."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.controller = scenario.make_controller()
        self.plant, self.thrusters, self.refgen, self.integrator = loop_parts(scenario)
        self.dt = scenario.dt
        self.n_plant = 6 + (self.thrusters.n if self.thrusters is not None else 0)
        self.controller_states = CONTROLLER_STATES[scenario.controller_type]
        thruster_names = tuple(f"thrust_{n}" for n in self.thrusters.names) if self.thrusters is not None else ()
        self.state_names = PATH_STATES + thruster_names + self.controller_states
        self._derivative = None
        if scenario.coupling == "continuous":
            _, self._derivative = continuous_loop(
                scenario, self.controller, self.plant, self.thrusters, self.refgen, self.n_plant
            )

    @property
    def size(self) -> int:
        return len(self.state_names)

    def initial(self) -> tuple[list[float], list[float] | None]:
        """The engine's state at t = 0: plant, and the controller's (None in the sampled coupling, where
        the controller initialises its states from the first sample)."""
        sc = self.scenario
        s = list(sc.start_pose) + list(sc.start_velocity)
        if self.thrusters is not None:
            s += self.thrusters.initial_forces()
        if sc.coupling == "sampled":
            return s, None
        um, vm = sensed_velocity(self.controller.measured_velocity, sc.current, s[2], s[3], s[4])
        return s, list(self.controller.start_states(s[0], s[1], s[2], um, vm, s[5], self.refgen(0.0)))

    def advance(self, t: float, s: Sequence[float], c: Sequence[float] | None) -> tuple[list[float], list[float]]:
        """(plant, controller) at t + dt from those at t (engine._run_sampled / _run_continuous, one step)."""
        if self._derivative is not None:
            assert c is not None
            y = self.integrator(self._derivative, t, list(s) + list(c), self.dt)
            return y[: self.n_plant], y[self.n_plant :]
        sc, ctrl = self.scenario, self.controller
        ref = self.refgen(t)
        um, vm = sensed_velocity(ctrl.measured_velocity, sc.current, s[2], s[3], s[4])
        out = ctrl.sampled_step(s[0], s[1], s[2], um, vm, s[5], ref, c, self.dt)
        applied = plant_input(sc, out.tau_u, out.tau_r)
        if self.thrusters is None:
            s_next = self.integrator(self.plant.derivative, t, s, self.dt, applied[0], applied[1])
        else:
            alloc = self.thrusters.command(*applied)
            s_next = self.thrusters.step(t, s, alloc.forces, self.dt, self.integrator)
        return list(s_next), list(out.states)

    def command(self, t: float, s: Sequence[float], c: Sequence[float]) -> tuple[float, float]:
        """The wrench (tau_u N, tau_r N m) the controller commands at t from these states (sampled: the
        update-then-act sample, whose states c are those before the sample)."""
        sc, ctrl = self.scenario, self.controller
        ref = self.refgen(t)
        um, vm = sensed_velocity(ctrl.measured_velocity, sc.current, s[2], s[3], s[4])
        if sc.coupling == "sampled":
            out: Any = ctrl.sampled_step(s[0], s[1], s[2], um, vm, s[5], ref, c, self.dt)
        else:
            out, _, _ = ctrl.output(s[0], s[1], s[2], um, vm, s[5], ref, c)
        return float(out.tau_u), float(out.tau_r)


def _wrap(a: float) -> float:
    """a wrapped to (-pi, pi] (rad)."""
    w = math.remainder(a, 2.0 * math.pi)
    return math.pi if w == -math.pi else w


def straight_path_variant(scenario: Scenario, path: Linear, nominal: bool = False) -> Scenario:
    """The scenario on a straight path, without disturbance or current: its plant, controller, coupling
    and dt only (``nominal``: the plant is the design vessel, without plant_scale)."""
    out = dataclasses.replace(
        scenario,
        trajectory=path,
        disturbance=NO_DISTURBANCE,
        current=OceanCurrent(),
        start_pose=(path.start[0], path.start[1], math.atan2(path.velocity[1], path.velocity[0])),
        start_velocity=(0.0, 0.0, 0.0),
    )
    if nominal:
        out = dataclasses.replace(out, vessel=scenario.design_vessel, model_vessel=None)
    return out


def check_stationary(scenario: Scenario) -> str:
    """The kind of path ("straight" or "circle") if the reference is stationary in the path frame for
    this scenario, else AnalysisError saying what prevents it."""
    traj = scenario.trajectory
    if not scenario.disturbance.is_constant:
        raise AnalysisError(
            "disturbance: a time-varying disturbance has no steady operating point; analyse with a constant "
            "one or none (--set disturbance=null)"
        )
    if isinstance(traj, Linear):
        if math.hypot(*traj.velocity) < 1e-9:
            raise AnalysisError("trajectory.velocity: expected a moving reference (non-zero velocity)")
        return "straight"
    if isinstance(traj, Circle):
        if scenario.controller_type != "iqv":
            raise AnalysisError(
                "trajectory: on a circle only the IQV controller has a steady operating point in the path "
                "frame (the CL controller's integrals are earth-frame vectors); analyse a linear path"
            )
        if scenario.current.V_x != 0.0 or scenario.current.V_y != 0.0:
            raise AnalysisError("current: an earth-frame current makes a circle non-stationary; analyse without it")
        if scenario.controller_cfg.get("error_rotation", "heading") != "heading":
            raise AnalysisError(
                "controller.error_rotation: the heading_degrees reading is not invariant under rotation, so a "
                "circle has no steady operating point with it; analyse a linear path"
            )
        return "circle"
    raise AnalysisError(
        f"trajectory.type: a {type(traj).__name__.lower()} path has no steady operating point (its reference "
        "is not stationary in any path frame); analyse a linear or circle path"
    )


class PathFrame:
    """Engine states <-> states relative to the reference at t (module doc)."""

    def __init__(self, step: EngineStep) -> None:
        self.step = step
        self.n_plant = step.n_plant

    def reference(self, t: float) -> Reference:
        return self.step.refgen(t)

    def absolute(self, t: float, z: Sequence[float] | Vector) -> tuple[list[float], list[float]]:
        ref = self.reference(t)
        c, s = math.cos(ref.psi_d), math.sin(ref.psi_d)
        a, b = z[0], z[1]
        plant = [ref.x_d + c * a - s * b, ref.y_d + s * a + c * b, ref.psi_d + z[2]] + list(z[3 : self.n_plant])
        return plant, list(z[self.n_plant :])

    def relative(self, t: float, plant: Sequence[float], ctrl: Sequence[float]) -> Vector:
        ref = self.reference(t)
        c, s = math.cos(ref.psi_d), math.sin(ref.psi_d)
        dx, dy = plant[0] - ref.x_d, plant[1] - ref.y_d
        head = [c * dx + s * dy, -s * dx + c * dy, _wrap(plant[2] - ref.psi_d)]
        return np.array(head + list(plant[3:]) + list(ctrl), dtype=float)

    def guess(self) -> Vector:
        """A first guess of the operating point: on the path at the reference's speed and turn rate."""
        ref = self.reference(0.0)
        z = np.zeros(self.step.size)
        z[3], z[5] = ref.u_d, ref.r_d
        return z


def relative_map(step: EngineStep, frame: PathFrame, t0: float = 0.0) -> Callable[[Vector], Vector]:
    """G(z): the engine's step from t0 to t0 + dt in the path frame."""

    def G(z: Vector) -> Vector:
        plant, ctrl = frame.absolute(t0, z)
        plant1, ctrl1 = step.advance(t0, plant, ctrl)
        return frame.relative(t0 + step.dt, plant1, ctrl1)

    return G
