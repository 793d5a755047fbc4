"""controller_node: the IQV tracking controller (Section 4 of the paper) as a ROS 2 lifecycle node.

Subscribes ``odom`` (nav_msgs/Odometry) and ``reference``
(trajectory_msgs/MultiDOFJointTrajectory preview windows); for each new
odometry sample it picks the reference sample stamped like the odometry
(interpolating only when no sample has that stamp), runs one
``IqvController.sampled_step`` and publishes ``wrench_cmd``
(geometry_msgs/WrenchStamped, stamped with the odometry stamp it answers)
and ``controller/internals`` (sensor_msgs/JointState, named scalars in the
paper's NED/FRD numerics: COMMON_INTERNALS then the controller's internal_names).

A managed node (rclpy.lifecycle, the standard lifecycle_msgs services): configure
loads the vessel file, builds the controller from the gains and validates the
limits; activate starts answering odometry (from the vessel's current state: the
states start at the first sample; after a managed activation the first command
is the zero thrust the idle vessel has, see ControllerRuntime.restart); deactivate
publishes a zero wrench, then stops answering; cleanup drops the subscriptions;
an unexpected error while active goes to error processing (a zero wrench, then
unconfigured). A change_state request the current state has no transition for (activate
before configure, configure twice, anything once finalized) is answered success = false
with a warning naming it, and the node stays where it was (iqv_vessel_sim.ros.lifecycle).
``autostart`` (default true) configures and activates at start-up, as the simulator
runs need, with the paper's first step.

Odometry is taken raw (serialised bytes): the stamp is read first and the
runtime's stamp rules (``ControllerRuntime.screen``) run before anything is
decoded; only the fields the numerics use are then read from the bytes
(iqv_vessel_sim.ros.cdr), never the whole message. The subscription is
keep-last ``odom_qos_depth`` (bounded), and one callback takes what else is
queued (up to that depth more), so that a flood of bad odometry costs a few
microseconds per message instead of one executor round each, and the real
samples are not pushed out of the queue.

The node decodes, calls the pure ``ControllerRuntime`` (iqv_controller.runtime:
every guard, the queueing and the reference lookup, with their rules) and
publishes what it returns. Here only: the parameters (validated in the on-set
callback, applied in the post-set callback; a change of use_sim_time is refused),
the QoS, the /clock guard, throttled logging (per warning kind, checked here before
rclpy's logger is called: a suppressed rclpy call costs ~0.3 ms) and /diagnostics.
On sim time /clock never wakes the node: its newest message is taken when an odometry
message arrives and on the timers (node_support.poll_clock), so the clock that screens a
sample is the one a /clock callback would have set by then, without an executor round a step.
With ``anti_windup`` it also subscribes ``wrench_applied`` (the wrench the vessel
achieved) so that the integrators freeze on the real envelope.

Latency (odometry callback entry -> wrench published, time.perf_counter; samples
that had to wait for their reference are counted as ``queued`` instead) is kept
in a fixed log-binned histogram and reported in /diagnostics and in the log at
shutdown (p50, p99, max). docs/controller.md documents parameters and keys.
"""

from __future__ import annotations

import math
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.exceptions import InvalidHandle
from rclpy.impl.rcutils_logger import RcutilsLogger
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription
from rclpy.timer import Timer
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory

from iqv_controller.bounds import gain_bound_warnings
from iqv_controller.factory import (
    ControllerSpec,
    build_controller,
    controller_class,
    controller_spec,
    gains_block,
    gains_from_file,
)
from iqv_controller.node_parameters import CONTROLLER_NODE, GAINS_PREFIX, RUNTIME_LIMIT_FIELDS
from iqv_controller.runtime import (  # noqa: F401 - COMMON_INTERNALS, internal_values re-exported
    COMMON_INTERNALS,
    Answer,
    ControllerRuntime,
    RuntimeConfig,
    internal_values,
    plausibility_defaults,
)
from iqv_vessel_sim.current import OceanCurrent
from iqv_vessel_sim.ros import conversions as conv
from iqv_vessel_sim.ros.cdr import joint_state_to_cdr, stamp_ns_from_cdr, wrench_to_cdr
from iqv_vessel_sim.ros.lifecycle import guard_change_state
from iqv_vessel_sim.ros.node_support import (
    DIAGNOSTICS_QOS,
    check_no_unknown_parameters,
    data_qos,
    declare_block,
    declare_field,
    frame_ids,
    load_vessel_parameters,
    lock_time_base,
    odometry_qos,
    parameter_error,
    poll_clock,
    run_node,
    set_up_or_destroy,
)
from iqv_vessel_sim.validation import check_keys

