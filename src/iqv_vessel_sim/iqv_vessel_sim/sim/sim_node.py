"""vessel_sim_node: the simulated vessel (eqs. 1-3 with f_E and a current) as a ROS 2 node.

Subscribes ``wrench_cmd`` (geometry_msgs/WrenchStamped, body frame:
force.x = tau_u, torque.z = tau_r); publishes ``odom`` (nav_msgs/Odometry),
``/clock``, ``wrench_applied`` (the wrench integrated over [t_k, t_k+1),
after the optional thrust saturation) and ``/diagnostics`` (run statistics).
With ``plant_thrusters`` the command is allocated over the vessel file's
thrusters and drives the hull through their first-order lag
(``iqv_vessel_sim.sim.plant.ThrusterPlant``, the allocator of
thrust_allocator_node; the delivered forces are plant states), and
``wrench_applied`` carries the allocation's achieved wrench, as the allocator
node publishes it on a real vessel. With a ``sensors`` model (YAML, the scenario's
block, ``iqv_vessel_sim.sim.sensors``) ``odom`` carries the measurement (noise,
drift, latency, dropped samples) and ``odom_true`` the plant's state at every step;
with ``control_period`` = m dt, ``odom`` goes out, and a command is awaited, at
every m-th step only (the command held in between); commands pass the
``actuators`` dead zone after the saturation box.

Sim time: t_k = k dt, stamped k * round(dt * 1e9) ns; the plant integrates one
step (RK3 by default) with the command held. Pacing:

- ``lockstep``: after publishing t_k the node waits for the command stamped
  t_k, then integrates at once (deterministic, as fast as the loop allows).
  No command within ``command_timeout`` (wall s): the step is integrated with
  zero thrust (the failsafe), counted and logged; fresh commands resume.
- ``realtime``: one step every dt / real_time_factor wall seconds at most; a
  command stamped t_k that has arrived by then is applied. Else a deadline
  miss is counted and, with ``real_time_deadline: wait`` (default), the step
  waits for its command (up to ``command_timeout`` wall s, then zero thrust):
  the run equals lockstep at a factor <= the requested one; with ``hold`` the
  step goes on time with the last command, and once the last accepted command
  is older than ``command_timeout`` (sim s) the thrust is zero.
  A step that comes more than one period late slips the schedule (sim time
  stays tied to steps, each integrated over dt: no catch-up burst); the
  achieved factor is measured each diagnostics period and a factor below the
  requested one by more than ``real_time_tolerance`` is a warning.

Commands: the cheap checks (one commander, valid stamp on the grid) run on
the serialised message before it is decoded; NaN/inf values are rejected and
counted. Only one commander may act (``iqv_vessel_sim.commander``: the graph
of ``wrench_cmd``, the publication sequence numbers): commands are accepted
while they come as one sequence, a silent second publisher changes nothing;
once two interleaved sequences are seen, every command is refused, the thrust
is zero and /diagnostics is at ERROR; the node recovers when one publisher is
left. See docs/simulator.md.

Both start with a handshake (``wait_for_controller``): t_0 is re-published
until the first command answers it; those waits are not timeouts. With
``duration`` > 0 the node stops advancing after t_n, n = round(duration/dt),
once the command for t_n has arrived (and keeps spinning until SIGINT).

Parameters: ``SIM_NODE`` (iqv_vessel_sim.sim.sim_parameters, docs/configuration.md), resolved by
``iqv_vessel_sim.sim.sim_setup``; ``plant_scale.<key>`` factors scale the simulated plant only.
"""

from __future__ import annotations

import struct
import time
from collections.abc import Mapping
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg

