"""What viewers (RViz, Foxglove) need: ``/tf`` and ``visualization_msgs`` markers.

- ``/tf`` (tf2_msgs/TFMessage): the odometry's world -> body transform, one per
  odometry message (REP-105 ``odom -> base_link`` by default; the frame ids are
  the odometry's, so ``odom_ned -> base_link_frd`` under the NED convention and
  any configured ``world_frame_id``/``body_frame_id``). tf2_msgs is part of every
  ROS 2 install but not of the pip wheels; without it (``tf_message_class()`` is
  None) nothing is published on ``/tf`` and the node says so once.
- ``vessel_marker`` (visualization_msgs/Marker): the hull's outline in the body
  frame, a closed line strip (stern corners, bow shoulders at L/4, bow point),
  symmetric about the x axis and so the same in FLU and FRD; ``frame_locked``,
  so a viewer moves it with ``/tf``. Latched (transient local), published once.
- ``reference_marker``: a reference window as a line strip in the world frame.

QoS of ``/tf`` as tf2_ros' TransformBroadcaster offers it: reliable, volatile,
keep last 100. At most ``max_rate`` transforms per wall-clock second go out
(default 60 Hz: more than a viewer draws), so a lockstep run at a thousand
steps per second does not pay a second publication per step; 0 publishes one
per odometry message.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

from geometry_msgs.msg import Point, TransformStamped
from nav_msgs.msg import Odometry
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from visualization_msgs.msg import Marker

from iqv_vessel_sim.frames import outline_points
from iqv_vessel_sim.node_parameters import TF_MAX_RATE

if TYPE_CHECKING:
    from rclpy.node import Node

TF_TOPIC = "/tf"
VESSEL_MARKER_TOPIC = "vessel_marker"
REFERENCE_MARKER_TOPIC = "reference_marker"
TF_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
MARKER_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def tf_message_class() -> Any | None:
    """tf2_msgs/TFMessage, or None where tf2_msgs is not installed."""
    try:
        from tf2_msgs.msg import TFMessage
    except ImportError:
        return None
    return TFMessage


def fill_transform(out: TransformStamped, odom: Odometry) -> TransformStamped:
    """``out`` := the odometry's pose as the transform header.frame_id -> child_frame_id (same stamp)."""
    out.header.stamp = odom.header.stamp
    out.header.frame_id = odom.header.frame_id
    out.child_frame_id = odom.child_frame_id
    p = odom.pose.pose.position
    t = out.transform.translation
    t.x, t.y, t.z = float(p.x), float(p.y), float(p.z)
    q = odom.pose.pose.orientation
    r = out.transform.rotation
    r.x, r.y, r.z, r.w = float(q.x), float(q.y), float(q.z), float(q.w)
    return out


def line_strip_marker(
    frame_id: str,
    ns: str,
    points: Iterable[tuple[float, float]],
    rgba: Sequence[float],
    width: float = 0.05,
    frame_locked: bool = False,
) -> Marker:
    """A LINE_STRIP marker (id 0 of ``ns``) through ``points`` (x, y in m, z = 0) in ``frame_id``."""
    m = Marker()
    m.header.frame_id = frame_id
    m.ns = ns
    m.id = 0
    m.type = Marker.LINE_STRIP
    m.action = Marker.ADD
    m.pose.orientation.w = 1.0
    m.scale.x = float(width)  # line width, m
    m.color.r, m.color.g, m.color.b, m.color.a = (float(c) for c in rgba)
    m.frame_locked = frame_locked
    m.points = [Point(x=float(x), y=float(y), z=0.0) for x, y in points]
    return m


def vessel_outline_marker(body_frame_id: str, length: float, beam: float) -> Marker:
    return line_strip_marker(
        body_frame_id, "vessel", outline_points(length, beam), (0.1, 0.4, 0.9, 1.0), 0.04, frame_locked=True
    )


def reference_marker(world_frame_id: str, points: Iterable[tuple[float, float]]) -> Marker:
    return line_strip_marker(world_frame_id, "reference", points, (0.9, 0.5, 0.1, 1.0), 0.03)


class OdomTfPublisher:
    """Publishes the odometry's pose on ``/tf`` (when ``enabled`` and tf2_msgs is installed), at most
    ``max_rate`` times per wall-clock second (0: every message)."""

    def __init__(self, node: Node, enabled: bool = True, max_rate: float = TF_MAX_RATE) -> None:
        cls = tf_message_class() if enabled else None
        self._msg: Any = None
        self._pub: Any = None
        self._interval = 1.0 / max_rate if max_rate > 0.0 else 0.0  # s
        self._last = -float("inf")  # monotonic s of the last transform sent
        if cls is not None:
            self._pub = node.create_publisher(cls, TF_TOPIC, TF_QOS)
            self._msg = cls(transforms=[TransformStamped()])
        elif enabled:
            node.get_logger().info("tf2_msgs is not installed: no /tf (install ROS 2, or see docs/launch.md)")

    @property
    def active(self) -> bool:
        return self._pub is not None

    def publish(self, odom: Odometry) -> None:
        if self._pub is None:
            return
        now = time.monotonic()
        if now - self._last < self._interval:
            return
        self._last = now
        fill_transform(self._msg.transforms[0], odom)
        self._pub.publish(self._msg)


class VesselViz:
    """The simulator's viewer topics: ``/tf`` from each odometry message and the latched hull outline.

    ``settings``: the values of VIEWER_PARAMETERS (publish_tf, tf_max_rate, outline_length,
    outline_beam), declared by the node with its other parameters.
    """

    def __init__(self, node: Node, body_frame_id: str, settings: Mapping[str, Any]) -> None:
        publish_tf, max_rate = bool(settings["publish_tf"]), float(settings["tf_max_rate"])
        length, beam = float(settings["outline_length"]), float(settings["outline_beam"])
        self.tf = OdomTfPublisher(node, publish_tf, max_rate)
        self.marker_pub = node.create_publisher(Marker, VESSEL_MARKER_TOPIC, MARKER_QOS)
        self.marker_pub.publish(vessel_outline_marker(body_frame_id, length, beam))

    def publish(self, odom: Odometry) -> None:
        self.tf.publish(odom)
