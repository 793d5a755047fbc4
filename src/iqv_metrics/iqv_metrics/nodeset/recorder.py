"""The experiment's in-process recorder of the node set's topics."""

from __future__ import annotations

import struct
import threading
import time
from typing import TYPE_CHECKING, Any

from iqv_metrics.evaluation.series import SeriesResult, build_series

if TYPE_CHECKING:  # rclpy is imported where the nodes start (open), not with the module
    pass


# ---------------------------------------------------------------------------
# The in-process recorder
# ---------------------------------------------------------------------------
def cdr_stamp_ns(data: bytes) -> int:
    """header.stamp of a serialised message whose first field is a std_msgs/Header (CDR)."""
    little = data[1] & 1  # encapsulation id 0x0001 (CDR_LE) / 0x0000 (CDR_BE)
    sec, nsec = struct.unpack_from("<iI" if little else ">iI", data, 4)
    return sec * 1_000_000_000 + nsec


class Recorder:
    """Subscribes (raw, so the callbacks are cheap) and keeps every message of the run.

    The streams are volatile: the simulator and the controller hold their first step until this
    recorder has matched (wait_for_subscribers), so it gets every step.
    """

    def __init__(self, node: Any, applied: bool = True, truth: bool = False, error_rotation: str = "heading") -> None:
        """``truth``: the series' state is odom_true's (the plant's, with a sensor model) and the pose errors
        are recomputed from it (``error_rotation``: the controller's), so the metrics score the vessel."""
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import WrenchStamped
        from nav_msgs.msg import Odometry
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState

        from iqv_vessel_sim.ros.conversions import decode_diagnostics

        self._decode_diag = decode_diagnostics
        self.node = node
        qos = QoSProfile(
            depth=5000,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.VOLATILE,
            history=HistoryPolicy.KEEP_LAST,
        )
        self.raw: dict[str, list[bytes]] = {"odom": [], "internals": [], "applied": []}
        self.last_ns: dict[str, int] = {"odom": -1, "internals": -1, "applied": -1}
        self.types = {"odom": Odometry, "internals": JointState, "applied": WrenchStamped}
        topics = {
            "odom": "odom_true" if truth else "odom",
            "internals": "controller/internals",
            "applied": "wrench_applied",
        }
        self.truth, self.error_rotation = truth, error_rotation
        if not applied:  # lockstep without saturation: the applied wrench is the command (in internals)
            del topics["applied"]
        self.topics = topics
        self.subs = [node.create_subscription(self.types[k], topics[k], self._cb(k), qos, raw=True) for k in topics]
        self.diagnostics: dict[str, dict[str, str]] = {}
        self.diag_times: dict[str, float] = {}
        self.sub_diag = node.create_subscription(
            DiagnosticArray,
            "/diagnostics",
            self._on_diag,
            QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST),
        )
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

    def messages(self, key: str) -> list[Any]:
        from rclpy.serialization import deserialize_message

        return [deserialize_message(b, self.types[key]) for b in self.raw[key]]

    def series(self) -> SeriesResult:
        applied = self.messages("applied") if "applied" in self.topics else None
        result = build_series(self.messages("odom"), self.messages("internals"), applied)
        if self.truth and result.series.get("t") is not None and len(result.series["t"]):
            from iqv_metrics.evaluation.evaluate_cli import recompute_pose_errors

            recompute_pose_errors(result.series, self.error_rotation)
        return result
