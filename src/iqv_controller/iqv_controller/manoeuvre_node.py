"""manoeuvre_node: an open-loop manoeuvre plan on ``wrench_cmd``, for the identification recordings.

In place of controller_node, beside a real vessel's driver and thrust allocator (or the simulator):
it subscribes ``odom`` and publishes ``wrench_cmd`` (geometry_msgs/WrenchStamped, body frame,
force.x = tau_u, torque.z = tau_r) every ``sample_period`` s, the plan's wrench
(``iqv_controller.manoeuvres``: speed steps, zig-zag, turning circle, PRBS, each bounded by the
vessel file's limits box). The plan's clock starts at the first usable odometry message; the
zig-zag reads the newest heading. After the plan, and whenever the odometry is older than
``odom_timeout`` s (the driver stopped, or never started), it commands zero. docs/identification.md
tells the programmes, docs/from-your-boat.md the recording.

Nothing stops the node: odometry with a non-finite value or mixed frames is dropped and counted.
Every ``diagnostics_period`` s (wall clock) it reports on ``/diagnostics``: its counters, the plan's
time so far and length (``plan_s``, ``plan_duration_s``) and ``done``, so a supervisor
(``iqv-experiment --no-sim --manoeuvre``) knows when the plan is over.
"""

from __future__ import annotations

import math
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from iqv_controller.manoeuvres import DEFAULT_PLAN, Programme, plan_from_config
from iqv_controller.node_parameters import MANOEUVRE_NODE
from iqv_vessel_sim.ros import conversions as conv
from iqv_vessel_sim.ros.node_support import (
    DIAGNOSTICS_QOS,
    data_qos,
    declare_block,
    frame_ids,
    load_vessel_parameters,
    odometry_qos,
    parameter_error,
    run_node,
    set_up_or_destroy,
    yaml_block,
)


class ManoeuvreNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("manoeuvre", **kwargs)
        set_up_or_destroy(self, self._set_up)  # a node that refuses to start leaves nothing on the domain

    def _set_up(self) -> None:
        """Parameters and plan, interfaces and timers."""
        p = declare_block(self, MANOEUVRE_NODE)  # every parameter, checked by its field (node_parameters)
        self.vessel, _ = load_vessel_parameters(self)
        self.convention, _, self.body_frame = frame_ids(p)
        plan_text: str = p["plan"]
        self.sample_period: float = p["sample_period"]
        self.odom_timeout: float = p["odom_timeout"]
        reliability: str = p["odom_reliability"]
        diag_period: float = p["diagnostics_period"]
        try:
            plan = plan_from_config(yaml_block("plan", plan_text), "plan") if plan_text.strip() else DEFAULT_PLAN
        except ValueError as exc:
            raise parameter_error(exc) from None
        self.programme = Programme(plan, self.vessel.limits)
        self.msg = conv.new_wrench(self.body_frame)
        self.pub = self.create_publisher(WrenchStamped, "wrench_cmd", data_qos(10))
        self.create_subscription(Odometry, "odom", self._on_odom, odometry_qos(reliability))
        self.timer = self.create_timer(self.sample_period, self._tick)
        self.start_ns: int | None = None
        self.psi = 0.0
        self.last_odom_ns: int | None = None
        self.stats = {"samples": 0, "zero_wrenches": 0, "rejected_odometry": 0}
        self.done = False
        self.plan_s = 0.0  # s of the plan run so far
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", DIAGNOSTICS_QOS)
        self.diag_timer = self.create_timer(
            diag_period, self.publish_diagnostics, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )
        self.get_logger().info(
            f"{len(plan)} manoeuvre(s), {self.programme.duration:g} s, on {self.vessel.name}'s limits "
            f"({self.vessel.limits.tau_u_max:g} N, {self.vessel.limits.tau_r_max:g} N m); waiting for odom"
        )

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _on_odom(self, msg: Odometry) -> None:
        try:
            sample = conv.decode_odometry(msg)
        except ValueError as exc:
            self.stats["rejected_odometry"] += 1
            self.get_logger().warning(f"odometry dropped: {exc}", throttle_duration_sec=5.0)
            return
        self.psi = sample.psi
        self.last_odom_ns = self._now_ns()
        if self.start_ns is None:
            self.start_ns = self.last_odom_ns
            self.get_logger().info("odometry: the plan starts")

    def _tick(self) -> None:
        now = self._now_ns()
        tau_u, tau_r = 0.0, 0.0
        stale = self.last_odom_ns is None or (now - self.last_odom_ns) * 1e-9 > self.odom_timeout
        if self.start_ns is not None:
            t = (now - self.start_ns) * 1e-9
            self.plan_s = min(t, self.programme.duration)
            if t >= self.programme.duration and not self.done:
                self.done = True
                self.get_logger().info(f"plan done after {t:.1f} s: zero wrench from now on")
            if stale:
                self.get_logger().warning("odometry stale: zero wrench", throttle_duration_sec=2.0)
            else:
                tau_u, tau_r = self.programme.wrench(t, self.psi)
        if not (math.isfinite(tau_u) and math.isfinite(tau_r)):  # pragma: no cover - the plan is bounded
            tau_u, tau_r = 0.0, 0.0
        if tau_u == 0.0 and tau_r == 0.0:
            self.stats["zero_wrenches"] += 1
        self.stats["samples"] += 1
        conv.fill_wrench(self.msg, now, self.convention, tau_u, tau_r)
        self.pub.publish(self.msg)

    def run_stats(self) -> dict[str, int]:
        return dict(self.stats)

    def publish_diagnostics(self) -> None:
        state = "plan done" if self.done else ("waiting for odom" if self.start_ns is None else "running the plan")
        values = {
            **self.stats,
            "plan_s": f"{self.plan_s:.2f}",
            "plan_duration_s": f"{self.programme.duration:g}",
            "done": self.done,
        }
        level = conv.DIAG_WARN if self.stats["rejected_odometry"] else conv.DIAG_OK
        ns = max(self._now_ns(), 0)
        self.pub_diag.publish(
            conv.make_diagnostics(ns, self.get_fully_qualified_name(), self.vessel.name, level, state, values)
        )


def main(args: list[str] | None = None) -> int:
    return run_node(ManoeuvreNode, "manoeuvre", args)


if __name__ == "__main__":
    raise SystemExit(main())