from iqv_vessel_sim import frames
from iqv_vessel_sim.commander import CommanderPolicy
from iqv_vessel_sim.model import clamp_wrench
from iqv_vessel_sim.ros import conversions as conv
from iqv_vessel_sim.ros.cdr import clock_to_cdr, odometry_to_cdr, wrench_from_cdr, wrench_to_cdr
from iqv_vessel_sim.ros.node_support import (
    CLOCK_QOS,
    DIAGNOSTICS_QOS,
    data_qos,
    declare_block,
    frame_ids,
    load_vessel_parameters,
    lock_time_base,
    observe_commanders,
    parameter_error,
    run_node,
    set_up_or_destroy,
)
from iqv_vessel_sim.ros.viz import VesselViz
from iqv_vessel_sim.sim.plant import deadband, is_state_sane
from iqv_vessel_sim.sim.sensors import SensorStream
from iqv_vessel_sim.sim.sim_parameters import SIM_NODE, plant_scale_factors
from iqv_vessel_sim.sim.sim_setup import sim_setup

WARN_THROTTLE_S = 2.0
NS_PER_S = 1_000_000_000


class VesselSimNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("vessel_sim", **kwargs)
        set_up_or_destroy(self, self._set_up)  # a simulator that refuses to start leaves nothing on the domain

    def _set_up(self) -> None:
        """Parameters, plant, interfaces and timers; the start-up report and the state at t_0."""
        lock_time_base(self)  # it is the /clock source: a run-time change of use_sim_time is refused
        p = declare_block(self, SIM_NODE)  # every parameter, checked by its field (sim_parameters)
        self.convention, world_id, body_id = frame_ids(p)
        self.vessel, self.vessel_path = load_vessel_parameters(self, plant_scale_factors(p))
        try:
            setup = sim_setup(p, self.vessel, self.vessel_path)
        except ValueError as exc:
            raise (exc if str(exc).startswith("parameter '") else parameter_error(exc)) from None
        self.plant, self.thrusters, self.step_fn = setup.plant, setup.thrusters, setup.step_fn
        self.dt, self.dt_ns, self.n_steps, self.m = setup.dt, setup.dt_ns, setup.n_steps, setup.m
        self.saturation, self.deadband = setup.saturation, setup.deadband  # the box; N, N m
        self.sensors = SensorStream(setup.sensors) if setup.sensors is not None else None
        self.pacing: str = p["pacing"]
        self.rtf: float = p["real_time_factor"]
        self.rt_wait = p["real_time_deadline"] == "wait"
        self.command_timeout: float = p["command_timeout"]
        self.graph_period: float = p["graph_check_period"]
        self.rtf_tolerance: float = p["real_time_tolerance"]
        self.wait_for_controller: bool = p["wait_for_controller"]
        self.wait_subscribers: int = p["wait_for_subscribers"]
        self.wait_applied_subscribers: int = p["wait_for_applied_subscribers"]
        self.republish_period: float = p["startup_republish_period"]
        self.clock_every: int = p["clock_every"]
        self.diag_period: float = p["diagnostics_period"]
        self._miss_counted = False
        self._init_state(list(setup.state0), p["commander"])
        self._create_interfaces(p["qos_depth"], world_id, body_id, p)
        self._start_timers()
        self.get_logger().info(
            f"vessel {self.vessel.name} from {self.vessel_path}, dt = {self.dt} s, pacing {self.pacing}"
            + (f" x{self.rtf}" if self.pacing == "realtime" else "")
            + f", frames {self.convention} ({world_id}/{body_id}), "
            + (f"{self.n_steps} steps" if self.n_steps is not None else "no end")
        )
        self._publish_state()
        if self.started:
            self._begin()

    def _init_state(self, state0: list[float], commander: str) -> None:
        """The plant state at t_0, the command held, the run's counters and the one-commander rule."""
        self.k = 0
        self.s = state0
        self.saturated_counts = [0] * (self.thrusters.n if self.thrusters is not None else 0)
        self.cmd = (0.0, 0.0)  # last command (tau_u, tau_r), FRD
        self.cmd_stamp = -1  # stamp (ns) of the last accepted command
        self.have_cmd_k = False  # the command for the current step has arrived
        self.started = not self.wait_for_controller
        self.done = False
        self.diverged_at: float | None = None
        self.stats = {
            "steps": 0,
            "timeouts": 0,
            "deadline_misses": 0,
            "rejected_commands": 0,
            "late_commands": 0,
            "unexpected_stamps": 0,
            "overruns": 0,
            "refused_commands": 0,
            "contests": 0,
            "failsafe_steps": 0,
            "slipped_s": 0.0,
        }
        self.failsafe = False  # zero thrust: no fresh command within command_timeout
        self.policy = CommanderPolicy("wrench_cmd", commander)
        self._recent_rtf: float | None = None  # factor achieved over the last diagnostics period
        self._rtf_mark: tuple[float, int] | None = None  # (wall s, k) at the last diagnostics
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._last_warn: dict[str, float] = {}
        self._wall_start: float | None = None
        self._wall_end: float | None = None

    def _create_interfaces(self, depth: int, world_id: str, body_id: str, viewer: Mapping[str, Any]) -> None:
        """Publishers (odom, wrench_applied, /clock, /diagnostics, odom_true), the wrench_cmd subscription and
        the messages reused every step; ``depth``: qos_depth, ``viewer``: the viewer parameters (VesselViz)."""
        # Publishers without the default QoS-event handlers: each is a waitable that the executor
        # re-adds to its wait set on every wake-up (one per step here); subscribers keep theirs.
        quiet = PublisherEventCallbacks(use_default_callbacks=False)
        self.pub_clock = self.create_publisher(ClockMsg, "/clock", CLOCK_QOS, event_callbacks=quiet)
        self.pub_odom = self.create_publisher(Odometry, "odom", data_qos(depth), event_callbacks=quiet)
        self.pub_applied = self.create_publisher(
            WrenchStamped, "wrench_applied", data_qos(depth), event_callbacks=quiet
        )
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", DIAGNOSTICS_QOS, event_callbacks=quiet)
        # Raw: the cheap checks read the serialised stamp; only a command that passes them is decoded.
        # rclpy passes the message info too: the callback takes (data, info)
        self.sub_cmd = self.create_subscription(
            WrenchStamped,
            "wrench_cmd",
            self._on_command,  # type: ignore[arg-type]
            data_qos(10),
            raw=True,
        )
        self.odom_msg = conv.new_odometry(world_id, body_id)
        self.true_msg = self.odom_msg if self.sensors is None else conv.new_odometry(world_id, body_id)
        self.pub_true = None if self.sensors is None else self.create_publisher(
            Odometry, "odom_true", data_qos(depth), event_callbacks=quiet
        )  # fmt: skip
        self.viz = VesselViz(self, body_id, viewer)  # /tf and the hull outline, for viewers
        self.applied_msg = conv.new_wrench(body_id)
        self.clock_msg = ClockMsg()

    def _start_timers(self) -> None:
        """The handshake/timeout watch, the real-time tick (realtime pacing), diagnostics and the graph."""
        self._wait_since = time.monotonic()
        self._last_republish = self._wait_since
        self.watch_timer = self.create_timer(0.02, self._on_watch, clock=self._steady)
        self.rt_timer = None
        if self.pacing == "realtime":
            # A fine timer checked against the ideal schedule t_wall = start + k dt / rtf: a periodic
            # timer of one step's period drifts late by the executor's latency on every tick.
            period = self.dt / self.rtf
            self.rt_timer = self.create_timer(
                max(min(period / 4.0, 0.002), 0.00025), self._on_rt_tick, clock=self._steady, autostart=self.started
            )
            self._rt_next: float | None = None
        self.diag_timer = self.create_timer(self.diag_period, self.publish_diagnostics, clock=self._steady)
        self.graph_timer = self.create_timer(self.graph_period, self._check_graph, clock=self._steady)
        self.add_on_set_parameters_callback(self._on_set_parameters)

    # ------------------------------------------------------------------ helpers
    @property
    def t(self) -> float:
        return self.k * self.dt  # t_k = k dt, as the offline engine

    @property
    def stamp(self) -> int:
        return self.k * self.dt_ns

    def _warn(self, key: str, text: str, error: bool = False) -> None:
        now = time.monotonic()
        if now - self._last_warn.get(key, -1e9) >= WARN_THROTTLE_S:
            self._last_warn[key] = now
            if error:  # rclpy ties one severity to each logging call site
                self.get_logger().error(text)
            else:
                self.get_logger().warning(text)

    # -------------------------------------------------------------- commander
    def _check_graph(self) -> None:
        was = self.policy.contested
        observe_commanders(self, self.policy, self.sub_cmd.topic_name)
        self._after_policy(was)

    def _after_policy(self, was_contested: bool) -> None:
        if self.policy.contested and not was_contested:
            self.stats["contests"] = self.policy.contests
            self.cmd = (0.0, 0.0)  # refuse: zero thrust, as for a lost commander
            self.have_cmd_k = False
            self.get_logger().error(f"refusing every command on wrench_cmd, zero thrust: {self.policy.reason}")
        elif was_contested and not self.policy.contested:
            self.get_logger().info("one commander again: accepting commands")

    def _engage_failsafe(self, why: str) -> None:
        if not self.failsafe:
            self.failsafe = True
            self.get_logger().warning(f"failsafe: {why}: zero thrust until a fresh command")
        self.cmd = (0.0, 0.0)

    #: t_0 was published while every awaited subscriber was matched (the streams are volatile: a
    #: subscription matched later never gets the samples published before)
    _t0_matched = False

    def _subscribers_matched(self) -> bool:
        """odom (with odom_true) and wrench_applied have the matched subscriptions the start waits for."""
        odom = self.pub_odom.get_subscription_count()
        odom += self.pub_true.get_subscription_count() if self.pub_true is not None else 0
        return odom >= self.wait_subscribers and self.pub_applied.get_subscription_count() >= (
            self.wait_applied_subscribers
        )

    def _publish_state(self, applied: WrenchStamped | None = None) -> None:
        """Odometry of t_k first (it starts the controller's work), then the wrench applied over the
        step just integrated, then /clock."""
        ns = self.stamp
        if not self.started and not self._t0_matched:
            self._t0_matched = self._subscribers_matched()
        conv.set_stamp(self.clock_msg.clock, ns)
        s, sample = self.s, self.k % self.m == 0
        conv.fill_odometry(self.true_msg, ns, self.convention, s[0], s[1], s[2], s[3], s[4], s[5])
        if self.sensors is not None and self.pub_true is not None:
            self.sensors.observe(self.k, s)
            self.pub_true.publish(odometry_to_cdr(self.true_msg))
            if sample:
                conv.fill_odometry(self.odom_msg, ns, self.convention, *self.sensors.measure(self.k))
        if sample:
            self.pub_odom.publish(odometry_to_cdr(self.odom_msg))  # bytes: rclpy's conversion skipped
        self.viz.publish(self.true_msg)
        if applied is not None:
            self.pub_applied.publish(wrench_to_cdr(applied))
        if self.k % self.clock_every == 0 or not self.started or self.done:
            self.pub_clock.publish(clock_to_cdr(ns))  # bytes, as the odometry

    def _begin(self) -> None:
        self.started = True
        self._wall_start = time.monotonic()
        self._wait_since = self._wall_start
        if self.rt_timer is not None:
            self._rt_next = self._wall_start + self.dt / self.rtf  # when the first tick is due
            self.rt_timer.reset()

    def _applied(self, tau_u: float, tau_r: float) -> tuple[float, float]:
        if self.saturation:
            lim = self.vessel.limits
            tau_u, tau_r = clamp_wrench(tau_u, tau_r, lim.tau_u_max, lim.tau_r_max)
        return deadband(tau_u, self.deadband[0]), deadband(tau_r, self.deadband[1])

    def _advance(self) -> None:
        """Integrate the step; in lockstep, on through the steps before the next controller sample."""
        self._advance_one()
        while self.pacing == "lockstep" and self.have_cmd_k and not self.done:
            self._advance_one()

    def _advance_one(self) -> None:
        """Apply the held command over [t_k, t_k+1), integrate, publish t_k+1."""
        if self.failsafe or self.policy.contested:
            self.cmd = (0.0, 0.0)
            self.stats["failsafe_steps"] += 1
        tau_u, tau_r = self._applied(*self.cmd)
        ns = self.stamp
        forces = None
        if self.thrusters is not None:
            alloc = self.thrusters.command(tau_u, tau_r)
            forces = alloc.forces
            tau_u, tau_r = alloc.achieved[0], alloc.achieved[2]
            self.applied_msg.wrench.force.y = float(frames.body_lateral_to_frd(self.convention, alloc.achieved[1]))
            for i, sat in enumerate(alloc.saturated):
                self.saturated_counts[i] += int(sat)
        conv.fill_wrench(self.applied_msg, ns, self.convention, tau_u, tau_r)
        if self.n_steps is not None and self.k >= self.n_steps:
            self.pub_applied.publish(wrench_to_cdr(self.applied_msg))
            self._finish_run()
            return
        if forces is None or self.thrusters is None:
            self.s = self.plant.step(self.t, self.s, tau_u, tau_r, self.dt, self.step_fn)
        else:
            self.s = self.thrusters.step(self.t, self.s, forces, self.dt, self.step_fn)
        self.k += 1
        self.stats["steps"] = self.k
        self.have_cmd_k = self.k % self.m != 0  # between the controller's samples the command is held
        if not is_state_sane(self.s):
            self.pub_applied.publish(wrench_to_cdr(self.applied_msg))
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
        wall = self._wall_end - (self._wall_start or self._wall_end)
        if self.pacing == "realtime" and wall > 0 and self.t / wall < self.rtf * (1.0 - self.rtf_tolerance):
            self.get_logger().warning(
                f"real-time factor not kept: x{self.t / wall:.3g} achieved over the run, x{self.rtf:g} requested"
            )
        self.publish_diagnostics()

    # ---------------------------------------------------------------- callbacks
    def _reject(self, why: str) -> None:
        self.stats["rejected_commands"] += 1
        self._warn("rejected", f"rejected command ({self.stats['rejected_commands']} so far): {why}")

    def _on_command(self, data: bytes, info: dict[str, Any]) -> None:
        """Cheap checks first (commander, stamp), on the serialised message; then decode and apply."""
        if self.done:
            return
        seq = info.get("publication_sequence_number")
        was = self.policy.contested
        ok = self.policy.admit_or_look(
            seq, self.sub_cmd.get_publisher_count, self._check_graph, info.get("received_timestamp")
        )
        self._after_policy(was)
        if not ok:
            self.stats["refused_commands"] += 1
            self._warn(
                "refused",
                f"refused command ({self.stats['refused_commands']} so far): {self.policy.refusal()}",
                error=True,
            )
            return
        # header.stamp right after the 4-byte CDR encapsulation header
        if len(data) < 12:
            self._reject("truncated message")
            return
        sec, nanosec = struct.unpack_from("<iI" if data[1] & 1 else ">iI", data, 4)
        if sec < 0 or nanosec >= NS_PER_S:
            self._reject(f"invalid stamp sec = {sec}, nanosec = {nanosec}")
            return
        stamp_ns = sec * NS_PER_S + nanosec
        ns = self.stamp
        if stamp_ns != ns:
            if stamp_ns < ns:
                self.stats["late_commands"] += 1
            else:
                self.stats["unexpected_stamps"] += 1
                self._warn(
                    "unexpected",
                    f"command stamped {stamp_ns * 1e-9:.6f} s while at t = {self.t:.6f} s: "
                    "ignored (a command answers the odometry stamp)",
                )
            return
        if self.have_cmd_k:
            return  # a duplicate answer (e.g. to a re-published t_0)
        try:
            w = conv.decode_wrench(wrench_from_cdr(data))
        except Exception as exc:
            self._reject(str(exc))
            return
        if not self.started and not self._subscribers_matched():
            self._warn(
                "subscribers",
                f"waiting for {self.wait_subscribers} subscriber(s) of odom and "
                f"{self.wait_applied_subscribers} of wrench_applied",
            )
            return  # answered again when t_0 is re-published
        if not self.started and not self._t0_matched:
            self._publish_state()  # the streams are volatile: t_0 once more, now that every subscriber is matched
        self.cmd = (w.tau_u, w.tau_r)
        self.cmd_stamp = w.stamp_ns
        self.have_cmd_k = True
        if self.failsafe:
            self.failsafe = False
            self.get_logger().info(f"fresh command at t = {self.t:.4f} s: failsafe off, applying commands")
        if not self.started:
            self.get_logger().info("controller answered t_0: starting")
            self._begin()
        if self.pacing == "lockstep":
            self._advance()
        elif self.rt_wait and self._rt_next is not None:
            now = time.monotonic()
            if now >= self._rt_next:  # the step was due and waited for this command
                self._rt_step(now, now - self._rt_next)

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
        if (
            (self.pacing == "lockstep" or self.rt_wait)
            and not self.have_cmd_k
            and now - self._wait_since >= self.republish_period
            and now - self._last_republish >= self.republish_period
        ):
            # /clock is best effort, and a subscriber may match it late (discovery under load): a
            # sim-time node that missed it (the trajectory, whose next window the controller waits
            # for) would stay behind while this step waits for its command
            self._last_republish = now
            self.pub_clock.publish(self.clock_msg)
        if self.pacing == "lockstep" and not self.have_cmd_k and now - self._wait_since > self.command_timeout:
            self.stats["timeouts"] += 1
            self._engage_failsafe(f"no command for t = {self.t:.4f} s within {self.command_timeout} s")
            self._warn(
                "timeout",
                f"no command for t = {self.t:.4f} s within {self.command_timeout} s: zero thrust; "
                f"{self.stats['timeouts']} timeouts so far",
            )
            self._advance()

    def _on_rt_tick(self) -> None:
        if self.done or not self.started:
            return
        now = time.monotonic()
        if self._rt_next is None:
            self._rt_next = now
        late = now - self._rt_next
        if late < 0.0:
            return  # not due yet
        if not self.have_cmd_k:
            if not self._miss_counted:
                self._miss_counted = True
                self.stats["deadline_misses"] += 1
            if self.rt_wait:
                if late <= self.command_timeout:
                    return  # wait for this step's command: sim time stays with the steps, the factor drops
                self.stats["timeouts"] += 1
                self._engage_failsafe(
                    f"no command for t = {self.t:.4f} s within {self.command_timeout} s of its deadline"
                )
            else:
                age_ns = self.stamp - self.cmd_stamp if self.cmd_stamp >= 0 else self.stamp
                if age_ns > conv.seconds_to_ns(self.command_timeout):
                    self.stats["timeouts"] += 1
                    self._engage_failsafe(
                        f"no fresh command for {age_ns * 1e-9:.3f} s (command_timeout {self.command_timeout} s)"
                    )
                else:
                    self._warn(
                        "deadline",
                        f"no command for t = {self.t:.4f} s by its deadline: holding the last "
                        f"one ({self.stats['deadline_misses']} misses so far)",
                    )
        self._rt_step(now, late)

    def _rt_step(self, now: float, late: float) -> None:
        """Integrate the due step and schedule the next one."""
        period = self.dt / self.rtf
        if late > period:
            # More than a period late: slip the schedule instead of catching up with a burst of steps
            # that no controller could answer. Sim time stays k dt (each step integrates dt); the
            # achieved factor drops and is reported.
            self.stats["overruns"] += 1
            self.stats["slipped_s"] += late
            self._rt_next = now
        self._rt_next = (now if self._rt_next is None else self._rt_next) + period  # set by then: a tick ran
        self._miss_counted = False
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
        out["slipped_s"] = f"{self.stats['slipped_s']:.6f}"
        out["failsafe"] = self.failsafe
        if self.thrusters is not None:
            for name, count in zip(self.thrusters.names, self.saturated_counts, strict=True):
                out[f"saturated_{name}"] = count  # steps with the thruster at a limit
        out["contested"] = self.policy.contested
        out["commander"] = self.policy.commander.node if self.policy.commander is not None else ""
        out["publishers"] = len(self.policy.publishers)  # on wrench_cmd at the last look at the graph
        if self._recent_rtf is not None:
            out["recent_real_time_factor"] = f"{self._recent_rtf:.4f}"
        if self.diverged_at is not None:
            out["diverged_at"] = self.diverged_at
        if self._wall_start is not None:
            wall = (self._wall_end or time.monotonic()) - self._wall_start
            out["wall_s"] = f"{wall:.6f}"
            if wall > 0:
                out["steps_per_s"] = f"{self.k / wall:.3f}"
                out["real_time_factor"] = f"{self.t / wall:.4f}"
        return out

    def _measure_rtf(self) -> None:
        """The factor achieved since the last diagnostics (realtime pacing), warned about when not kept."""
        now = time.monotonic()
        if self.pacing != "realtime" or not self.started:
            return
        if self._rtf_mark is not None and not self.done:
            wall = now - self._rtf_mark[0]
            if wall > 0:
                self._recent_rtf = (self.k - self._rtf_mark[1]) * self.dt / wall
                if self._recent_rtf < self.rtf * (1.0 - self.rtf_tolerance):
                    self._warn(
                        "rtf",
                        f"real-time factor not kept: x{self._recent_rtf:.3g} achieved over the last "
                        f"{wall:.2f} s, x{self.rtf:g} requested ({self.stats['deadline_misses']} deadline "
                        f"misses, {self.stats['slipped_s']:.3f} s slipped so far)",
                    )
        self._rtf_mark = (now, self.k)

    def _rtf_kept(self) -> bool:
        return self._recent_rtf is None or self._recent_rtf >= self.rtf * (1.0 - self.rtf_tolerance)

    def publish_diagnostics(self) -> None:
        self._measure_rtf()
        if self.diverged_at is not None:
            level, msg = conv.DIAG_ERROR, "diverged"
        elif self.policy.contested:
            level, msg = conv.DIAG_ERROR, f"refusing commands: {self.policy.reason}"
        elif self.failsafe:
            level, msg = conv.DIAG_WARN, "failsafe: no fresh command, zero thrust"
        elif self.pacing == "realtime" and self.started and not self.done and not self._rtf_kept():
            level, msg = conv.DIAG_WARN, f"real-time factor x{self._recent_rtf:.3g} below the requested x{self.rtf:g}"
        else:
            level = conv.DIAG_WARN if self.stats["timeouts"] or self.stats["deadline_misses"] else conv.DIAG_OK
            msg = "done" if self.done else ("running" if self.started else "waiting for controller")
        self.pub_diag.publish(
            conv.make_diagnostics(
                self.stamp, f"{self.get_fully_qualified_name()}", self.vessel.name, level, msg, self.run_stats()
            )
        )


def main(args: list[str] | None = None) -> int:
    """Console entry point (``ros2 run iqv_vessel_sim vessel_sim_node``); returns the exit code."""
    return run_node(VesselSimNode, "vessel_sim", args)


if __name__ == "__main__":
    import sys

    sys.exit(main())
