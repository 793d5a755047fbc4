"""What the experiment's process reads of the node set: /diagnostics always, and the run's streams
either in-process (a run without recorder_node) or from recorder_node's file after the run."""

from __future__ import annotations

import struct
import threading
import time
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from iqv_metrics.evaluation.series import SeriesResult, build_series

if TYPE_CHECKING:  # rclpy is imported where the nodes start (open), not with the module
    from iqv_metrics.bag.reader import Recording

#: the streams of a run's series: key -> topic (odom's is odom_true when the series scores the plant's state)
STREAM_TOPICS = {"odom": "odom", "internals": "controller/internals", "applied": "wrench_applied"}


def stream_topics(applied: bool, truth: bool) -> dict[str, str]:
    """The topics the series is built from: ``truth``: odom_true for odom; without ``applied`` (lockstep
    without saturation: the applied wrench is the command, in the internals) no wrench_applied."""
    topics = dict(STREAM_TOPICS, odom="odom_true") if truth else dict(STREAM_TOPICS)
    if not applied:
        del topics["applied"]
    return topics


def cdr_stamp_ns(data: bytes) -> int:
    """header.stamp of a serialised message whose first field is a std_msgs/Header (CDR)."""
    little = data[1] & 1  # encapsulation id 0x0001 (CDR_LE) / 0x0000 (CDR_BE)
    sec, nsec = struct.unpack_from("<iI" if little else ">iI", data, 4)
    return sec * 1_000_000_000 + nsec


def make_series(
    odom: Sequence[Any], internals: Sequence[Any], applied: Sequence[Any] | None, truth: bool, error_rotation: str
) -> SeriesResult:
    """The run's series from its messages (rclpy's or the recording's decoded ones): ``truth``: the state is
    odom_true's and the pose errors are recomputed from it (``error_rotation``: the controller's)."""
    result = build_series(odom, internals, applied)
    if truth and result.series.get("t") is not None and len(result.series["t"]):
        from iqv_metrics.evaluation.evaluate_cli import recompute_pose_errors

        recompute_pose_errors(result.series, error_rotation)
    return result


# ---------------------------------------------------------------------------
# /diagnostics: every node's last status
# ---------------------------------------------------------------------------
class DiagnosticsWatch:
    """The last /diagnostics status of each node and when it came (time.monotonic, s)."""

    def __init__(self, node: Any) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

        from iqv_vessel_sim.ros.conversions import decode_diagnostics

        self._decode_diag = decode_diagnostics
        self.node = node
        self.diagnostics: dict[str, dict[str, str]] = {}
        self.diag_times: dict[str, float] = {}
        self.sub_diag = node.create_subscription(
            DiagnosticArray,
            "/diagnostics",
            self._on_diag,
            QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST),
        )

    def _on_diag(self, msg: Any) -> None:
        now = time.monotonic()
        for name, values in self._decode_diag(msg).items():
            self.diagnostics[name] = values
            self.diag_times[name] = now

    def diagnostics_of(self, node_name: str) -> dict[str, str] | None:
        for name, values in self.diagnostics.items():
            if name.rstrip("/").endswith("/" + node_name) or name == node_name:
                return values
        return None

    def diag_time_of(self, node_name: str) -> float:
        for name, t in self.diag_times.items():
            if name.rstrip("/").endswith("/" + node_name) or name == node_name:
                return t
        return -1.0


# ---------------------------------------------------------------------------
# The series from recorder_node's file
# ---------------------------------------------------------------------------
class RecordedStreams:
    """The run's streams as recorder_node's file holds them (read once, after the run)."""

    def __init__(
        self, recording: Recording, applied: bool = True, truth: bool = False, error_rotation: str = "heading"
    ) -> None:
        """``applied``, ``truth``, ``error_rotation``: as for the in-process Recorder."""
        self.topics = stream_topics(applied, truth)
        self.truth, self.error_rotation = truth, error_rotation
        self.found = {key: recording.find_topic(topic) for key, topic in self.topics.items()}
        self.messages: dict[str, list[Any]] = {
            key: [m for _, m in recording.decoded(name)] if name is not None else [] for key, name in self.found.items()
        }

    def last_ns(self, key: str) -> int:
        """The latest header stamp recorded on a stream (ns; -1: none)."""
        from iqv_vessel_sim.ros.conversions import stamp_ns

        return max((stamp_ns(m.header.stamp) for m in self.messages[key]), default=-1)

    def short_of(self, end_ns: int) -> list[str]:
        """'topic (to t = ... s)' for each stream whose last stamp is before ``end_ns``."""
        out = []
        for key, topic in self.topics.items():
            last = self.last_ns(key)
            if last < end_ns:
                name = self.found[key] or topic  # as recorded (namespaced, absolute)
                out.append(f"{name} (" + (f"to t = {last * 1e-9:.6g} s)" if last >= 0 else "no message)"))
        return out

    def series(self) -> SeriesResult:
        applied = self.messages["applied"] if "applied" in self.topics else None
        return make_series(self.messages["odom"], self.messages["internals"], applied, self.truth, self.error_rotation)


# ---------------------------------------------------------------------------
# The in-process recorder (a run without recorder_node)
# ---------------------------------------------------------------------------
class Recorder(DiagnosticsWatch):
    """Subscribes (raw, so the callbacks are cheap) and keeps every message of the run, beside /diagnostics.

    The streams are volatile: the simulator and the controller hold their first step until this
    recorder has matched (wait_for_subscribers), so it gets every step. A run that recorder_node
    records reads them from its file instead (RecordedStreams): one reader less on every publish.
    """

    def __init__(self, node: Any, applied: bool = True, truth: bool = False, error_rotation: str = "heading") -> None:
        """``truth``: the series' state is odom_true's (the plant's, with a sensor model) and the pose errors
        are recomputed from it (``error_rotation``: the controller's), so the metrics score the vessel."""
        from geometry_msgs.msg import WrenchStamped
        from nav_msgs.msg import Odometry
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState

        super().__init__(node)
        qos = QoSProfile(
            depth=5000,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.VOLATILE,
            history=HistoryPolicy.KEEP_LAST,
        )
        self.raw: dict[str, list[bytes]] = {"odom": [], "internals": [], "applied": []}
        self.last_ns: dict[str, int] = {"odom": -1, "internals": -1, "applied": -1}
        self.types = {"odom": Odometry, "internals": JointState, "applied": WrenchStamped}
        self.truth, self.error_rotation = truth, error_rotation
        self.topics = stream_topics(applied, truth)
        self.subs = [
            node.create_subscription(self.types[k], self.topics[k], self._cb(k), qos, raw=True) for k in self.topics
        ]
        self.lock = threading.Lock()

    def _cb(self, key: str):
        store = self.raw[key]
        last = self.last_ns

        def callback(data: bytes) -> None:
            store.append(data)
            ns = cdr_stamp_ns(data)
            if ns > last[key]:
                last[key] = ns

        return callback

    def messages(self, key: str) -> list[Any]:
        from rclpy.serialization import deserialize_message

        return [deserialize_message(b, self.types[key]) for b in self.raw[key]]

    def series(self) -> SeriesResult:
        applied = self.messages("applied") if "applied" in self.topics else None
        return make_series(self.messages("odom"), self.messages("internals"), applied, self.truth, self.error_rotation)
