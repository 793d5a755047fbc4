"""controller_node: the IQV tracking controller (Section 4 of the paper) as a ROS 2 node.

Subscribes ``odom`` (nav_msgs/Odometry) and ``reference``
(trajectory_msgs/MultiDOFJointTrajectory preview windows); for each new
odometry sample it picks the reference sample stamped like the odometry
(interpolating only when no sample has that stamp), runs one
``IqvController.sampled_step`` and publishes ``wrench_cmd``
(geometry_msgs/WrenchStamped, stamped with the odometry stamp it answers)
and ``controller/internals`` (sensor_msgs/JointState, named scalars in the
paper's NED/FRD numerics: COMMON_INTERNALS then the controller's internal_names).

Guards:
- odometry older than ``odom_timeout`` (node clock, i.e. sim time under
  use_sim_time) or a reference window that ended more than
  ``reference_timeout`` before the odometry stamp: zero wrench, throttled warning;
- odometry that arrives before its reference is queued (newest only) and
  answered when the reference arrives;
- NaN/inf in odometry or reference: rejected and counted, never propagated;
- a re-sent odometry stamp (the simulator's start-up handshake) is answered
  with the same command, without stepping the controller states again;
- runtime gain changes are validated with the pure validators and refused
  with the reason when invalid.

Latency (odometry callback entry -> wrench published, time.perf_counter; samples
that had to wait for their reference are counted as ``queued`` instead) is
kept and reported in /diagnostics and in the log at shutdown (p50, p99, max).
"""
from __future__ import annotations

import math
import time
from dataclasses import asdict
from typing import Any

from rcl_interfaces.msg import SetParametersResult
import rclpy.logging
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory

from iqv_trajectory.reference import Reference, derive_reference
from iqv_trajectory.trajectories import PathSample
from iqv_vessel_sim.ros import conversions as conv
from iqv_vessel_sim.current import OceanCurrent
from iqv_vessel_sim.validation import require_vector
from iqv_vessel_sim.ros.node_support import (
    DIAGNOSTICS_QOS, data_qos, declare, declare_frame_parameters, declare_vessel_parameters, parameter_error, run_node,
)

from iqv_controller.factory import CONTROLLER_TYPES, W_DEFAULT, W_RANGE, controller_from_config, sensed_velocity
from iqv_controller.iqv import GAMMA_MODES, INTEGRAL_INITS, POSITIVE_GAINS, SAMPLED_ORDERS, IqvGains

WARN_THROTTLE_S = 2.0

#: controller/internals names every controller publishes; the controller's own
#: ``internal_names`` (IQV: zeta_1 ... tau_r_unsat; CL: zeta1 ... tau_r_unsat) follow.
COMMON_INTERNALS = ("x_E", "y_E", "psi_e", "x_e", "y_e", "tau_u", "tau_r", "x_d", "y_d", "psi_d", "u_d", "r_d")

GAIN_DOC = {
    "k_x": ("Surge position gain of the virtual velocity (24).", "1/s"),
    "k_psi": ("Heading gain of the virtual velocity (25).", "rad/s"),
    "lambda_1": ("Integral weight of the surge sliding surface S1 (40).", "1/s"),
    "lambda_2": ("Integral weight of the yaw sliding surface S2 (49).", "1/s"),
    "Gamma_1": ("Robust gain of the surge law (42), constant mode.", "N"),
    "Gamma_2": ("Robust gain of the yaw law (51), constant mode.", "N m"),
    "beta_1": ("Adaptation gain: f_u_hat' = S1/beta_1 (S1 in m/s, f_u_hat' in N/s).", "m/N"),
    "beta_2": ("Adaptation gain: f_zeta3_hat' = S2/beta_2 (S2 in rad/s, f_zeta3_hat' in N m/s).", "rad/(N m)"),
    "gamma": ("Slope of tanh(gamma S), the smooth sgn(S).", "s/m"),
    "delta_1": ("Margin of the bounds mode (46).", "N"),
    "delta_2": ("Margin of the bounds mode (55).", "N m"),
    "k_vx": ("CL velocity gain, x axis (76).", "1/s"),
    "k_vy": ("CL velocity gain, y axis (77).", "1/s"),
    "k_px": ("CL position gain, x axis (76).", "1/s^2"),
    "k_py": ("CL position gain, y axis (77).", "1/s^2"),
    "k_Ix": ("CL integral gain, x axis (76); k_vx k_px > k_Ix.", "1/s^3"),
    "k_Iy": ("CL integral gain, y axis (77); k_vy k_py > k_Iy.", "1/s^3"),
    "hand_offset": ("CL hand-point offset s ahead of the body origin.", "m"),
}


