"""ROS message <-> numerics: the only place the node set builds or decodes messages.

Numerics are always in the paper's NED / body FRD convention (``frames``);
messages carry the convention their frame ids name. Times are integer
nanoseconds (``stamp_ns``), so that sim stamps t_k = k dt are exact.

Encoders fill a message object the caller owns (reused every tick, which
saves building a message per publish); decoders validate (finite numbers,
known frames) and raise ``ValueError`` on bad input, which the nodes count
and drop. Every float64 field is assigned a Python float. Decoders read
message attributes only, so they also work on messages decoded by
mcap-ros2-support without a ROS install (the message imports are optional).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any, NamedTuple

from iqv_vessel_sim import frames
from iqv_vessel_sim.ros import cdr

try:  # the encoders need the message packages; the decoders only read attributes
    from builtin_interfaces.msg import Duration, Time
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import PoseStamped, Transform, Twist, WrenchStamped
    from nav_msgs.msg import Odometry, Path
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint
except ImportError:  # pragma: no cover - decoding recordings without a ROS install (mcap-ros2-support)
    Duration = Time = DiagnosticArray = DiagnosticStatus = KeyValue = Any
    PoseStamped = Transform = Twist = WrenchStamped = Odometry = Path = Clock = JointState = Any
    MultiDOFJointTrajectory = MultiDOFJointTrajectoryPoint = Any

NS_PER_S = 1_000_000_000

_isfinite = math.isfinite


# ---------------------------------------------------------------------------
# Time
# ---------------------------------------------------------------------------
def seconds_to_ns(seconds: float) -> int:
    """A duration in seconds as integer nanoseconds (rounded)."""
    return int(round(seconds * NS_PER_S))


def stamp_ns(stamp: Time) -> int:
    return stamp.sec * NS_PER_S + stamp.nanosec


def set_stamp(stamp: Time, ns: int) -> None:
    if ns < 0:
        raise ValueError(f"stamp: negative time {ns} ns")
    stamp.sec, stamp.nanosec = divmod(int(ns), NS_PER_S)


def duration_ns(d: Duration) -> int:
    return d.sec * NS_PER_S + d.nanosec


def make_clock(ns: int) -> Clock:
    msg = Clock()
    set_stamp(msg.clock, ns)
    return msg


# ---------------------------------------------------------------------------
# Odometry: pose in the world frame, twist in the body (child) frame (REP-105)
# ---------------------------------------------------------------------------
class OdometrySample(NamedTuple):
    stamp_ns: int
    x: float  # m, NED
    y: float  # m, NED
    psi: float  # rad, NED heading in (-pi, pi]
    u: float  # m/s, body FRD
    v: float  # m/s
    r: float  # rad/s


def new_odometry(world_frame_id: str, body_frame_id: str) -> Odometry:
    msg = Odometry()
    msg.header.frame_id = world_frame_id
    msg.child_frame_id = body_frame_id
    return msg


def fill_odometry(
    msg: Odometry, ns: int, convention: str, x: float, y: float, psi: float, u: float, v: float, r: float
) -> Odometry:
    """Fill ``msg`` (frame ids already set for ``convention``) from the NED/FRD state."""
    set_stamp(msg.header.stamp, ns)
    wx, wy, yaw = frames.pose_ned_to(convention, x, y, psi)
    q = frames.yaw_to_quaternion(yaw)
    pose = msg.pose.pose
    pose.position.x = float(wx)
    pose.position.y = float(wy)
    o = pose.orientation
    o.x, o.y, o.z, o.w = 0.0, 0.0, float(q.z), float(q.w)
    bu, bv, br = frames.body_twist_frd_to(convention, u, v, r)
    tw = msg.twist.twist
    tw.linear.x = float(bu)
    tw.linear.y = float(bv)
    tw.angular.z = float(br)
    return msg


def decode_odometry(msg: Odometry) -> OdometrySample:
    """Odometry -> NED/FRD numerics. ValueError on non-finite values or mixed frames."""
    p = msg.pose.pose
    tw = msg.twist.twist
    return odometry_from_fields(
        stamp_ns(msg.header.stamp),
        msg.header.frame_id,
        msg.child_frame_id,
        (
            p.position.x,
            p.position.y,
            p.orientation.x,
            p.orientation.y,
            p.orientation.z,
            p.orientation.w,
            tw.linear.x,
            tw.linear.y,
            tw.angular.z,
        ),
    )


def decode_odometry_cdr(data: bytes) -> OdometrySample:
    """A serialised nav_msgs/Odometry (a raw subscription's bytes) -> NED/FRD numerics, without
    deserialising the message (cdr.odometry_fields_from_cdr); the same rules as decode_odometry."""
    return odometry_from_fields(*cdr.odometry_fields_from_cdr(data))


def odometry_from_fields(ns: int, world_id: str, body_id: str, vals: Sequence[float]) -> OdometrySample:
    """The odometry sample from its stamp, frame ids and (x, y, qx, qy, qz, qw, u, v, r) as sent.

    ValueError on a non-finite value or frame ids that mix conventions.
    """
    for value in vals:
        if not _isfinite(value):
            raise ValueError(f"odometry: non-finite value {value!r}")
    world = frames.world_convention(world_id)
    body = frames.body_convention(body_id)
    if world != body:
        raise ValueError(
            f"odometry: world frame {world_id!r} and body frame {body_id!r} "
            "mix conventions (expected odom/base_link or odom_ned/base_link_frd)"
        )
    yaw = frames.quaternion_to_yaw(vals[2], vals[3], vals[4], vals[5])
    x, y, psi = frames.pose_to_ned(world, vals[0], vals[1], yaw)
    u, v, r = frames.body_twist_to_frd(body, vals[6], vals[7], vals[8])
    return OdometrySample(ns, x, y, psi, u, v, r)


# ---------------------------------------------------------------------------
# Body wrench: force.x = tau_u, torque.z = tau_r (sign per body frame), rest zero
# ---------------------------------------------------------------------------
class WrenchSample(NamedTuple):
    stamp_ns: int
    tau_u: float  # N, FRD
    tau_r: float  # N m, FRD (about down)


def new_wrench(body_frame_id: str) -> WrenchStamped:
    msg = WrenchStamped()
    msg.header.frame_id = body_frame_id
    return msg


def fill_wrench(msg: WrenchStamped, ns: int, convention: str, tau_u: float, tau_r: float) -> WrenchStamped:
    set_stamp(msg.header.stamp, ns)
    fx, tz = frames.body_wrench_frd_to(convention, tau_u, tau_r)
    msg.wrench.force.x = float(fx)
    msg.wrench.torque.z = float(tz)
    return msg


def decode_wrench(msg: WrenchStamped) -> WrenchSample:
    """WrenchStamped (body frame) -> (tau_u, tau_r) FRD. ValueError on non-finite values.

    Only force.x and torque.z act on the 3-DOF model; the other components are ignored.
    """
    fx, tz = msg.wrench.force.x, msg.wrench.torque.z
    if not (_isfinite(fx) and _isfinite(tz)):
        raise ValueError(f"wrench: non-finite command force.x={fx!r} torque.z={tz!r}")
    conv = frames.body_convention(msg.header.frame_id)
    tau_u, tau_r = frames.body_wrench_to_frd(conv, fx, tz)
    return WrenchSample(stamp_ns(msg.header.stamp), tau_u, tau_r)


# ---------------------------------------------------------------------------
# Reference stream: trajectory_msgs/MultiDOFJointTrajectory, a preview window
# ---------------------------------------------------------------------------
class ReferencePoint(NamedTuple):
    """One desired sample in NED numerics (what the controllers need)."""

    stamp_ns: int
    x: float  # m, x_d
    y: float  # m, y_d
    x1: float  # m/s, x_d'
    y1: float  # m/s, y_d'
    x2: float  # m/s^2, x_d''
    y2: float  # m/s^2, y_d''
    psi: float  # rad, psi_d (the held heading where the speed is zero)
    r_d: float  # rad/s
    r_d_dot: float  # rad/s^2


REFERENCE_JOINT = "vessel"


def encode_reference_window(
    points: Sequence[ReferencePoint], convention: str, world_frame_id: str, joint_name: str = REFERENCE_JOINT
) -> MultiDOFJointTrajectory:
    """A window of samples: header.stamp = the first sample's, time_from_start relative to it.

    Per point: transforms[0] = (x_d, y_d, psi_d), velocities[0] = (x_d', y_d', r_d)
    in linear.x/y and angular.z, accelerations[0] = (x_d'', y_d'', r_d'), all in
    the world frame of ``convention``.
    """
    if not points:
        raise ValueError("reference window: no points")
    msg = MultiDOFJointTrajectory()
    msg.header.frame_id = world_frame_id
    t0 = points[0].stamp_ns
    set_stamp(msg.header.stamp, t0)
    msg.joint_names = [joint_name]
    out = []
    enu = convention == frames.ENU
    for p in points:
        pt = MultiDOFJointTrajectoryPoint()
        tr = Transform()
        vel = Twist()
        acc = Twist()
        if enu:
            tr.translation.x, tr.translation.y = float(p.y), float(p.x)
            q = frames.yaw_to_quaternion(frames.yaw_ned_to_enu(p.psi))
            vel.linear.x, vel.linear.y, vel.angular.z = float(p.y1), float(p.x1), float(-p.r_d)
            acc.linear.x, acc.linear.y, acc.angular.z = float(p.y2), float(p.x2), float(-p.r_d_dot)
        else:
            tr.translation.x, tr.translation.y = float(p.x), float(p.y)
            q = frames.yaw_to_quaternion(p.psi)
            vel.linear.x, vel.linear.y, vel.angular.z = float(p.x1), float(p.y1), float(p.r_d)
            acc.linear.x, acc.linear.y, acc.angular.z = float(p.x2), float(p.y2), float(p.r_d_dot)
        tr.rotation.z, tr.rotation.w = float(q.z), float(q.w)
        pt.transforms = [tr]
        pt.velocities = [vel]
        pt.accelerations = [acc]
        dt = p.stamp_ns - t0
        if dt < 0:
            raise ValueError("reference window: points must be in time order")
        pt.time_from_start.sec, pt.time_from_start.nanosec = divmod(dt, NS_PER_S)
        out.append(pt)
    msg.points = out
    return msg


class ReferenceWindow:
    """A decoded reference window: look samples up by stamp (lazily decoded)."""

    __slots__ = ("convention", "stamps", "_points", "_index", "frame_id")

    def __init__(self, msg: MultiDOFJointTrajectory) -> None:
        if not msg.points:
            raise ValueError("reference: empty window")
        self.frame_id = msg.header.frame_id
        self.convention = frames.world_convention(msg.header.frame_id)
        t0 = stamp_ns(msg.header.stamp)
        stamps = []
        for pt in msg.points:
            stamps.append(t0 + duration_ns(pt.time_from_start))
            if not (pt.transforms and pt.velocities and pt.accelerations):
                raise ValueError("reference: every point needs transforms, velocities and accelerations")
            tr, vel, acc = pt.transforms[0], pt.velocities[0], pt.accelerations[0]
            q = tr.rotation
            for value in (
                tr.translation.x,
                tr.translation.y,
                vel.linear.x,
                vel.linear.y,
                vel.angular.z,
                acc.linear.x,
                acc.linear.y,
                acc.angular.z,
                q.x,
                q.y,
                q.z,
                q.w,
            ):
                if not _isfinite(value):
                    raise ValueError(f"reference: non-finite value {value!r} at t = {stamps[-1]} ns (window rejected)")
        if any(b <= a for a, b in itertools.pairwise(stamps)):
            raise ValueError("reference: sample times must increase")
        self.stamps = stamps
        self._points = msg.points
        self._index = {s: i for i, s in enumerate(stamps)}

    @property
    def first_ns(self) -> int:
        return self.stamps[0]

    @property
    def last_ns(self) -> int:
        return self.stamps[-1]

    def covers(self, ns: int) -> bool:
        return self.stamps[0] <= ns <= self.stamps[-1]

    def point(self, i: int) -> ReferencePoint:
        """Sample i in NED numerics. ValueError on non-finite values."""
        pt = self._points[i]
        tr, vel, acc = pt.transforms[0], pt.velocities[0], pt.accelerations[0]
        q = tr.rotation
        vals = (
            tr.translation.x,
            tr.translation.y,
            vel.linear.x,
            vel.linear.y,
            acc.linear.x,
            acc.linear.y,
            vel.angular.z,
            acc.angular.z,
            q.x,
            q.y,
            q.z,
            q.w,
        )
        for value in vals:
            if not _isfinite(value):
                raise ValueError(f"reference: non-finite value {value!r} at t = {self.stamps[i]} ns")
        yaw = frames.quaternion_to_yaw(q.x, q.y, q.z, q.w)
        if self.convention == frames.ENU:
            return ReferencePoint(
                self.stamps[i],
                vals[1],
                vals[0],
                vals[3],
                vals[2],
                vals[5],
                vals[4],
                frames.yaw_enu_to_ned(yaw),
                -vals[6],
                -vals[7],
            )
        return ReferencePoint(
            self.stamps[i], vals[0], vals[1], vals[2], vals[3], vals[4], vals[5], yaw, vals[6], vals[7]
        )

    def exact(self, ns: int) -> ReferencePoint | None:
        """The sample stamped exactly ``ns``, or None."""
        i = self._index.get(ns)
        return None if i is None else self.point(i)

    def bracket(self, ns: int) -> tuple[ReferencePoint, ReferencePoint, float] | None:
        """(sample before, sample after, fraction in [0, 1]) around ``ns``, or None if outside."""
        if not self.covers(ns):
            return None
        i = self._index.get(ns)
        if i is not None:
            p = self.point(i)
            return p, p, 0.0
        import bisect

        j = bisect.bisect_right(self.stamps, ns)
        a, b = self.stamps[j - 1], self.stamps[j]
        return self.point(j - 1), self.point(j), (ns - a) / (b - a)


def encode_path(points: Iterable[ReferencePoint], convention: str, world_frame_id: str) -> Path:
    """The reference window as a nav_msgs/Path (for viewers)."""
    msg = Path()
    msg.header.frame_id = world_frame_id
    poses = []
    for p in points:
        ps = PoseStamped()
        ps.header.frame_id = world_frame_id
        set_stamp(ps.header.stamp, p.stamp_ns)
        wx, wy, yaw = frames.pose_ned_to(convention, p.x, p.y, p.psi)
        q = frames.yaw_to_quaternion(yaw)
        ps.pose.position.x, ps.pose.position.y = float(wx), float(wy)
        ps.pose.orientation.z, ps.pose.orientation.w = float(q.z), float(q.w)
        poses.append(ps)
    if poses:
        msg.header.stamp = poses[0].header.stamp
    msg.poses = poses
    return msg


# ---------------------------------------------------------------------------
# Named scalars (controller internals): sensor_msgs/JointState name[i] / position[i]
# ---------------------------------------------------------------------------
def new_named_scalars(names: Sequence[str], frame_id: str = "") -> JointState:
    msg = JointState()
    msg.header.frame_id = frame_id
    msg.name = list(names)
    return msg


def fill_named_scalars(msg: JointState, ns: int, values: Sequence[float]) -> JointState:
    set_stamp(msg.header.stamp, ns)
    msg.position = [float(v) for v in values]
    return msg


def decode_named_scalars(msg: JointState) -> dict[str, float]:
    # a malformed message (names and values of unequal length) keeps the pairs it has
    return {n: float(v) for n, v in zip(msg.name, msg.position, strict=False)}


# ---------------------------------------------------------------------------
# Diagnostics (run statistics of each node)
# ---------------------------------------------------------------------------
def make_diagnostics(
    ns: int, name: str, hardware_id: str, level: int, message: str, values: Mapping[str, object]
) -> DiagnosticArray:
    arr = DiagnosticArray()
    set_stamp(arr.header.stamp, ns)
    st = DiagnosticStatus()
    st.level = bytes([level]) if isinstance(level, int) else level
    st.name = name
    st.hardware_id = hardware_id
    st.message = message
    st.values = [KeyValue(key=str(k), value=str(v)) for k, v in values.items()]
    arr.status = [st]
    return arr


def decode_diagnostics(msg: DiagnosticArray) -> dict[str, dict[str, str]]:
    """{status name: {key: value, 'level': ..., 'message': ...}}."""
    out: dict[str, dict[str, str]] = {}
    for st in msg.status:
        d = {kv.key: kv.value for kv in st.values}
        level = st.level
        d["level"] = str(level[0] if isinstance(level, (bytes, bytearray)) else level)
        d["message"] = st.message
        out[st.name] = d
    return out


DIAG_OK = 0
DIAG_WARN = 1
DIAG_ERROR = 2
