"""vessel_sim_node: the simulated vessel (eqs. 1-3 with f_E and a current) as a ROS 2 node.

Subscribes ``wrench_cmd`` (geometry_msgs/WrenchStamped, body frame:
force.x = tau_u, torque.z = tau_r); publishes ``odom`` (nav_msgs/Odometry),
``/clock``, ``wrench_applied`` (the wrench integrated over [t_k, t_k+1),
after the optional thrust saturation) and ``/diagnostics`` (run statistics).

Sim time: t_k = k dt, stamped k * round(dt * 1e9) ns; the plant integrates one
step (RK3 by default) with the command held. Pacing:

- ``lockstep``: after publishing t_k the node waits for the command stamped
  t_k, then integrates at once (deterministic, as fast as the loop allows).
  No command within ``command_timeout`` (wall s): the last command is held,
  the timeout counted and warned about (throttled).
- ``realtime``: one step every dt / real_time_factor wall seconds; a command
  stamped t_k (or later) that has arrived by then is applied, else the last
  one is held and a deadline miss counted.

Both start with a handshake (``wait_for_controller``): t_0 is re-published
until the first command answers it; those waits are not timeouts. With
``duration`` > 0 the node stops advancing after t_n, n = round(duration/dt),
once the command for t_n has arrived (and keeps spinning until SIGINT).
"""
from __future__ import annotations

import math
import time
from typing import Any

import rclpy.logging
from rclpy.clock import Clock, ClockType
from rcl_interfaces.msg import SetParametersResult
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock as ClockMsg

from iqv_vessel_sim import frames
from iqv_vessel_sim.ros import conversions as conv
from iqv_vessel_sim.config_paths import resolve_config_file
from iqv_vessel_sim.current import current_from_config
from iqv_vessel_sim.sim.disturbances import disturbance_from_config
from iqv_vessel_sim.sim.integrators import INTEGRATORS, get_integrator
from iqv_vessel_sim.model import clamp_wrench, load_vessel
from iqv_vessel_sim.sim.plant import Plant, is_state_sane
from iqv_vessel_sim.ros.node_support import (
    CLOCK_QOS, DIAGNOSTICS_QOS, data_qos, declare, declare_frame_parameters, declare_vessel_parameters,
    parameter_error, run_node, yaml_block,
)
from iqv_vessel_sim.validation import require_vector

PACING_MODES = ("lockstep", "realtime")
WARN_THROTTLE_S = 2.0

class VesselSimNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("vessel_sim", **kwargs)
        self.vessel, self.vessel_path = declare_vessel_parameters(self)
        dt = declare(self, "dt", 0.03, "Integration step and sample period (t_k = k dt).", "s",
                     read_only=True, minimum=1e-6, maximum=10.0)
        duration = declare(self, "duration", 0.0,
                           "Run length; the node stops advancing after t_n, n = round(duration/dt). 0 runs forever.",
                           "s", read_only=True, minimum=0.0)
        start_pose = declare(self, "start_pose", [0.0, 0.0, 0.0],
                             "Initial pose [x, y, psi] in the NED earth frame (the paper's convention).",
                             "m, m, rad", read_only=True)
        start_velocity = declare(self, "start_velocity", [0.0, 0.0, 0.0],
                                 "Initial body velocity [u, v, r] in the FRD body frame.", "m/s, m/s, rad/s",
                                 read_only=True)
        dist_text = declare(self, "disturbance", "",
                            "Body-frame disturbance f_E as a YAML string, the scenario's 'disturbance' block "
                            "(type none | constant with f_u, f_v, f_r | sinusoids); empty for none.",
                            "YAML, N and N m", read_only=True)
        current = declare(self, "current", [0.0, 0.0],
                          "Constant ocean current [V_x, V_y] in the NED earth frame.", "m/s", read_only=True)
        integrator = declare(self, "integrator", "rk3", "Fixed-step integrator (rk3 = Bogacki-Shampine, ode3).",
                             read_only=True, choices=tuple(INTEGRATORS))
        self.saturation = declare(self, "plant_saturation", False,
                                  "Clip the command to the vessel's thrust limits (tau_u_max, tau_r_max) before "
                                  "integrating; wrench_applied then shows the clipped wrench.", read_only=True)
        self.pacing = declare(self, "pacing", "lockstep",
                              "lockstep: advance when the command for the current step has arrived; realtime: "
                              "one step every dt / real_time_factor wall seconds.",
                              read_only=True, choices=PACING_MODES)
        self.rtf = declare(self, "real_time_factor", 1.0, "Sim seconds per wall second in realtime pacing.",
                           "1", read_only=True, minimum=1e-3, maximum=1e4)
        self.command_timeout = declare(self, "command_timeout", 1.0,
                                       "Lockstep: wall time to wait for the command of a step before holding "
                                       "the last one. Realtime: a command older than this (sim time) is "
                                       "counted as a timeout (and held).", "s", minimum=1e-3, maximum=3600.0)
        self.wait_for_controller = declare(self, "wait_for_controller", True,
                                           "Start-up handshake: re-publish t_0 until a command answers it.",
                                           read_only=True)
        self.wait_subscribers = declare(self, "wait_for_subscribers", 0,
                                        "Start-up handshake: also wait until odom has this many matched "
                                        "subscriptions (the controller and any recorders), so that no sample is "
                                        "lost.", "subscriptions", read_only=True, minimum=0, maximum=100)
        self.republish_period = declare(self, "startup_republish_period", 0.2,
                                        "Wall period of re-publishing t_0 during the handshake.", "s",
                                        minimum=1e-3, maximum=60.0)
        depth = declare(self, "qos_depth", 100, "Keep-last depth of odom and wrench_applied (reliable, transient-local).",
                        "messages", read_only=True, minimum=1, maximum=100000)
        self.clock_every = declare(self, "clock_every", 1,
                                   "Publish /clock every this many steps (1: every step; odometry is always "
                                   "published every step and carries the exact stamp).", "steps",
                                   read_only=True, minimum=1, maximum=1000)
        self.diag_period = declare(self, "diagnostics_period", 1.0, "Wall period of /diagnostics.", "s",
                                   read_only=True, minimum=0.01, maximum=3600.0)
        self.convention, world_id, body_id = declare_frame_parameters(self)

        # --- validate the structured parameters with the pure loaders ---
        try:
            sp = require_vector(list(start_pose), "start_pose", 3)
            sv = require_vector(list(start_velocity), "start_velocity", 3)
        except ValueError as exc:
            raise parameter_error(exc) from None
        try:
            disturbance = disturbance_from_config(yaml_block("disturbance", dist_text), "disturbance")
        except ValueError as exc:
            raise parameter_error(exc) from None
        try:
            vc = require_vector(list(current), "current", 2)
            ocean = current_from_config({"V_x": vc[0], "V_y": vc[1]}, "current")
        except ValueError as exc:
            raise parameter_error(exc) from None
        self.plant = Plant(self.vessel, disturbance, ocean)
        self.step_fn = get_integrator(integrator)
        self.dt = float(dt)
        self.dt_ns = conv.seconds_to_ns(self.dt)
        if self.dt_ns <= 0:
            raise ValueError("parameter 'dt': below 1 ns")
        self.n_steps = int(round(duration / self.dt)) if duration > 0.0 else None

        # --- state ---
        self.k = 0
        self.s = list(sp) + list(sv)
        self.cmd = (0.0, 0.0)  # last command (tau_u, tau_r), FRD
        self.cmd_stamp = -1  # stamp (ns) of the last accepted command
        self.have_cmd_k = False  # the command for the current step has arrived
        self.started = not self.wait_for_controller
        self.done = False
        self.diverged_at: float | None = None
        self.stats = {
            "steps": 0, "timeouts": 0, "deadline_misses": 0, "rejected_commands": 0,
            "late_commands": 0, "unexpected_stamps": 0, "overruns": 0,
        }
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._last_warn: dict[str, float] = {}
        self._wall_start: float | None = None
        self._wall_end: float | None = None

        # --- interfaces ---
        # Publishers without the default QoS-event handlers: each is a waitable that the executor
        # re-adds to its wait set on every wake-up (one per step here); subscribers keep theirs.
        quiet = PublisherEventCallbacks(use_default_callbacks=False)
        self.pub_clock = self.create_publisher(ClockMsg, "/clock", CLOCK_QOS, event_callbacks=quiet)
        self.pub_odom = self.create_publisher(Odometry, "odom", data_qos(depth, transient_local=True),
                                              event_callbacks=quiet)
        self.pub_applied = self.create_publisher(WrenchStamped, "wrench_applied", data_qos(depth, transient_local=True),
                                                 event_callbacks=quiet)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", DIAGNOSTICS_QOS, event_callbacks=quiet)
        self.sub_cmd = self.create_subscription(WrenchStamped, "wrench_cmd", self._on_command, data_qos(10))
        self.odom_msg = conv.new_odometry(world_id, body_id)
        self.applied_msg = conv.new_wrench(body_id)
        self.clock_msg = ClockMsg()

        self._wait_since = time.monotonic()
        self._last_republish = self._wait_since
        self.watch_timer = self.create_timer(0.02, self._on_watch, clock=self._steady)
        self.rt_timer = None
        if self.pacing == "realtime":
            # A fine timer checked against the ideal schedule t_wall = start + k dt / rtf: a periodic
            # timer of one step's period drifts late by the executor's latency on every tick.
            period = self.dt / self.rtf
            self.rt_timer = self.create_timer(max(min(period / 4.0, 0.002), 0.00025), self._on_rt_tick,
                                              clock=self._steady, autostart=self.started)
            self._rt_next = None
        self.diag_timer = self.create_timer(self.diag_period, self.publish_diagnostics, clock=self._steady)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.get_logger().info(
            f"vessel {self.vessel.name} from {self.vessel_path}, dt = {self.dt} s, pacing {self.pacing}"
            + (f" x{self.rtf}" if self.pacing == "realtime" else "")
            + f", frames {self.convention} ({world_id}/{body_id}), "
            + (f"{self.n_steps} steps" if self.n_steps is not None else "no end")
        )
        self._publish_state()
        if self.started:
            self._begin()

    # ------------------------------------------------------------------ helpers
    @property
    def t(self) -> float:
        return self.k * self.dt  # t_k = k dt, as the offline engine

    @property
    def stamp(self) -> int:
        return self.k * self.dt_ns

    def _warn(self, key: str, text: str) -> None:
        now = time.monotonic()
        if now - self._last_warn.get(key, -1e9) >= WARN_THROTTLE_S:
            self._last_warn[key] = now
            self.get_logger().warning(text)

    def _publish_state(self, applied: WrenchStamped | None = None) -> None:
        """Odometry of t_k first (it starts the controller's work), then the wrench applied over the
        step just integrated, then /clock."""
        ns = self.stamp
        conv.set_stamp(self.clock_msg.clock, ns)
        s = self.s
        conv.fill_odometry(self.odom_msg, ns, self.convention, s[0], s[1], s[2], s[3], s[4], s[5])
        self.pub_odom.publish(self.odom_msg)
        if applied is not None:
            self.pub_applied.publish(applied)
        if self.k % self.clock_every == 0 or not self.started or self.done:
            self.pub_clock.publish(self.clock_msg)

    def _begin(self) -> None:
        self.started = True
        self._wall_start = time.monotonic()
        self._wait_since = self._wall_start
        if self.rt_timer is not None:
            self._rt_next = self._wall_start + self.dt / self.rtf  # when the first tick is due
            self.rt_timer.reset()

    def _applied(self, tau_u: float, tau_r: float) -> tuple[float, float]:
        if not self.saturation:
            return tau_u, tau_r
        lim = self.vessel.limits
        return clamp_wrench(tau_u, tau_r, lim.tau_u_max, lim.tau_r_max)

    def _advance(self) -> None:
        """Apply the held command over [t_k, t_k+1), integrate, publish t_k+1."""
        tau_u, tau_r = self._applied(*self.cmd)
        ns = self.stamp
        conv.fill_wrench(self.applied_msg, ns, self.convention, tau_u, tau_r)
        if self.n_steps is not None and self.k >= self.n_steps:
            self.pub_applied.publish(self.applied_msg)
            self._finish_run()
            return
        self.s = self.plant.step(self.t, self.s, tau_u, tau_r, self.dt, self.step_fn)
        self.k += 1
        self.stats["steps"] = self.k
        self.have_cmd_k = False
        if not is_state_sane(self.s):
            self.pub_applied.publish(self.applied_msg)
            self.diverged_at = self.t
            self.get_logger().error(f"diverged at t = {self.t:.6g} s (state {self.s}); stopped advancing")
            self._finish_run()
            return
        self._publish_state(self.applied_msg)
        self._wait_since = time.monotonic()

    def _finish_run(self) -> None:
        self.done = True
        self._wall_end = time.monotonic()
        if self.rt_timer is not None:
            self.rt_timer.cancel()
        self.get_logger().info(
            f"run complete at t = {self.t:.6g} s: " + ", ".join(f"{k} {v}" for k, v in self.run_stats().items())
        )
        self.publish_diagnostics()

    # ---------------------------------------------------------------- callbacks
    def _on_command(self, msg: WrenchStamped) -> None:
        try:
            w = conv.decode_wrench(msg)
        except ValueError as exc:
            self.stats["rejected_commands"] += 1
            self._warn("rejected", f"rejected command ({self.stats['rejected_commands']} so far): {exc}")
            return
        if self.done:
            return
        ns = self.stamp
        if w.stamp_ns == ns:
            if self.have_cmd_k:
                return  # a duplicate answer (e.g. to a re-published t_0)
            if not self.started and self.pub_odom.get_subscription_count() < self.wait_subscribers:
                self._warn("subscribers", f"waiting for {self.wait_subscribers} subscriber(s) of odom")
                return  # answered again when t_0 is re-published
            self.cmd = (w.tau_u, w.tau_r)
            self.cmd_stamp = w.stamp_ns
            self.have_cmd_k = True
            if not self.started:
                self.get_logger().info("controller answered t_0: starting")
                self._begin()
            if self.pacing == "lockstep":
                self._advance()
        elif w.stamp_ns < ns:
            self.stats["late_commands"] += 1
        else:
            self.stats["unexpected_stamps"] += 1
            if self.pacing == "realtime" and self.started:
                # a controller stamping ahead of the grid: the newest command wins
                self.cmd = (w.tau_u, w.tau_r)
                self.cmd_stamp = w.stamp_ns
                self.have_cmd_k = True
            else:
                self._warn("unexpected", f"command stamped {w.stamp_ns * 1e-9:.6f} s while at t = {self.t:.6f} s: ignored")

    def _on_watch(self) -> None:
        if self.done:
            return
        now = time.monotonic()
        if not self.started:
            if now - self._last_republish >= self.republish_period:
                self._last_republish = now
                self._publish_state()
                self._warn("handshake", "waiting for the first command (re-publishing t_0)")
            return
        if self.pacing == "lockstep" and not self.have_cmd_k and now - self._wait_since > self.command_timeout:
            self.stats["timeouts"] += 1
            self._warn(
                "timeout",
                f"no command for t = {self.t:.4f} s within {self.command_timeout} s: holding the last command "
                f"(tau_u = {self.cmd[0]:.4g} N, tau_r = {self.cmd[1]:.4g} N m); {self.stats['timeouts']} timeouts so far",
            )
            self._advance()

    def _on_rt_tick(self) -> None:
        if self.done or not self.started:
            return
        now = time.monotonic()
        period = self.dt / self.rtf
        if self._rt_next is None:
            self._rt_next = now
        late = now - self._rt_next
        if late < 0.0:
            return  # not due yet
        if late > period:
            self.stats["overruns"] += 1  # this step came more than a period late
            if late > 5.0 * period:
                self._rt_next = now  # far behind (a stall): resume the schedule from now, no burst
        self._rt_next += period
        if not self.have_cmd_k:
            self.stats["deadline_misses"] += 1
            self._warn("deadline", f"no command for t = {self.t:.4f} s by its deadline: holding the last one "
                                   f"({self.stats['deadline_misses']} misses so far)")
            if self.cmd_stamp >= 0 and self.stamp - self.cmd_stamp > conv.seconds_to_ns(self.command_timeout):
                self.stats["timeouts"] += 1
                self._warn("rt_timeout", f"no command for {(self.stamp - self.cmd_stamp) * 1e-9:.3f} s")
        self._advance()

    def _on_set_parameters(self, params: list[Any]) -> SetParametersResult:
        """Runtime changes: command_timeout and startup_republish_period (ranges checked by rclpy)."""
        for p in params:
            if p.name == "command_timeout":
                self.command_timeout = float(p.value)
            elif p.name == "startup_republish_period":
                self.republish_period = float(p.value)
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------- statistics
    def run_stats(self) -> dict[str, Any]:
        out: dict[str, Any] = dict(self.stats)
        out["t"] = f"{self.t:.9f}"
        out["done"] = self.done
        out["started"] = self.started
        if self.diverged_at is not None:
            out["diverged_at"] = self.diverged_at
        if self._wall_start is not None:
            wall = (self._wall_end or time.monotonic()) - self._wall_start
            out["wall_s"] = f"{wall:.6f}"
            if wall > 0:
                out["steps_per_s"] = f"{self.k / wall:.3f}"
                out["real_time_factor"] = f"{self.t / wall:.4f}"
        return out

    def publish_diagnostics(self) -> None:
        level = conv.DIAG_ERROR if self.diverged_at is not None else (
            conv.DIAG_WARN if self.stats["timeouts"] or self.stats["deadline_misses"] else conv.DIAG_OK)
        msg = "diverged" if self.diverged_at is not None else ("done" if self.done else (
            "running" if self.started else "waiting for controller"))
        self.pub_diag.publish(conv.make_diagnostics(
            self.stamp, f"{self.get_fully_qualified_name()}", self.vessel.name, level, msg, self.run_stats()))


def main(args: list[str] | None = None) -> int:
    """Console entry point (``ros2 run iqv_vessel_sim vessel_sim_node``); returns the exit code."""
    return run_node(VesselSimNode, "vessel_sim", args)


if __name__ == "__main__":
    import sys

    sys.exit(main())