WARN_THROTTLE_S = 2.0

#: Runtime limits a parameter update may change (validated by RuntimeConfig, applied after the set).
RUNTIME_LIMITS = {f.name: f for f in RUNTIME_LIMIT_FIELDS}


class ControllerNode(LifecycleNode):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("iqv_controller", **kwargs)
        set_up_or_destroy(self, self._set_up)  # a node that refuses to start leaves nothing on the domain

    def _set_up(self) -> None:
        """Parameters, gains and limits, interfaces; with autostart, configure and activate."""
        guard_change_state(self)  # a request the current state has no transition for: refused, not raised
        # Declared and checked here, so that a bad parameter file stops the start-up naming the parameter;
        # configure reads the vessel file again and builds everything from these values.
        p = declare_block(self, CONTROLLER_NODE)  # every parameter but the gains, checked by its field
        self.vessel, self.vessel_path = load_vessel_parameters(self)
        self.autostart: bool = p["autostart"]
        self.W: float = p["W"]
        self.controller_type: str = p["controller_type"]
        file_gains = self._gains_file(p["gains_file"])
        # the gains may change at run time (validated by the factory in on-set); gamma_mode is structural
        self.gains: dict[str, Any] = {
            spec.name: declare_field(
                self,
                spec,
                f"{GAINS_PREFIX}{spec.name}",
                read_only=spec.kind != "number",
                default=file_gains.get(spec.name),
            )
            for spec in gains_block(self.controller_type).fields
        }
        self.anti_windup = p["anti_windup"]
        self.saturation = p["saturation"]
        self.sampled_order = p["sampled_order"]
        self.integral_init = p["integral_init"]
        self.error_rotation = p["error_rotation"]
        self.measured_velocity = p["measured_velocity"]
        self.current = OceanCurrent(*p["current"])
        self.sample_period: float = p["sample_period"]
        self.margin: float = p["plausibility_margin"]
        self.odom_reliability: str = p["odom_reliability"]
        self.odom_depth: int = p["odom_qos_depth"]
        depth: int = p["qos_depth"]
        self.wait_subscribers: int = p["wait_for_subscribers"]
        self.publish_internals: bool = p["publish_internals"]
        diag_period: float = p["diagnostics_period"]
        self.convention, _, self.body_id = frame_ids(p)
        self.use_sim_time = lock_time_base(self)  # a run-time change of use_sim_time is refused
        try:
            self._runtime_config(self._limit_values())
            self.spec = self._spec(self.gains)  # the controller block, validated once
        except ValueError as exc:
            raise parameter_error(exc) from None
        # docs/tuning.md's bounds, with the node's period and the vessel file's thruster lag
        for text in gain_bound_warnings(self.vessel, self.controller_type, self.W, self.gains, self.sample_period):
            self.get_logger().warning(f"gains: {text}")
        self._pending_spec: tuple[dict[str, Any], ControllerSpec] | None = None  # accepted, not yet applied

        self.runtime: ControllerRuntime | None = None
        self.active = False
        self._failure = ""  # why the last configure failed
        self._activations = 0
        self._deactivate_error = False
        self._loggers: dict[str, RcutilsLogger] = {}
        self._last_warn: dict[str, float] = {}  # warning kind -> monotonic s of its last log line
        self._reported_problems: set[str] = set()
        self._lag_reported = False
        self._subs: list[Subscription] = []
        self._odom_sub: Subscription | None = None
        self._watch_timer: Timer | None = None
        self._clock_rejected = 0
        self._before_clock: bytes | None = None  # the newest odometry that arrived before the first /clock

        quiet = PublisherEventCallbacks(use_default_callbacks=False)  # fewer waitables per wake-up
        self.pub_cmd = self.create_publisher(WrenchStamped, "wrench_cmd", data_qos(depth), event_callbacks=quiet)
        self.pub_int = self.create_publisher(JointState, "controller/internals", data_qos(depth), event_callbacks=quiet)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", DIAGNOSTICS_QOS, event_callbacks=quiet)
        self.cmd_msg = conv.new_wrench(self.body_id)
        self.internal_names = COMMON_INTERNALS + tuple(controller_class(self.spec.type).internal_names)
        self.int_msg = conv.new_named_scalars(self.internal_names)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.diag_timer = self.create_timer(diag_period, self.publish_diagnostics, clock=self._steady)
        # /clock (sim time) is taken where the clock is read (each odometry, the timers), never by a
        # wake-up of its own: in lockstep it comes every step, right behind the odometry
        self._take_clock = poll_clock(self, self._on_clock)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._after_set_parameters)
        check_no_unknown_parameters(self)  # refused before anything is configured or activated
        if self.autostart:
            if self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
                raise ValueError(self._failure or "configure failed")
            self.trigger_activate()

    # ---------------------------------------------------------------- lifecycle
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Load the vessel file, build the controller, validate the limits, subscribe."""
        try:
            self.vessel, self.vessel_path = load_vessel_parameters(self)
            config = self._runtime_config(self._limit_values())
            controller = build_controller(self.vessel, self.spec)
        except ValueError as exc:
            self._failure = f"configure failed: {exc}"
            self.get_logger().error(self._failure)
            return TransitionCallbackReturn.FAILURE
        self._failure = ""
        self.runtime = ControllerRuntime(
            controller,
            config,
            self.measured_velocity,
            self.current,
            ready=lambda: self.pub_int.get_subscription_count() >= self.wait_subscribers,
        )
        self.runtime.stats["rejected_clock"] = self._clock_rejected
        ref_qos = QoSProfile(
            depth=2,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
            history=HistoryPolicy.KEEP_LAST,
        )
        self._odom_sub = self.create_subscription(
            Odometry, "odom", self._on_odom, odometry_qos(self.odom_reliability, self.odom_depth), raw=True
        )
        self._subs = [
            self._odom_sub,
            self.create_subscription(MultiDOFJointTrajectory, "reference", self._on_reference, ref_qos),
        ]
        if self.anti_windup:
            self._subs.append(self.create_subscription(WrenchStamped, "wrench_applied", self._on_applied, data_qos(10)))
        watch = min(max(min(config.odom_timeout, config.reference_timeout) / 4.0, 0.01), 0.25)
        self._watch_timer = self.create_timer(watch, self._on_watch, clock=self._steady)
        self.get_logger().info(
            f"configured: {self.controller_type.upper()} controller, nominal model (1 - {self.W}) x "
            f"{self.vessel.name} ({self.vessel_path}), dt = {self.sample_period} s, wrench in {self.convention} "
            f"({self.body_id}), odometry {self.odom_reliability}, max_speed {config.max_speed:.3g} m/s, "
            f"max_yaw_rate {config.max_yaw_rate:.3g} rad/s"
        )
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Start answering, from the vessel's current state (bumpless unless this is the autostart)."""
        assert self.runtime is not None
        # the autostart's activation is the paper's first step (lockstep == offline); a managed one is bumpless
        self.runtime.restart(bumpless=not (self.autostart and self._activations == 0))
        self._activations += 1
        self.active = True
        self.get_logger().info("active: answering odometry")
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Publish a zero wrench, then stop answering (ERROR after an unexpected error: to error processing)."""
        self._stop("deactivated")
        if self._deactivate_error:
            self._deactivate_error = False
            return TransitionCallbackReturn.ERROR
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._release()
        self.get_logger().info("cleaned up: unconfigured")
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._stop("shutting down")
        self._release()
        return TransitionCallbackReturn.SUCCESS

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Error processing: zero thrust, drop everything, back to unconfigured."""
        self.get_logger().error(f"error processing (from {state.label}): zero wrench, unconfigured")
        self._stop("error")
        self._release()
        return TransitionCallbackReturn.SUCCESS

    def _stop(self, why: str) -> None:
        was_active, self.active = self.active, False
        if was_active:
            ns = max(self._now_ns(), (self.runtime.last_stamp or 0) if self.runtime else 0)
            conv.fill_wrench(self.cmd_msg, ns, self.convention, 0.0, 0.0)
            self.pub_cmd.publish(self.cmd_msg)
            if self.runtime is not None:
                self.runtime.stats["zero_wrenches"] += 1
                self.runtime.last_cmd = (0.0, 0.0)
            self.get_logger().info(f"{why}: zero wrench published at t = {ns * 1e-9:.6f} s, not answering")

    def _release(self) -> None:
        for sub in self._subs:
            self.destroy_subscription(sub)
        self._subs = []
        self._odom_sub = None
        if self._watch_timer is not None:
            self.destroy_timer(self._watch_timer)
            self._watch_timer = None
        if self.runtime is not None:
            self._clock_rejected = self.runtime.stats["rejected_clock"]
        self.runtime = None

    def _fail(self, exc: BaseException) -> None:
        """An unexpected error while active: to error processing (the lifecycle's on_error)."""
        self.get_logger().error(f"unexpected error: {exc!r}")
        self._deactivate_error = True
        self.trigger_deactivate()

    # ---------------------------------------------------------------- helpers
    def _limit_values(self) -> dict[str, Any]:
        return {name: self.get_parameter(name).value for name in RUNTIME_LIMITS}

    def _runtime_config(self, limits: dict[str, Any]) -> RuntimeConfig:
        """The runtime limits from parameter values (0 speed/yaw-rate limits: from the vessel file)."""
        speed, yaw_rate = plausibility_defaults(self.vessel, self.margin)
        values = dict(limits)
        values["max_speed"] = values["max_speed"] or speed
        values["max_yaw_rate"] = values["max_yaw_rate"] or yaw_rate
        return RuntimeConfig(
            sample_period=self.sample_period,
            tau_limits=(self.vessel.limits.tau_u_max, self.vessel.limits.tau_r_max),
            use_sim_time=self.use_sim_time,
            **values,
        )

    def _gains_file(self, name: str) -> dict[str, Any]:
        """The gains of the gains_file parameter (a mapping of gain: value; {} when empty)."""
        if not name.strip():
            return {}
        try:
            gains = gains_from_file(name, self.controller_type, None, "gains_file")
            check_keys(gains, optional=gains_block(self.controller_type).names, where=f"gains_file {name}")
        except ValueError as exc:
            raise parameter_error(exc) from None
        return gains

    def _spec(self, gains: dict[str, Any]) -> ControllerSpec:
        """The controller block of the parameters with these gains, validated (ValueError naming the parameter)."""
        cfg: dict[str, Any] = {
            "type": self.controller_type,
            "W": self.W,
            "gains": dict(gains),
            "anti_windup": self.anti_windup,
            "saturation": self.saturation,
        }
        if self.controller_type == "iqv":
            cfg.update(sampled_order=self.sampled_order, integral_init=self.integral_init)
        if self.controller_type == "iqv" or self.error_rotation != "heading":
            cfg["error_rotation"] = self.error_rotation  # refused for cl by the factory
        if self.measured_velocity != "ground":
            cfg["measured_velocity"] = self.measured_velocity
        try:
            return controller_spec(cfg, "controller")
        except ValueError as exc:
            text = str(exc).replace("controller.gains.", "gains.").replace("controller.", "")
            raise parameter_error(ValueError(text)) from None

    def _log_events(self) -> None:
        """The runtime's warnings, at most one per kind every WARN_THROTTLE_S (one child logger per kind).

        Throttled here: rclpy's throttle_duration_sec decides only after building the caller's
        context (~0.3 ms even for a suppressed message), too slow for a warning per flooded input.
        """
        rt = self.runtime
        if rt is None:
            return
        now = time.monotonic()
        for key, text in rt.drain_events():
            if now - self._last_warn.get(key, -math.inf) < WARN_THROTTLE_S:
                continue
            self._last_warn[key] = now
            logger = self._loggers.get(key)
            if logger is None:
                logger = self._loggers[key] = self.get_logger().get_child(key)
            logger.warning(text)
        if rt.stats["clock_lag_samples"] and not self._lag_reported:
            self._lag_reported = True  # once: expected in lockstep, so not a warning
            self.get_logger().info(
                f"odometry stamped up to {rt.max_clock_lag:.3f} s ahead of this node's sim clock: the simulator "
                "runs ahead of the best-effort /clock (lockstep); expected, counted as clock_lag_samples"
            )
        for key in rt.problems.keys() - self._reported_problems:
            if now - self._last_warn.get("problem." + key, -math.inf) >= WARN_THROTTLE_S:  # also when it flaps
                self._last_warn["problem." + key] = now
                self.get_logger().error(f"misconfiguration: {rt.problems[key]}")
        self._reported_problems = set(rt.problems)

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _publish(self, answers: list[Answer]) -> None:
        rt = self.runtime
        assert rt is not None
        for a in answers:
            conv.fill_wrench(self.cmd_msg, a.stamp_ns, self.convention, a.tau_u, a.tau_r)
            self.pub_cmd.publish(wrench_to_cdr(self.cmd_msg))  # bytes: rclpy's message conversion skipped
            if a.internals is not None:
                if a.t_recv >= 0.0:
                    rt.latency.add(time.perf_counter() - a.t_recv)
                if self.publish_internals:
                    conv.fill_named_scalars(self.int_msg, a.stamp_ns, a.internals)
                    self.pub_int.publish(joint_state_to_cdr(self.int_msg))
        if rt.events or rt.problems or self._reported_problems:
            self._log_events()

    # -------------------------------------------------------------- callbacks
    def _reject(self, key: str, what: str, exc: Exception) -> None:
        rt = self.runtime
        if rt is None:
            return
        rt.stats["rejected_inputs"] += 1
        rt.events.append((key, f"rejected {what} ({rt.stats['rejected_inputs']} inputs so far): {exc}"))
        self._log_events()

    def _on_reference(self, msg: MultiDOFJointTrajectory) -> None:
        if self.runtime is None:
            return
        try:
            window = conv.ReferenceWindow(msg)
        except ValueError as exc:
            self._reject("bad_reference", "reference", exc)
            return
        answers = self.runtime.on_reference(window)
        if self.active:
            self._guarded(self._publish, answers)

    def _on_odom(self, data: bytes) -> None:
        """One serialised odometry message, then (bounded) whatever else is queued behind it.

        Taking the queued messages here costs one take each (~3 us); leaving them to the
        executor costs a whole wait-set round each (~150 us), which a flood turns into the limit.
        The node clock is read once for the messages the stamp rules drop (it moves only with
        /clock on sim time, and by microseconds here on wall time), again for each one answered.
        """
        sub = self._odom_sub
        if self._take_clock is not None:
            self._take_clock()
        now_ns, wall_s = self._now_ns(), time.monotonic()
        try:
            self._odom(data, now_ns, wall_s)
            for _ in range(self.odom_depth):
                if sub is None or sub is not self._odom_sub or not self.active:
                    return  # deactivated or released by what the last message caused
                try:
                    with sub.handle:
                        taken = sub.handle.take_message(sub.msg_type, True)
                except InvalidHandle:
                    return
                if taken is None:
                    return
                self._odom(taken[0], now_ns, wall_s)
        finally:
            if self.runtime is not None and self.runtime.events:
                self._log_events()

    def _odom(self, data: bytes, now_ns: int, wall_s: float) -> None:
        rt = self.runtime
        if not self.active or rt is None:
            return  # inactive: the vessel is not commanded
        t_recv = time.perf_counter()
        try:
            stamp = stamp_ns_from_cdr(data)
        except ValueError as exc:
            self._reject("bad_odom", "odometry", exc)
            return
        if not rt.screen(stamp, now_ns, wall_s):  # no clock yet, old, far-future or negative: nothing decoded
            if rt.config.use_sim_time and rt.clock_messages == 0 and stamp >= 0:
                # DDS does not order /clock and odom: the newest is answered once the first /clock arrives
                self._before_clock = data
            return
        try:
            odom = conv.decode_odometry_cdr(data)
        except ValueError as exc:
            self._reject("bad_odom", "odometry", exc)
            return
        now_ns = self._now_ns()
        self._guarded(lambda: self._publish(rt.on_odometry(odom, now_ns, t_recv, time.monotonic())))

    def _guarded(self, fn: Any, *args: Any) -> None:
        try:
            fn(*args)
        except Exception as exc:
            if not self.context.ok():
                raise  # shutting down: run_node's clean stop
            self._fail(exc)

    def _on_applied(self, msg: WrenchStamped) -> None:
        if self.runtime is None:
            return
        try:
            w = conv.decode_wrench(msg)
        except ValueError as exc:
            self._reject("bad_applied", "wrench_applied", exc)
            return
        self.runtime.on_applied(w.stamp_ns, w.tau_u, w.tau_r)

    def _on_clock(self, ok: bool) -> None:
        rt = self.runtime
        if rt is None:
            if not ok:
                self._clock_rejected += 1
                self.get_logger().warning(
                    "rejected a /clock message with a negative time", throttle_duration_sec=WARN_THROTTLE_S
                )
            return
        rt.on_clock(ok)
        if ok and rt.clock_messages == 1 and self._before_clock is not None:
            data, self._before_clock = self._before_clock, None
            now_ns = self._now_ns()
            # only a sample of the clock's own moment (a handshake's t_0), not one long overtaken by it
            if now_ns - stamp_ns_from_cdr(data) <= rt.config.odom_timeout * 1e9:
                self._odom(data, now_ns, time.monotonic())
                self._log_events()
        if not ok:
            rt.events.append(
                ("bad_clock", f"rejected a /clock message with a negative time ({rt.stats['rejected_clock']} so far)")
            )
            self._log_events()

    def _on_watch(self) -> None:
        if self._take_clock is not None:
            self._take_clock()
        if self.runtime is None:
            return
        answers = self.runtime.on_watch(self._now_ns(), time.monotonic())
        if self.active:
            self._guarded(self._publish, answers)
        elif self.runtime.events:
            self.runtime.drain_events()  # inactive: nothing is commanded, nothing to warn about

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        """Validate a parameter update (nothing changes here; _after_set_parameters applies it)."""
        gains = dict(self.gains)
        limits = self._limit_values()
        for p in params:  # use_sim_time: refused by lock_time_base's callback
            if p.name.startswith("gains."):
                key = p.name[len("gains.") :]
                if key not in gains:
                    return SetParametersResult(successful=False, reason=f"{p.name}: not a gain")
                gains[key] = p.value
            elif p.name in RUNTIME_LIMITS:
                if isinstance(p.value, float) and not math.isfinite(p.value):
                    return SetParametersResult(successful=False, reason=f"{p.name}: expected a finite number")
                limits[p.name] = p.value
        try:
            if gains != self.gains:
                self._pending_spec = (gains, self._spec(gains))
            self._runtime_config(limits)
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _after_set_parameters(self, params: list[Parameter]) -> None:
        """Apply an accepted update: new gains rebuild the controller (states carry over), limits the runtime."""
        names = {p.name for p in params}
        gains = dict(self.gains)
        for p in params:
            if p.name.startswith("gains."):
                gains[p.name[len("gains.") :]] = p.value
        if gains != self.gains:
            changed = {k: v for k, v in gains.items() if self.gains[k] != v}
            pending, self._pending_spec = self._pending_spec, None
            # the spec _on_set_parameters validated for exactly these gains (else validated here)
            self.spec = pending[1] if pending is not None and pending[0] == gains else self._spec(gains)
            self.gains = gains
            if self.runtime is not None:
                self.runtime.set_controller(build_controller(self.vessel, self.spec))
            self.get_logger().info(f"gains changed: {changed}")
        if names & RUNTIME_LIMITS.keys():
            config = self._runtime_config(self._limit_values())
            if self.runtime is not None:
                self.runtime.set_config(config)
            self.get_logger().info(
                "runtime limits changed: "
                + ", ".join(f"{n} {getattr(config, n)}" for n in sorted(names & RUNTIME_LIMITS.keys()))
            )

    # ------------------------------------------------------------- statistics
    def lifecycle_state(self) -> str:
        return self._state_machine.current_state[1]

    def run_stats(self) -> dict[str, Any]:
        out: dict[str, Any] = {"lifecycle_state": self.lifecycle_state()}
        if self.runtime is not None:
            out.update(self.runtime.run_stats())
        elif self._clock_rejected:
            out["rejected_clock"] = self._clock_rejected
        return out

    def publish_diagnostics(self) -> None:
        if self._take_clock is not None:
            self._take_clock()
        rt = self.runtime
        state = self.lifecycle_state()
        if rt is None:
            level, message = (conv.DIAG_WARN, f"{state}: {self._failure}") if self._failure else (conv.DIAG_OK, state)
        elif rt.problems:
            level, message = conv.DIAG_ERROR, "misconfigured: " + "; ".join(sorted(rt.problems))
        else:
            s = rt.stats
            doing = ("controlling" if s["samples"] else "waiting") if self.active else state
            bad = any(
                s[k]
                for k in (
                    "rejected_inputs",
                    "zero_wrenches",
                    "implausible_odometry",
                    "outlier_odometry",
                    "discontinuous_references",
                    "rejected_clock",
                    "absurd_outputs",
                    "late_odometry",
                    "future_odometry",
                    "no_clock_odometry",
                )
            )
            level, message = (conv.DIAG_WARN if bad else conv.DIAG_OK), doing
        self.pub_diag.publish(
            conv.make_diagnostics(
                self._now_ns(), self.get_fully_qualified_name(), self.vessel.name, level, message, self.run_stats()
            )
        )


def main(args: list[str] | None = None) -> int:
    """Console entry point (``ros2 run iqv_controller controller_node``); returns the exit code."""
    return run_node(ControllerNode, "iqv_controller", args)


if __name__ == "__main__":
    import sys

    sys.exit(main())
