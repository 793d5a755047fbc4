"""trajectory_node: the desired trajectory as a stream of preview windows, on sim time.

Publishes ``reference`` (trajectory_msgs/MultiDOFJointTrajectory, reliable,
transient-local depth 1, so a controller that joins late gets the newest
window at once) and ``reference_path`` (nav_msgs/Path, the same window, for
viewers). Samples are at t_j = j * sample_period (stamp = start_time + t_j,
integer nanoseconds); each carries x_d, y_d, psi_d, the velocities
(x_d', y_d', r_d) and the accelerations (x_d'', y_d'', r_d') in the world
frame of ``frame_convention`` (layout in docs/interfaces.md), evaluated by
``ReferenceGenerator`` in order, so the held heading at zero speed is the
offline engine's.

A window holds ``preview_samples`` samples starting ``back_samples`` before
the current time; a new one is sent when the clock has moved
``publish_every`` samples past the previous window's start (and at start-up,
and when time jumps back). The clock is /clock under use_sim_time, its newest
message taken every 10 ms of wall time (``CLOCK_POLL_S``; the executor never
wakes for /clock, which comes every step in lockstep), else the system clock
checked every sample period.

The time base is fixed at start-up: a run-time change of ``use_sim_time`` is
refused (set_parameters answers with the reason), as the controller does.

Anchoring (``anchor_to_vessel: true``, docs/trajectory.md "Anchoring at
activation"): the node subscribes ``odom`` and publishes nothing until the
first usable odometry message; from then on it publishes the
``AnchoredTrajectory`` that joins the path C^3 from that message's position and
earth-frame velocity at its stamp, over ``join_duration`` seconds, with the
vessel's heading as the held heading. Later odometry is not read (the
subscription is dropped); odometry with a non-finite value or mixed frames is
ignored and counted (``rejected_odometry``), odometry stamped before
``start_time`` is passed over (the node waits for one from its t = 0 on). With ``anchor_to_vessel: false``
(the default) nothing subscribes to ``odom`` and the windows are the path's.

No message stops the node: a /clock message with an invalid stamp (sec < 0,
nanosec >= 1e9) is dropped before rclpy's time source sees it (the shared
poll_clock), and a time whose window would end past the
largest ROS stamp (2^31 - 1 s) is rejected here; both are counted
(``rejected_clock``) and warned about (throttled).
"""

from __future__ import annotations

from typing import Any

from nav_msgs.msg import Odometry, Path
from rclpy.clock import Clock, ClockType, JumpThreshold
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from trajectory_msgs.msg import MultiDOFJointTrajectory
from visualization_msgs.msg import Marker

from iqv_trajectory.anchor import AnchoredTrajectory
from iqv_trajectory.node_parameters import TRAJECTORY_NODE
from iqv_trajectory.path import Trajectory
from iqv_trajectory.reference import Reference, ReferenceGenerator
from iqv_trajectory.trajectories import trajectory_from_config
from iqv_vessel_sim.model import rotation
from iqv_vessel_sim.ros import conversions as conv
from iqv_vessel_sim.ros.node_support import (
    declare_block,
    frame_ids,
    lock_time_base,
    odometry_qos,
    parameter_error,
    poll_clock,
    run_node,
    set_up_or_destroy,
    yaml_block,
)
from iqv_vessel_sim.ros.viz import MARKER_QOS, REFERENCE_MARKER_TOPIC, reference_marker

LATCHED_QOS = QoSProfile(
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
    history=HistoryPolicy.KEEP_LAST,
)
CLOCK_SUB_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST)
MAX_STAMP_NS = (2**31 - 1) * conv.NS_PER_S  # builtin_interfaces/Time.sec is an int32
WARN_THROTTLE_S = 2.0
#: wall s between two takes of /clock (sim time): the newest message, the others are not looked at
CLOCK_POLL_S = 0.01


def point_from_reference(stamp_ns: int, ref: Reference) -> conv.ReferencePoint:
    p = ref.path
    return conv.ReferencePoint(stamp_ns, ref.x_d, ref.y_d, p.x1, p.y1, p.x2, p.y2, ref.psi_d, ref.r_d, ref.r_d_dot)


class TrajectoryNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("trajectory", **kwargs)
        set_up_or_destroy(self, self._set_up)  # a node that refuses to start leaves nothing on the domain

    def _set_up(self) -> None:
        """Parameters and trajectory, interfaces, the time base and the first window."""
        self._rejected_times = 0
        self._rejected_odometry = 0
        p = declare_block(self, TRAJECTORY_NODE)  # every parameter, checked by its field (node_parameters)
        text: str = p["trajectory"]
        self.sample_period: float = p["sample_period"]
        self.preview: int = p["preview_samples"]
        self.every: int = p["publish_every"]
        self.back: int = p["back_samples"]
        heading: float = p["initial_heading"]
        self.start_ns = conv.seconds_to_ns(p["start_time"])
        self.publish_path: bool = p["publish_path"]
        self.anchor_to_vessel: bool = p["anchor_to_vessel"]
        self.join_duration: float = p["join_duration"]
        odom_reliability: str = p["odom_reliability"]
        self.convention, self.world_id, _ = frame_ids(p)
        if self.every > self.preview - self.back - 1:
            raise ValueError(
                f"parameter 'publish_every': {self.every} leaves a gap; expected at most "
                f"preview_samples - back_samples - 1 = {self.preview - self.back - 1}"
            )
        cfg = yaml_block("trajectory", text)
        try:
            trajectory = trajectory_from_config(cfg, "trajectory")
        except ValueError as exc:
            raise parameter_error(exc) from None
        self.path: Trajectory = trajectory
        self._initial_heading = heading
        # None while anchor_to_vessel waits for the vessel's first odometry
        self.generator: ReferenceGenerator | None = (
            None if self.anchor_to_vessel else ReferenceGenerator(trajectory, initial_heading=heading)
        )
        self.anchor: AnchoredTrajectory | None = None
        self.dt_ns = conv.seconds_to_ns(self.sample_period)
        self._cache: dict[int, conv.ReferencePoint] = {}
        self._next_j = 0  # the generator has produced samples 0.._next_j-1 (in order)
        self._window_start: int | None = None

        self.pub_ref = self.create_publisher(MultiDOFJointTrajectory, "reference", LATCHED_QOS)
        self.pub_path = self.create_publisher(Path, "reference_path", LATCHED_QOS) if self.publish_path else None
        self.pub_marker = (
            self.create_publisher(Marker, REFERENCE_MARKER_TOPIC, MARKER_QOS) if self.publish_path else None
        )
        self._odom_sub = (
            self.create_subscription(Odometry, "odom", self._on_odometry, odometry_qos(odom_reliability))
            if self.anchor_to_vessel
            else None
        )
        sim_time = lock_time_base(self)  # a run-time change of use_sim_time is refused
        if not sim_time and self.start_ns == 0:
            self.start_ns = self.get_clock().now().nanoseconds
        if sim_time:
            # /clock taken every CLOCK_POLL_S of wall time, not at every message: in lockstep it comes
            # every step, and a wake-up per step cost this node ~0.3-0.5 ms of CPU a step for a new
            # window every publish_every samples (the controller needs it back_samples + preview_samples
            # - publish_every samples later)
            take_clock = poll_clock(self, self._on_clock_message)
            assert take_clock is not None  # use_sim_time: rclpy's TimeSource subscribes /clock
            self._clock_timer = self.create_timer(
                CLOCK_POLL_S, take_clock, clock=Clock(clock_type=ClockType.STEADY_TIME)
            )
            # Every /clock message moves the node's clock (its TimeSource subscribes): a jump
            # callback on any forward or backward change avoids a second /clock subscription.
            threshold = JumpThreshold(
                min_forward=Duration(nanoseconds=1), min_backward=Duration(nanoseconds=-1), on_clock_change=True
            )
            self._jump = self.get_clock().create_jump_callback(threshold, post_callback=self._on_jump)
        else:
            self.timer = self.create_timer(
                self.sample_period, self._on_timer, clock=Clock(clock_type=ClockType.STEADY_TIME)
            )
        self.get_logger().info(
            f"trajectory {cfg.get('type') if isinstance(cfg, dict) else cfg}: windows of {self.preview} samples "
            f"every {self.every} at {self.sample_period} s, frames {self.convention} ({self.world_id})"
            + (
                f"; anchored to the vessel's first odometry, joining the path over {self.join_duration} s"
                if self.anchor_to_vessel
                else ""
            )
        )
        self._on_time(self.start_ns if sim_time else self.get_clock().now().nanoseconds)

    def _on_odometry(self, msg: Odometry) -> None:
        """The first usable odometry anchors the trajectory (anchor_to_vessel); bad ones are counted."""
        if self.anchor is not None:
            return  # a message already queued when the subscription was dropped
        try:
            odom = conv.decode_odometry(msg)
            # earth-frame velocity [x', y'] = R(psi) [u, v] (eq. (3))
            vx, vy = (float(c) for c in rotation(odom.psi)[:2, :2] @ (odom.u, odom.v))
            t_start = (odom.stamp_ns - self.start_ns) / conv.NS_PER_S
            anchor = AnchoredTrajectory(self.path, t_start, (odom.x, odom.y, odom.psi), (vx, vy), self.join_duration)
        except ValueError as exc:
            self._rejected_odometry += 1
            self.get_logger().warning(
                f"ignored odometry for anchoring: {exc}; {self._rejected_odometry} rejected so far",
                throttle_duration_sec=WARN_THROTTLE_S,
            )
            return
        if odom.stamp_ns < self.start_ns:
            self.get_logger().info(
                f"odometry stamped {odom.stamp_ns * 1e-9:.6f} s, before the trajectory's t = 0 "
                f"({self.start_ns * 1e-9:.6f} s): anchoring at the first one from then on",
                throttle_duration_sec=WARN_THROTTLE_S,
            )
            return
        self.anchor = anchor
        self._initial_heading = odom.psi
        self.generator = ReferenceGenerator(anchor, initial_heading=odom.psi)
        if self._odom_sub is not None:
            self.destroy_subscription(self._odom_sub)
            self._odom_sub = None
        self.get_logger().info(
            f"anchored at t = {odom.stamp_ns * 1e-9:.6f} s to the vessel at x = {odom.x:.3f} m, y = {odom.y:.3f} m "
            f"(NED), psi = {odom.psi:.4f} rad, moving at ({vx:.3f}, {vy:.3f}) m/s; on the path from "
            f"t = {(self.start_ns * 1e-9 + anchor.t_end):.6f} s"
        )
        self._on_time(odom.stamp_ns)

    def _sample(self, j: int) -> conv.ReferencePoint:
        """Sample j, evaluating the generator in order (its held heading depends on the past)."""
        assert self.generator is not None  # _on_time publishes only once there is one
        if j - self._next_j > 100_000:
            self._next_j = j  # a jump far ahead (a late start): evaluate from here on
        while self._next_j <= j:
            jj = self._next_j
            ref = self.generator(jj * self.sample_period)
            self._cache[jj] = point_from_reference(self.start_ns + jj * self.dt_ns, ref)
            self._next_j += 1
        return self._cache[j]

    def _publish_from(self, k: int) -> None:
        j0 = max(0, k - self.back)
        points = [self._sample(j) for j in range(j0, j0 + self.preview)]
        for old in [j for j in self._cache if j < j0]:
            del self._cache[old]
        self.pub_ref.publish(conv.encode_reference_window(points, self.convention, self.world_id))
        if self.pub_path is not None:
            path = conv.encode_path(points, self.convention, self.world_id)
            self.pub_path.publish(path)
        if self.pub_marker is not None:  # the same window as a line strip (viewers)
            xy = [(ps.pose.position.x, ps.pose.position.y) for ps in path.poses]
            self.pub_marker.publish(reference_marker(self.world_id, xy))
        self._window_start = k

    @property
    def rejected_clock(self) -> int:
        """/clock messages and times rejected so far."""
        return self._rejected_times

    def _on_clock_message(self, ok: bool) -> None:
        if not ok:
            self._rejected_times += 1
            self.get_logger().warning(
                f"rejected /clock message with a negative or out-of-range stamp (sec < 0 or nanosec >= 1e9); "
                f"{self._rejected_times} rejected so far",
                throttle_duration_sec=WARN_THROTTLE_S,
            )

    def run_stats(self) -> dict[str, Any]:
        """Logged by run_node on the way out."""
        stats: dict[str, Any] = {"window_start": self._window_start, "rejected_clock": self.rejected_clock}
        if self.anchor_to_vessel:
            stats["anchored"] = self.anchor is not None
            stats["rejected_odometry"] = self._rejected_odometry
        return stats

    def _on_time(self, ns: int) -> None:
        if self.generator is None:
            self.get_logger().info(
                "waiting for the first odometry on 'odom' to anchor the trajectory; no reference published yet",
                throttle_duration_sec=WARN_THROTTLE_S,
            )
            return
        rel = ns - self.start_ns
        if rel < 0:
            return
        k = rel // self.dt_ns
        if self.start_ns + (k + self.preview) * self.dt_ns > MAX_STAMP_NS:
            self._rejected_times += 1
            self.get_logger().warning(
                f"rejected time {ns * 1e-9:.9g} s: its window would end past the largest ROS stamp; "
                f"{self.rejected_clock} rejected so far",
                throttle_duration_sec=WARN_THROTTLE_S,
            )
            return
        if self._window_start is None or k >= self._window_start + self.every or k < self._window_start:
            if self._window_start is not None and k < self._window_start:
                self.get_logger().info(f"time went back to {ns * 1e-9:.6f} s: restarting the window")
                if k < self._next_j - len(self._cache):
                    self._restart()
            self._publish_from(k)

    def _restart(self) -> None:
        assert self.generator is not None
        self.generator = ReferenceGenerator(self.generator.trajectory, initial_heading=self._initial_heading)
        self._cache.clear()
        self._next_j = 0

    def _on_jump(self, _jump: Any) -> None:
        try:
            self._on_time(self.get_clock().now().nanoseconds)
        except Exception as exc:
            self._rejected_times += 1
            self.get_logger().error(
                f"could not publish the window for the new time: {exc!r}", throttle_duration_sec=WARN_THROTTLE_S
            )

    def _on_timer(self) -> None:
        self._on_time(self.get_clock().now().nanoseconds)


def main(args: list[str] | None = None) -> int:
    """Console entry point (``ros2 run iqv_trajectory trajectory_node``); returns the exit code."""
    return run_node(TrajectoryNode, "trajectory", args)


if __name__ == "__main__":
    import sys

    sys.exit(main())
