"""thrust_allocator_node: body wrench commands -> per-thruster force commands.

Subscribes ``wrench_cmd`` (geometry_msgs/WrenchStamped in the body frame,
docs/interfaces.md: force.x = tau_u, torque.z = tau_r, force.y = sway where the
layout can give it); allocates it over the vessel file's thruster layout
(``iqv_vessel_sim.thrusters``); publishes each thruster's force (N,
std_msgs/Float64, positive along the thruster's direction) on
``thrusters/<name>/cmd`` and the wrench those forces give on
``wrench_applied`` (stamped like the command it answers).

Guards:
- one commander (``iqv_vessel_sim.commander``, the simulator's rule): the
  graph of ``wrench_cmd`` (read every ``graph_check_period``) and the
  publication sequence numbers. Commands are accepted while they come as one
  sequence (a silent second publisher changes nothing); once two interleaved
  sequences are seen every command is refused (``refused_commands``), the
  thrusters are commanded to 0 N at once and /diagnostics is at ERROR until the
  graph shows one publisher again;
- a command with a non-finite component, a negative stamp or an unknown frame
  is rejected; a stamp more than ``max_future_stamp`` after the node clock, or
  older than the last accepted one (out of order), is dropped
  (``iqv_controller.command_stamps``: ``stamp_reset_commands`` consecutive
  out-of-order commands going forward are a new time base, so no stamp can
  lock the commander out). Each is counted and warned about (throttled); the
  thrusters keep the last good command until the watchdog;
- every finite wrench gives finite forces within the limits (the allocator
  scales a demand far out of reach down first); a non-finite force is never
  published (``nonfinite_outputs``);
- watchdog: no accepted command for ``command_timeout`` (steady wall clock, so
  a clock offset or a paused /clock cannot keep stale thrust on) -> every
  thruster commanded to 0 N, logged once; a fresh command resumes, logged.
"""

from __future__ import annotations

import math
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from std_msgs.msg import Float64

from iqv_controller.command_stamps import CommandStamps
from iqv_controller.node_parameters import ALLOCATOR_NODE
from iqv_vessel_sim import frames
from iqv_vessel_sim.commander import CommanderPolicy
from iqv_vessel_sim.ros import conversions as conv
from iqv_vessel_sim.ros.node_support import (
    DIAGNOSTICS_QOS,
    data_qos,
    declare_block,
    frame_ids,
    load_vessel_parameters,
    observe_commanders,
    run_node,
    set_up_or_destroy,
)
from iqv_vessel_sim.thrusters import ThrustAllocator

WARN_THROTTLE_S = 2.0


def thruster_topic(pattern: str, name: str) -> str:
    """The command topic of thruster ``name`` from the ``thruster_topic`` pattern."""
    return pattern.replace("{name}", name)


class ThrustAllocatorNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("thrust_allocator", **kwargs)
        set_up_or_destroy(self, self._set_up)  # a node that refuses to start leaves nothing on the domain

    def _set_up(self) -> None:
        """Parameters, vessel file and allocator, interfaces and timers."""
        p = declare_block(self, ALLOCATOR_NODE)  # every parameter, checked by its field (node_parameters)
        self.vessel, self.vessel_path = load_vessel_parameters(self)
        if not self.vessel.thrusters:
            raise ValueError(
                f"parameter 'vessel_file': {self.vessel_path} has no 'thrusters' layout "
                "(docs/real-vessel.md, Thruster layout)"
            )
        yaw_weight, sway_weight = p["yaw_weight"], p["sway_weight"]
        self.command_timeout: float = p["command_timeout"]
        pattern: str = p["thruster_topic"]
        depth: int = p["qos_depth"]
        commander, graph_period = p["commander"], p["graph_check_period"]
        max_future, reset_after = p["max_future_stamp"], p["stamp_reset_commands"]
        diag_period: float = p["diagnostics_period"]
        self.convention, _, body_id = frame_ids(p)
        if "{name}" not in pattern:
            raise ValueError("parameter 'thruster_topic': must contain {name}, e.g. thrusters/{name}/cmd")
        self.allocator = ThrustAllocator(self.vessel.thrusters, yaw_weight=yaw_weight, sway_weight=sway_weight)

        self.pub_thrust = [
            self.create_publisher(Float64, thruster_topic(pattern, t.name), data_qos(depth))
            for t in self.vessel.thrusters
        ]
        self.pub_applied = self.create_publisher(WrenchStamped, "wrench_applied", data_qos(depth))
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", DIAGNOSTICS_QOS)
        on_command: Any = self._on_command  # takes (msg, info): rclpy passes the message info too
        self.sub_cmd = self.create_subscription(WrenchStamped, "wrench_cmd", on_command, data_qos(depth))
        self.applied_msg = conv.new_wrench(body_id)
        self.thrust_msg = Float64()

        self.policy = CommanderPolicy("wrench_cmd", commander)
        self.stamps = CommandStamps(max_future, reset_after)
        self.last_accept = -math.inf  # time.monotonic() of the last accepted command
        self.zeroed = True  # thrusters at 0 N by the watchdog (or not yet commanded)
        n = len(self.vessel.thrusters)
        counters = ("commands", "rejected_commands", "refused_commands", "contests", "watchdog_stops", "infeasible")
        self.stats: dict[str, Any] = dict.fromkeys((*counters, "nonfinite_outputs"), 0)
        self.saturated_counts = [0] * n
        self._last_warn: dict[str, float] = {}
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.watch_timer = self.create_timer(
            min(max(self.command_timeout / 4.0, 0.005), 0.1), self._on_watch, clock=steady
        )
        self.diag_timer = self.create_timer(diag_period, self.publish_diagnostics, clock=steady)
        self.graph_timer = self.create_timer(graph_period, self._check_graph, clock=steady)
        env = self.allocator.envelope()
        self.get_logger().info(
            f"{self.vessel.name}: {n} thrusters ({', '.join(self.allocator.names)}), allocating "
            f"{'/'.join(self.allocator.dofs)}; pure surge {env['surge_ahead']:.1f} N ahead / "
            f"{env['surge_astern']:.1f} N astern, pure yaw {env['yaw']:.1f} N m; weights yaw "
            f"{self.allocator.yaw_weight:g}, sway {self.allocator.sway_weight:g}; command_timeout "
            f"{self.command_timeout} s"
        )

    # ---------------------------------------------------------------- helpers
    def _warn(self, key: str, text: str) -> None:
        now = time.monotonic()
        if now - self._last_warn.get(key, -1e9) >= WARN_THROTTLE_S:
            self._last_warn[key] = now
            self.get_logger().warning(text)

    def _reject(self, text: str) -> None:
        self.stats["rejected_commands"] += 1
        self._warn("rejected", f"rejected wrench_cmd ({self.stats['rejected_commands']} so far): {text}")

    def _publish(self, ns: int, forces: tuple[float, ...], achieved: tuple[float, float, float]) -> None:
        for pub, f in zip(self.pub_thrust, forces, strict=True):
            self.thrust_msg.data = float(f)
            pub.publish(self.thrust_msg)
        conv.fill_wrench(self.applied_msg, ns, self.convention, achieved[0], achieved[2])
        self.applied_msg.wrench.force.y = float(frames.body_lateral_to_frd(self.convention, achieved[1]))
        self.pub_applied.publish(self.applied_msg)

    def _zero(self) -> None:
        """Every thruster commanded to 0 N now (watchdog, contest)."""
        self.zeroed = True
        self._publish(max(self.get_clock().now().nanoseconds, 0), (0.0,) * len(self.pub_thrust), (0.0, 0.0, 0.0))

    # -------------------------------------------------------------- commander
    def _check_graph(self) -> None:
        was = self.policy.contested
        observe_commanders(self, self.policy, self.sub_cmd.topic_name)
        self._after_policy(was)

    def _after_policy(self, was_contested: bool) -> None:
        if self.policy.contested and not was_contested:
            self.stats["contests"] = self.policy.contests
            self.get_logger().error(
                f"refusing every command on wrench_cmd, all thrusters commanded to 0 N: {self.policy.reason}"
            )
            self._zero()
        elif was_contested and not self.policy.contested:
            self.get_logger().info("one commander again: accepting commands")

    def _admitted(self, info: dict[str, Any]) -> bool:
        """The one-commander check of a message (its publication sequence number, the matched count)."""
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
                f"refused wrench_cmd ({self.stats['refused_commands']} so far): {self.policy.refusal()}",
            )
        return ok

    # -------------------------------------------------------------- callbacks
    def _on_command(self, msg: WrenchStamped, info: dict[str, Any]) -> None:
        if not self._admitted(info):
            return
        try:
            cmd = conv.decode_wrench(msg)
            fy = msg.wrench.force.y
            if not math.isfinite(fy):
                raise ValueError(f"wrench: non-finite force.y={fy!r}")
            sway = frames.body_lateral_to_frd(frames.body_convention(msg.header.frame_id), fy)
            if msg.header.stamp.sec < 0:
                raise ValueError(f"stamp: negative time {msg.header.stamp.sec} s")
        except ValueError as exc:
            self._reject(str(exc))
            return
        ok, note = self.stamps.admit(cmd.stamp_ns, self.get_clock().now().nanoseconds)
        if not ok:
            self._reject(note or "implausible stamp")
            return
        if note:
            self.get_logger().warning(note)
        alloc = self.allocator.allocate(cmd.tau_u, cmd.tau_r, sway)
        if not all(math.isfinite(f) for f in alloc.forces + alloc.achieved):
            self.stats["nonfinite_outputs"] += 1  # never published; the allocator guarantees it does not happen
            self._reject(f"allocation of ({cmd.tau_u!r} N, {cmd.tau_r!r} N m) gave {alloc.forces}: dropped")
            return
        self.last_accept = time.monotonic()
        if self.zeroed and self.stats["commands"]:
            self.get_logger().info(f"wrench_cmd resumed at t = {cmd.stamp_ns * 1e-9:.6f} s: thrusters active")
        self.zeroed = False
        self.stats["commands"] += 1
        if not alloc.exact:
            self.stats["infeasible"] += 1
            self._warn(
                "infeasible",
                f"wrench ({cmd.tau_u:.1f} N, {cmd.tau_r:.1f} N m) beyond the thrusters' "
                f"envelope: applying ({alloc.achieved[0]:.1f} N, {alloc.achieved[2]:.1f} N m)",
            )
        for i, s in enumerate(alloc.saturated):
            self.saturated_counts[i] += int(s)
        self._publish(cmd.stamp_ns, alloc.forces, alloc.achieved)

    def _on_watch(self) -> None:
        if self.zeroed:
            return
        silent = time.monotonic() - self.last_accept
        if silent > self.command_timeout:
            self.stats["watchdog_stops"] += 1
            self.get_logger().warning(
                f"no wrench_cmd for {silent:.3f} s (> command_timeout {self.command_timeout} s): all thrusters "
                "commanded to 0 N until a fresh command arrives"
            )
            self._zero()

    # ------------------------------------------------------------- statistics
    def run_stats(self) -> dict[str, Any]:
        out: dict[str, Any] = dict(self.stats)
        out.update(self.stamps.stats)
        for name, count in zip(self.allocator.names, self.saturated_counts, strict=True):
            out[f"saturated_{name}"] = count
        if self.stamps.last is not None:
            out["last_stamp_s"] = f"{self.stamps.last * 1e-9:.9f}"
        out["contested"] = self.policy.contested
        out["commander"] = self.policy.commander.node if self.policy.commander is not None else ""
        out["publishers"] = len(self.policy.publishers)  # on wrench_cmd at the last look at the graph
        return out

    def publish_diagnostics(self) -> None:
        s = self.stats
        level = conv.DIAG_WARN if (s["rejected_commands"] or s["watchdog_stops"]) else conv.DIAG_OK
        state = (
            "stopped by the watchdog"
            if (self.zeroed and s["commands"])
            else ("waiting for wrench_cmd" if self.zeroed else "allocating")
        )
        if self.policy.contested:
            level, state = conv.DIAG_ERROR, f"refusing commands: {self.policy.reason}"
        self.pub_diag.publish(
            conv.make_diagnostics(
                max(self.get_clock().now().nanoseconds, 0),
                self.get_fully_qualified_name(),
                self.vessel.name,
                level,
                state,
                self.run_stats(),
            )
        )


def main(args: list[str] | None = None) -> int:
    """Console entry point (``ros2 run iqv_controller thrust_allocator_node``); returns the exit code."""
    return run_node(ThrustAllocatorNode, "thrust_allocator", args)


if __name__ == "__main__":
    import sys

    sys.exit(main())