def gain_defaults(controller_type: str) -> dict[str, Any]:
    """The gain names and defaults of a controller type (its gains dataclass)."""
    if controller_type == "cl":
        from iqv_controller.cl import ClGains

        return asdict(ClGains())
    return asdict(IqvGains())


def internal_values(out: Any, ref: Reference) -> tuple[float, ...]:
    """The controller/internals values of one sample: COMMON_INTERNALS, then out.internals()."""
    e = out.errors
    return (
        e.x_E, e.y_E, e.psi_e, e.x_e, e.y_e, out.tau_u, out.tau_r, ref.x_d, ref.y_d, ref.psi_d, ref.u_d, ref.r_d,
    ) + tuple(out.internals())


def reference_from_point(p: conv.ReferencePoint, t: float) -> Reference:
    """Rebuild the Reference of a received sample with the same formulas as the generator.

    psi_d, u_d, u_d', r_d come from derive_reference on the transported
    position derivatives (so in NED they equal the generator's bit for bit);
    the transported heading is the held one where the speed is zero; r_d'
    (which needs the third derivative) is taken as transported.
    """
    path = PathSample(p.x, p.y, p.x1, p.y1, p.x2, p.y2, math.nan, math.nan)
    ref = derive_reference(t, path, held_heading=p.psi)
    return ref._replace(r_d_dot=p.r_d_dot if ref.u_d > 0.0 else 0.0)


def interpolate_points(a: conv.ReferencePoint, b: conv.ReferencePoint, f: float, ns: int) -> conv.ReferencePoint:
    """Linear interpolation of two samples (psi: the earlier one's, it is only used at zero speed)."""
    if f == 0.0:
        return a
    g = 1.0 - f
    return conv.ReferencePoint(
        ns, g * a.x + f * b.x, g * a.y + f * b.y, g * a.x1 + f * b.x1, g * a.y1 + f * b.y1,
        g * a.x2 + f * b.x2, g * a.y2 + f * b.y2, a.psi, g * a.r_d + f * b.r_d, g * a.r_d_dot + f * b.r_d_dot,
    )


class ControllerNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("iqv_controller", **kwargs)
        self.vessel, self.vessel_path = declare_vessel_parameters(self)
        self.W = declare(self, "W", W_DEFAULT, "Model uncertainty: the nominal model is (1 - W) x the vessel file.",
                         "1", read_only=True, minimum=W_RANGE[0], maximum=W_RANGE[1])
        self.controller_type = declare(self, "controller_type", "iqv",
                                       "Control law: 'iqv' (the paper's, Section 4) or 'cl' (the comparison "
                                       "controller, spec/cl_controller.md).", read_only=True,
                                       choices=CONTROLLER_TYPES)
        self.gains: dict[str, Any] = {}
        for name, default in gain_defaults(self.controller_type).items():
            if name == "gamma_mode":
                self.gains[name] = declare(self, "gains.gamma_mode", default,
                                           "Robust gains: 'constant' (Gamma_1, Gamma_2, eqs. 69/70) or 'bounds' "
                                           "(eqs. 46/55).", read_only=True, choices=GAMMA_MODES)
                continue
            text, unit = GAIN_DOC.get(name, (f"Gain {name}.", "SI"))
            positive = self.controller_type == "cl" or name in POSITIVE_GAINS
            self.gains[name] = declare(
                self, f"gains.{name}", float(default), text + (" Must be > 0." if positive else " Must be >= 0."),
                unit, minimum=1e-12 if positive else 0.0, maximum=1e9,
            )
        self.anti_windup = declare(self, "anti_windup", False,
                                   "Controller-side saturation at the vessel's thrust limits with anti-windup "
                                   "(conditional integration). Off in the paper.", read_only=True)
        self.sampled_order = declare(self, "sampled_order", "update_then_act",
                                     "IQV: order of the digital controller's state update "
                                     "(spec/interpretation.md).", read_only=True, choices=SAMPLED_ORDERS)
        self.integral_init = declare(self, "integral_init", "zero_surface",
                                     "IQV: initial integral states, zero_surface (S(0) = 0, the default) or zero.",
                                     read_only=True, choices=INTEGRAL_INITS)
        self.measured_velocity = declare(self, "measured_velocity", "ground",
                                         "Velocity the law uses: 'ground' (the odometry's, over ground) or "
                                         "'water' (through the water, nu - R^T V with the 'current' parameter, as "
                                         "a DVL tracking the water would measure).", read_only=True,
                                         choices=("ground", "water"))
        current = declare(self, "current", [0.0, 0.0],
                          "Ocean current [V_x, V_y] (NED) the controller assumes with measured_velocity = water.",
                          "m/s", read_only=True)
        try:
            vc = require_vector(list(current), "current", 2)
        except ValueError as exc:
            raise parameter_error(exc) from None
        self.current = OceanCurrent(vc[0], vc[1])
        self.sample_period = declare(self, "sample_period", 0.03,
                                     "Controller sample period dt (the Euler step of its states); equal to the "
                                     "simulator's dt and the trajectory's sample_period.", "s",
                                     read_only=True, minimum=1e-6, maximum=10.0)
        self.odom_timeout = declare(self, "odom_timeout", 0.5,
                                    "Odometry older than this (node clock: sim time with use_sim_time) gives a "
                                    "zero wrench.", "s", minimum=1e-3, maximum=3600.0)
        self.reference_timeout = declare(self, "reference_timeout", 0.5,
                                         "An odometry stamp this far past the end of the newest reference window "
                                         "(or waiting this long for a first reference) gives a zero wrench.", "s",
                                         minimum=1e-3, maximum=3600.0)
        depth = declare(self, "qos_depth", 100, "Keep-last depth of wrench_cmd and controller/internals.",
                        "messages", read_only=True, minimum=1, maximum=100000)
        self.wait_subscribers = declare(self, "wait_for_subscribers", 0,
                                        "Answer the first odometry only once controller/internals has this many "
                                        "matched subscriptions (recorders), so that no sample is lost.",
                                        "subscriptions", read_only=True, minimum=0, maximum=100)
        self.publish_internals = declare(self, "publish_internals", True,
                                         "Publish controller/internals every sample.", read_only=True)
        diag_period = declare(self, "diagnostics_period", 1.0, "Wall period of /diagnostics.", "s",
                              read_only=True, minimum=0.01, maximum=3600.0)
        self.convention, _, body_id = declare_frame_parameters(self)

        self.controller = self._build(self.gains)
        self.dt_ns = conv.seconds_to_ns(self.sample_period)

        # --- state ---
        self.states: tuple[float, ...] | None = None
        self.last_stamp: int | None = None  # last odometry stamp answered
        self.last_cmd = (0.0, 0.0)
        self.windows: list[conv.ReferenceWindow] = []  # newest last, at most two
        self.pending: tuple[conv.OdometrySample, float] | None = None
        self.latencies: list[float] = []
        self.stats = {
            "samples": 0, "rejected_inputs": 0, "queued": 0, "stale_odometry": 0, "stale_reference": 0,
            "zero_wrenches": 0, "repeated_stamps": 0, "resets": 0, "interpolated": 0, "nonfinite_outputs": 0,
        }
        self._last_warn: dict[str, float] = {}

        quiet = PublisherEventCallbacks(use_default_callbacks=False)  # fewer waitables per wake-up
        self.pub_cmd = self.create_publisher(WrenchStamped, "wrench_cmd", data_qos(depth), event_callbacks=quiet)
        self.pub_int = self.create_publisher(JointState, "controller/internals", data_qos(depth, transient_local=True),
                                             event_callbacks=quiet)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", DIAGNOSTICS_QOS, event_callbacks=quiet)
        ref_qos = QoSProfile(depth=2, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)
        self.sub_odom = self.create_subscription(Odometry, "odom", self._on_odom, data_qos(10))
        self.sub_ref = self.create_subscription(MultiDOFJointTrajectory, "reference", self._on_reference, ref_qos)
        self.cmd_msg = conv.new_wrench(body_id)
        self.internal_names = COMMON_INTERNALS + tuple(self.controller.internal_names)
        self.int_msg = conv.new_named_scalars(self.internal_names)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        watch = min(max(min(self.odom_timeout, self.reference_timeout) / 4.0, 0.01), 0.25)
        self.watch_timer = self.create_timer(watch, self._on_watch, clock=self._steady)
        self.diag_timer = self.create_timer(diag_period, self.publish_diagnostics, clock=self._steady)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.get_logger().info(
            f"{self.controller_type.upper()} controller, nominal model (1 - {self.W}) x {self.vessel.name} ({self.vessel_path}), "
            f"dt = {self.sample_period} s, wrench in {self.convention} ({body_id})"
        )

    # ---------------------------------------------------------------- helpers
    def _build(self, gains: dict[str, Any]):
        cfg: dict[str, Any] = {
            "type": self.controller_type, "W": self.W, "gains": dict(gains), "anti_windup": self.anti_windup,
        }
        if self.controller_type == "iqv":
            cfg.update(sampled_order=self.sampled_order, integral_init=self.integral_init)
        if self.measured_velocity != "ground":
            cfg["measured_velocity"] = self.measured_velocity
        try:
            return controller_from_config(self.vessel, cfg, "controller")
        except ValueError as exc:
            text = str(exc).replace("controller.gains.", "gains.").replace("controller.", "")
            raise parameter_error(ValueError(text)) from None

    def _warn(self, key: str, text: str) -> None:
        now = time.monotonic()
        if now - self._last_warn.get(key, -1e9) >= WARN_THROTTLE_S:
            self._last_warn[key] = now
            self.get_logger().warning(text)

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _publish_wrench(self, ns: int, tau_u: float, tau_r: float) -> None:
        conv.fill_wrench(self.cmd_msg, ns, self.convention, tau_u, tau_r)
        self.pub_cmd.publish(self.cmd_msg)

    def _zero(self, ns: int, key: str, text: str) -> None:
        self.stats["zero_wrenches"] += 1
        self.last_cmd = (0.0, 0.0)
        self._publish_wrench(ns, 0.0, 0.0)
        self._warn(key, text + " -> zero wrench")

    # -------------------------------------------------------------- callbacks
    def _on_reference(self, msg: MultiDOFJointTrajectory) -> None:
        try:
            window = conv.ReferenceWindow(msg)
        except ValueError as exc:
            self.stats["rejected_inputs"] += 1
            self._warn("bad_reference", f"rejected reference ({self.stats['rejected_inputs']} inputs so far): {exc}")
            return
        if self.windows and window.first_ns < self.windows[-1].first_ns:
            self.windows = []  # time went backwards (a restarted trajectory)
        self.windows = (self.windows + [window])[-2:]
        if self.pending is not None:
            odom, t_recv = self.pending
            self.pending = None
            self._process(odom, t_recv)

    def _on_odom(self, msg: Odometry) -> None:
        t_recv = time.perf_counter()
        try:
            odom = conv.decode_odometry(msg)
        except ValueError as exc:
            self.stats["rejected_inputs"] += 1
            self._warn("bad_odom", f"rejected odometry ({self.stats['rejected_inputs']} inputs so far): {exc}")
            return
        if self.last_stamp is not None:
            if odom.stamp_ns == self.last_stamp:
                self.stats["repeated_stamps"] += 1
                self._publish_wrench(odom.stamp_ns, *self.last_cmd)
                return
            if odom.stamp_ns < self.last_stamp:
                self.stats["resets"] += 1
                self.get_logger().warning(
                    f"odometry time went back ({self.last_stamp * 1e-9:.6f} -> {odom.stamp_ns * 1e-9:.6f} s): "
                    "controller states reset")
                self.states = None
                self.last_stamp = None
        age = (self._now_ns() - odom.stamp_ns) * 1e-9
        if age > self.odom_timeout:
            self.stats["stale_odometry"] += 1
            self._zero(odom.stamp_ns, "stale_odom",
                       f"odometry stamped {odom.stamp_ns * 1e-9:.6f} s is {age:.3f} s old (> odom_timeout "
                       f"{self.odom_timeout} s; use_sim_time set as the odometry source needs?)")
            return
        self._process(odom, t_recv)

    def _lookup(self, ns: int) -> conv.ReferencePoint | None:
        for w in reversed(self.windows):
            p = w.exact(ns)
            if p is not None:
                return p
        for w in reversed(self.windows):
            br = w.bracket(ns)
            if br is not None:
                self.stats["interpolated"] += 1
                return interpolate_points(br[0], br[1], br[2], ns)
        return None

    def _process(self, odom: conv.OdometrySample, t_recv: float) -> None:
        ns = odom.stamp_ns
        try:
            point = self._lookup(ns)
        except ValueError as exc:
            self.stats["rejected_inputs"] += 1
            self._warn("bad_reference", f"rejected reference sample: {exc}")
            return
        if point is None:
            if self.windows and ns > self.windows[-1].last_ns + conv.seconds_to_ns(self.reference_timeout):
                self.stats["stale_reference"] += 1
                self._zero(ns, "stale_reference",
                           f"no reference for t = {ns * 1e-9:.6f} s: the newest window ended at "
                           f"{self.windows[-1].last_ns * 1e-9:.6f} s (> reference_timeout {self.reference_timeout} s)")
                self.last_stamp = ns
                return
            self.stats["queued"] += 1
            self.pending = (odom, -1.0)  # answered late: not a latency sample
            return
        if self.states is None and self.pub_int.get_subscription_count() < self.wait_subscribers:
            self._warn("subscribers", f"waiting for {self.wait_subscribers} subscriber(s) of controller/internals")
            return  # the simulator re-publishes t_0 until answered
        k, rem = divmod(ns, self.dt_ns)
        t = k * self.sample_period if rem == 0 else ns * 1e-9
        dt = self.sample_period
        if self.last_stamp is not None and self.states is not None:
            gap = ns - self.last_stamp
            if abs(gap - self.dt_ns) > 1 and 0 < gap <= 5 * self.dt_ns:
                dt = gap * 1e-9  # irregular odometry (a real driver): integrate over the real interval
        ref = reference_from_point(point, t)
        u, v = sensed_velocity(self.measured_velocity, self.current, odom.psi, odom.u, odom.v)
        out = self.controller.sampled_step(odom.x, odom.y, odom.psi, u, v, odom.r, ref, self.states, dt)
        if not (math.isfinite(out.tau_u) and math.isfinite(out.tau_r) and all(map(math.isfinite, out.states))):
            self.stats["nonfinite_outputs"] += 1
            self.states = None
            self._zero(ns, "nonfinite", f"non-finite controller output at t = {ns * 1e-9:.6f} s: states reset")
            self.last_stamp = ns
            return
        self.states = out.states
        self.last_stamp = ns
        self.last_cmd = (out.tau_u, out.tau_r)
        self._publish_wrench(ns, out.tau_u, out.tau_r)
        if t_recv >= 0.0:
            self.latencies.append(time.perf_counter() - t_recv)
        self.stats["samples"] += 1
        if self.publish_internals:
            conv.fill_named_scalars(self.int_msg, ns, internal_values(out, ref))
            self.pub_int.publish(self.int_msg)

    def _on_watch(self) -> None:
        now = self._now_ns()
        if self.pending is not None:
            odom, _ = self.pending
            waited = (now - odom.stamp_ns) * 1e-9
            if waited > self.reference_timeout:
                self.pending = None
                self.stats["stale_reference"] += 1
                self._zero(odom.stamp_ns, "no_reference",
                           f"no reference covering t = {odom.stamp_ns * 1e-9:.6f} s after {waited:.3f} s")
                self.last_stamp = odom.stamp_ns
            else:
                self._warn("waiting", f"waiting for a reference covering t = {odom.stamp_ns * 1e-9:.6f} s")
            return
        if self.last_stamp is not None and self.last_cmd != (0.0, 0.0):
            age = (now - self.last_stamp) * 1e-9
            if age > self.odom_timeout:
                self.stats["stale_odometry"] += 1
                self._zero(now, "stale_odom_watch",
                           f"no odometry since t = {self.last_stamp * 1e-9:.6f} s ({age:.3f} s, > odom_timeout "
                           f"{self.odom_timeout} s)")

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        gains = dict(self.gains)
        timeouts: dict[str, float] = {}
        for p in params:
            if p.name.startswith("gains."):
                key = p.name[len("gains."):]
                if key not in gains:
                    return SetParametersResult(successful=False, reason=f"{p.name}: not a gain")
                gains[key] = p.value
            elif p.name in ("odom_timeout", "reference_timeout"):
                if not (isinstance(p.value, float) and math.isfinite(p.value) and p.value > 0.0):
                    return SetParametersResult(successful=False, reason=f"{p.name}: expected a number > 0 s")
                timeouts[p.name] = p.value
        if gains != self.gains:
            try:
                controller = self._build(gains)
            except ValueError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
            self.controller = controller
            changed = {k: v for k, v in gains.items() if self.gains[k] != v}
            self.gains = gains
            self.get_logger().info(f"gains changed: {changed}")
        for name, value in timeouts.items():
            setattr(self, name, value)
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------- statistics
    def latency_stats(self) -> dict[str, Any]:
        if not self.latencies:
            return {"latency_count": 0}
        import numpy as np

        lat = np.asarray(self.latencies) * 1e6
        p50, p99 = np.percentile(lat, [50.0, 99.0])
        return {
            "latency_count": len(lat), "latency_p50_us": f"{p50:.1f}", "latency_p99_us": f"{p99:.1f}",
            "latency_max_us": f"{lat.max():.1f}",
        }

    def run_stats(self) -> dict[str, Any]:
        out: dict[str, Any] = dict(self.stats)
        out.update(self.latency_stats())
        if self.last_stamp is not None:
            out["last_stamp_s"] = f"{self.last_stamp * 1e-9:.9f}"
        return out

    def publish_diagnostics(self) -> None:
        s = self.stats
        level = conv.DIAG_WARN if (s["rejected_inputs"] or s["zero_wrenches"]) else conv.DIAG_OK
        self.pub_diag.publish(conv.make_diagnostics(
            self._now_ns(), self.get_fully_qualified_name(), self.vessel.name, level,
            "controlling" if s["samples"] else "waiting", self.run_stats()))


def main(args: list[str] | None = None) -> int:
    """Console entry point (``ros2 run iqv_controller controller_node``); returns the exit code."""
    return run_node(ControllerNode, "iqv_controller", args)


if __name__ == "__main__":
    import sys

    sys.exit(main())
