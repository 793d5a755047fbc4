"""recorder_node: records topics as serialized messages into MCAP in rosbag2's layout.

    ros2 run iqv_metrics recorder_node --ros-args -p output:=run.mcap \
        -p scenario_file:=config/scenarios/sirene_linear_const.yaml

Subscribes (raw, no deserialisation) to the configured topics (default: every
topic of the node set, docs/interfaces.md) and writes each message with
log_time = the middleware's receive time, publish_time = the publisher's
source timestamp and sequence = the publication sequence number. The channel
record of a topic (offered QoS profiles, type hash) is written when its first
message arrives, from the publishers then discovered, as rosbag2 does.
``odom_reliability: best_effort`` subscribes odom best-effort (an INS
driver's usual offer) instead of reliable.

The executor never wakes for a message: every 10 ms (``TAKE_PERIOD_S``) one
timer takes what each subscription has queued (keep-last ``qos_depth``, up to
that many a topic at a time), in a lockstep run a handful of steps' messages
for one wait-set round instead of one round for each. A publisher whose QoS
the subscription cannot match (seen in the graph but not matched, checked
every ``discovery_period``) makes the recorder re-subscribe with the QoS
adapted to the offers.

While the command topic (``wrench_cmd``) has more than one publisher, the
recorder logs an error naming them (node and endpoint GID) and publishes an
ERROR status on /diagnostics; both clear when one commander is left.

Exit status: 0 after a clean finish (end of input, SIGINT or SIGTERM);
1 when the file cannot be created (it exists and ``overwrite`` is false, the
directory is missing or read-only) or a write fails (disk full): the message
says which file and why, and what was written so far stays readable.
"""

from __future__ import annotations

import importlib
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node

from iqv_metrics.bag.node_parameters import RECORDER_NODE
from iqv_metrics.bag.writer import QosProfile, RecordingError, Rosbag2McapWriter, normalize_type_name

#: The node set's topics (docs/interfaces.md): type and the durability the recorder asks for.
#: Relative names resolve in the recorder's namespace. These are subscribed at start-up
#: (before the publishers exist), so nothing published after the match is missed: the
#: per-step streams are volatile (the node set's start-up handshake holds the first step
#: until the recorders have matched), the latched descriptions deliver their last samples.
#: A volatile request matches a transient-local offer too; a publisher that turns out to
#: offer something incompatible makes the recorder re-subscribe with the QoS adapted to it.
NODE_SET_TOPICS: dict[str, tuple[str, str]] = {
    "/clock": ("rosgraph_msgs/msg/Clock", "volatile"),
    "odom": ("nav_msgs/msg/Odometry", "volatile"),
    "odom_true": ("nav_msgs/msg/Odometry", "volatile"),  # the simulator's state, with a sensor model
    "wrench_cmd": ("geometry_msgs/msg/WrenchStamped", "volatile"),
    "wrench_applied": ("geometry_msgs/msg/WrenchStamped", "volatile"),
    "reference": ("trajectory_msgs/msg/MultiDOFJointTrajectory", "transient_local"),
    "reference_path": ("nav_msgs/msg/Path", "transient_local"),
    "controller/internals": ("sensor_msgs/msg/JointState", "volatile"),
    "/diagnostics": ("diagnostic_msgs/msg/DiagnosticArray", "volatile"),
}
#: Never recorded by ``all_topics`` (rosbag2 -a records them; they are noise here).
EXCLUDED_BY_DEFAULT = ("/rosout", "/parameter_events")
#: s of wall time between two takes of every subscription's queue (the executor never wakes for a message)
TAKE_PERIOD_S = 0.01


def import_message_type(type_name: str) -> Any:
    """The rclpy message class for ``pkg/msg/Type``."""
    pkg, ns, name = normalize_type_name(type_name).split("/")
    try:
        module = importlib.import_module(f"{pkg}.{ns}")
        return getattr(module, name)
    except (ImportError, AttributeError) as exc:
        raise ValueError(f"message type {type_name} is not installed ({exc})") from exc


def qos_profile_from_rclpy(q: Any) -> QosProfile:
    """The rosbag2 view of an rclpy QoSProfile (policy names as rmw's *_to_str)."""
    from rclpy.qos import QoSDurabilityPolicy, QoSHistoryPolicy, QoSLivelinessPolicy, QoSReliabilityPolicy

    def name(enum: Any, value: Any) -> str:
        try:
            return enum(int(value)).name.lower()
        except ValueError:
            return "unknown"

    return QosProfile(
        history=name(QoSHistoryPolicy, q.history),
        depth=int(q.depth),
        reliability=name(QoSReliabilityPolicy, q.reliability),
        durability=name(QoSDurabilityPolicy, q.durability),
        deadline_ns=int(q.deadline.nanoseconds),
        lifespan_ns=int(q.lifespan.nanoseconds),
        liveliness=name(QoSLivelinessPolicy, q.liveliness),
        liveliness_lease_duration_ns=int(q.liveliness_lease_duration.nanoseconds),
        avoid_ros_namespace_conventions=bool(q.avoid_ros_namespace_conventions),
    )


@dataclass
class TopicStats:
    """Per-topic counters; gaps in publication sequence numbers reveal lost messages."""

    received: int = 0
    last_seq: int | None = None
    seq_gaps: int = 0  # messages missing between consecutive sequence numbers
    seq_resets: int = 0  # sequence went backwards (a second publisher or a restart)
    first_seq: int | None = None

    def update(self, seq: int | None) -> None:
        self.received += 1
        if not seq:
            return
        if self.first_seq is None:
            self.first_seq = seq
        if self.last_seq is not None:
            if seq > self.last_seq + 1:
                self.seq_gaps += seq - self.last_seq - 1
            elif seq <= self.last_seq:
                self.seq_resets += 1
        self.last_seq = seq


@dataclass
class RecorderConfig:
    """recorder_node's parameters: the values of RECORDER_NODE's fields (their one home)."""

    output: str
    topics: list[str]
    all_topics: bool
    overwrite: bool
    chunk_size: int
    flush_interval: float
    compression: str
    fsync: bool
    qos_depth: int
    qos_reliability: str
    qos_durability: str
    scenario_file: str
    scenario_set: list[str]
    vessel_file: str
    manifest_file: str
    discovery_period: float
    odom_reliability: str


def default_output_name() -> str:
    return time.strftime("iqv_%Y_%m_%d-%H_%M_%S.mcap")


def manifest_from_config(cfg: RecorderConfig) -> tuple[dict[str, Any] | None, str | None]:
    """(manifest, scenario YAML text) from a manifest file, the scenario file (with --set overrides)
    or a vessel file, in this order of preference."""
    if cfg.manifest_file:
        import json

        try:
            doc = json.loads(Path(cfg.manifest_file).read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise ValueError(f"manifest_file {cfg.manifest_file}: {exc}") from exc
        if not isinstance(doc, dict) or not isinstance(doc.get("manifest"), dict):
            raise ValueError(f"manifest_file {cfg.manifest_file}: expected a JSON object with a 'manifest' object")
        text = doc.get("scenario_yaml")
        return doc["manifest"], text if isinstance(text, str) else None
    if cfg.scenario_file:
        from iqv_metrics.bag.reader import build_manifest
        from iqv_metrics.scenario import load_scenario

        scenario = load_scenario(cfg.scenario_file, cfg.scenario_set)
        text = (
            f"# scenario: {cfg.scenario_file}"
            + (f" with --set {' '.join(cfg.scenario_set)}" if cfg.scenario_set else "")
            + " (validated, defaults filled)\n"
            + yaml.safe_dump(scenario.raw, sort_keys=False)
        )
        return build_manifest(scenario, cfg.scenario_file, {"scenario_set": list(cfg.scenario_set)}), text
    if cfg.vessel_file:
        from iqv_metrics.bag.reader import software_version
        from iqv_vessel_sim.vessel_setup import vessel_setup

        vessel = vessel_setup(cfg.vessel_file, where="vessel_file").design
        return {"format": "iqv_manifest/1", "vessel": vessel.to_dict(), "software": software_version()}, None
    return None, None


#: The command topic: more than one publisher on it means more than one commander.
COMMAND_TOPIC = "wrench_cmd"


class RecorderNode(Node):
    """Records the configured topics into one MCAP file (see the module doc).

    The node never stops itself: :meth:`spin_until` runs it until a stop
    signal arrives (or a write fails), :meth:`finish` then writes what is
    queued, the summary and the footer.
    """

    def __init__(self, **kwargs: Any) -> None:
        from iqv_vessel_sim.ros.node_support import set_up_or_destroy

        super().__init__("recorder", **kwargs)
        set_up_or_destroy(self, self._set_up)  # a node that refuses to start leaves nothing on the domain

    def _set_up(self) -> None:
        """Parameters, the output file and its manifest, the subscriptions and timers."""
        from rclpy.clock import Clock, ClockType

        from iqv_vessel_sim.ros.node_support import DIAGNOSTICS_QOS, declare_block

        p = declare_block(self, RECORDER_NODE)  # every parameter, checked by its field (bag.node_parameters)
        values: dict[str, Any] = {k: list(v) if isinstance(v, tuple) else v for k, v in p.items()}
        self.cfg = RecorderConfig(**values)
        manifest, scenario_text = manifest_from_config(self.cfg)
        self.output = self.cfg.output or default_output_name()
        self.writer = Rosbag2McapWriter(
            self.output,
            overwrite=bool(self.cfg.overwrite),
            chunk_size=int(self.cfg.chunk_size),
            flush_interval=float(self.cfg.flush_interval),
            compression=str(self.cfg.compression),
            fsync=bool(self.cfg.fsync),
            custom_data={"recorded_by": "iqv_metrics/recorder_node"},
        )
        try:
            if manifest is not None:
                self.writer.add_manifest(manifest, scenario_text)
                self.writer.flush()
            self.recorder = _Recorder(self, self.writer, self.cfg)
        except Exception:
            self.writer.finish()
            raise
        self.command_topic = self.resolve_topic_name(COMMAND_TOPIC)
        self.command_publishers: list[str] = []  # "node (gid)" of each publisher, while more than one
        self.command_conflicts = 0  # times a second commander appeared
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", DIAGNOSTICS_QOS)
        waiting = ", ".join(sorted(self.recorder.wanted)) or ("any other topic" if self.cfg.all_topics else "none")
        self.get_logger().info(
            f"recording to {Path(self.output).resolve()}: {len(self.recorder.subscriptions)} topics subscribed; "
            f"waiting for publishers on: {waiting}"
        )
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(TAKE_PERIOD_S, self.recorder.take_all, clock=steady)
        self.create_timer(min(0.25, float(self.cfg.flush_interval) / 2.0), self.recorder.on_idle, clock=steady)
        self.create_timer(float(self.cfg.discovery_period), self._on_discovery, clock=steady)
        self.create_timer(1.0, self.publish_diagnostics, clock=steady)

    # -- the command topic -----------------------------------------------------
    def _on_discovery(self) -> None:
        self.recorder.discover()
        self.check_command_publishers()

    def check_command_publishers(self) -> None:
        """Log an error (and report it in /diagnostics) while the command topic has several publishers."""
        try:
            infos = self.get_publishers_info_by_topic(self.command_topic)
        except Exception:  # graph queries can fail during shutdown
            return
        names = [f"{i.node_namespace.rstrip('/')}/{i.node_name} ({_gid(i.endpoint_gid)})" for i in infos]
        if len(names) > 1 and sorted(names) != sorted(self.command_publishers):
            self.command_conflicts += 1
            self.get_logger().error(
                f"{self.command_topic} has {len(names)} publishers: {', '.join(sorted(names))}; "
                "only one commander may steer the vessel"
            )
            self.command_publishers = names
            self.publish_diagnostics()
        elif len(names) <= 1 and self.command_publishers:
            self.get_logger().info(
                f"{self.command_topic} has one commander again" + (f": {names[0]}" if names else " (none now)")
            )
            self.command_publishers = []
            self.publish_diagnostics()

    # -- diagnostics and statistics ----------------------------------------------
    def run_stats(self) -> dict[str, Any]:
        stats: dict[str, Any] = {
            "messages": self.writer.message_count,
            "file": self.output,
            "command_publishers": len(self._command_infos()),
            "command_conflicts": self.command_conflicts,
        }
        for topic, st in sorted(self.recorder.stats.items()):
            stats[f"{topic}.received"] = st.received
            if st.seq_gaps and not st.seq_resets:
                stats[f"{topic}.missing"] = st.seq_gaps
        return stats

    def _command_infos(self) -> list[Any]:
        try:
            return list(self.get_publishers_info_by_topic(self.command_topic))
        except Exception:
            return []

    def publish_diagnostics(self) -> None:
        from iqv_vessel_sim.ros import conversions as conv

        if self.recorder.error is not None:
            level, message = conv.DIAG_ERROR, f"write failed: {self.recorder.error}"
        elif self.command_publishers:
            level = conv.DIAG_ERROR
            message = f"{len(self.command_publishers)} publishers on {self.command_topic}: " + ", ".join(
                sorted(self.command_publishers)
            )
        else:
            level, message = conv.DIAG_OK, "recording"
        try:
            self.pub_diag.publish(
                conv.make_diagnostics(
                    self.get_clock().now().nanoseconds,
                    self.get_fully_qualified_name(),
                    "recorder",
                    level,
                    message,
                    self.run_stats(),
                )
            )
        except Exception:  # the context is shutting down
            pass

    # -- running and finishing -----------------------------------------------------
    def spin_until(self, stop_reasons: list[str]) -> None:
        """Spin until a stop signal is collected, rclpy shuts down or a write fails."""
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        executor = SingleThreadedExecutor(context=self.context)
        executor.add_node(self)
        try:
            while not stop_reasons and self.recorder.error is None and rclpy.ok(context=self.context):
                executor.spin_once(timeout_sec=0.1)
        finally:
            executor.remove_node(self)
            executor.shutdown(timeout_sec=0.5)

    def finish(self, reason: str) -> None:
        """Write what is queued, then the summary and the footer (raises the first write error)."""
        if self.recorder.error is None:
            self.recorder.drain()  # what is already queued when the signal came
        if self.recorder.error is not None:
            raise self.recorder.error
        self.writer.finish()
        self.get_logger().info(
            f"finished {self.output} ({reason}): {self.writer.message_count} messages; {self.recorder.summary()}"
        )

    def abandon(self) -> None:
        """Close the file after an error (what was written stays readable)."""
        try:
            self.writer.finish()
        except RecordingError as exc:
            self.get_logger().error(str(exc))


def _never_called(_data: bytes, _info: dict[str, Any]) -> None:
    """The subscriptions' callback: never called (their group is taken by hand, _Recorder.take_all)."""


def _gid(gid: Any) -> str:
    """An endpoint GID as short hex (its first 8 bytes identify the participant)."""
    try:
        return bytes(gid).hex()[:16]
    except (TypeError, ValueError):
        return str(gid)


def main(args: list[str] | None = None) -> int:
    """Console entry point (``ros2 run iqv_metrics recorder_node``); returns the exit code."""
    import rclpy

    from iqv_vessel_sim.ros.node_support import (
        check_no_unknown_parameters,
        ignore_further_stop_signals,
        init_collecting_stop_signals,
        try_shutdown_quietly,
    )

    stop_reasons = init_collecting_stop_signals(args)
    log = rclpy.logging.get_logger("recorder")
    node: RecorderNode | None = None
    status = 0
    try:
        node = RecorderNode()
        check_no_unknown_parameters(node)
        node.spin_until(stop_reasons)
        node.finish(stop_reasons[0] if stop_reasons else "shutdown")
    except (RecordingError, ValueError) as exc:
        status = 1
        log.error(f"cannot record: {exc}" if node is None else str(exc))
        if node is not None:
            node.abandon()
    finally:
        ignore_further_stop_signals()  # the file is closed (or abandoned): nothing left for a signal to stop
        if node is not None:
            node.destroy_node()
        try_shutdown_quietly()
    return status


class _Recorder:
    """Subscriptions and the write path (kept apart from main for readability).

    Node-set topics are subscribed at once with the QoS their publishers offer
    (NODE_SET_TOPICS). Any other topic is subscribed when its publishers are
    discovered, with the QoS adapted to their offers as rosbag2 does: reliable
    if every publisher is reliable, transient-local if every publisher is (so
    a recorder that matches late still gets their history), else best-effort /
    volatile, which match any publisher. ``qos_reliability`` and
    ``qos_durability`` force either policy for every topic.
    """

    def __init__(self, node: Any, writer: Rosbag2McapWriter, cfg: RecorderConfig) -> None:
        from iqv_vessel_sim.ros.node_support import TakenByHand

        self.node = node
        self.writer = writer
        self.cfg = cfg
        self.error: RecordingError | None = None
        self.subscriptions: dict[str, Any] = {}
        self.sub_types: dict[str, str] = {}
        self.channels: dict[str, int] = {}
        self.stats: dict[str, TopicStats] = {}
        self.incompatible: set[str] = set()
        self.by_hand = TakenByHand()  # the subscriptions' group: take_all takes their messages
        #: topics wanted but not yet subscribed: resolved name -> expected type (None: any)
        self.wanted: dict[str, str | None] = {}
        known_topics = {self._resolve(k): v for k, v in NODE_SET_TOPICS.items()}
        odom = self._resolve("odom")
        for t in cfg.topics or list(NODE_SET_TOPICS):
            full = self._resolve(t)
            known = known_topics.get(full)
            if known is not None and full == odom and cfg.odom_reliability == "best_effort":
                self._subscribe(full, known[0], self._qos("best_effort", "volatile"))
            elif known is not None:
                self._subscribe(full, known[0], self._qos("reliable", known[1]))
            else:
                self.wanted[full] = None
        self.discover()

    def _resolve(self, topic: str) -> str:
        return self.node.resolve_topic_name(topic)

    def _qos(self, reliability: str, durability: str) -> Any:
        from rclpy.qos import QoSDurabilityPolicy, QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy

        rel = reliability if self.cfg.qos_reliability == "auto" else self.cfg.qos_reliability
        dur = durability if self.cfg.qos_durability == "auto" else self.cfg.qos_durability
        return QoSProfile(
            history=QoSHistoryPolicy.KEEP_LAST,
            depth=int(self.cfg.qos_depth),
            reliability=QoSReliabilityPolicy.RELIABLE if rel == "reliable" else QoSReliabilityPolicy.BEST_EFFORT,
            durability=(
                QoSDurabilityPolicy.TRANSIENT_LOCAL if dur == "transient_local" else QoSDurabilityPolicy.VOLATILE
            ),
        )

    def _adapted_qos(self, topic: str) -> Any:
        from rclpy.qos import QoSDurabilityPolicy, QoSReliabilityPolicy

        offers = [ep.qos_profile for ep in self.node.get_publishers_info_by_topic(topic)]
        reliable = bool(offers) and all(q.reliability == QoSReliabilityPolicy.RELIABLE for q in offers)
        latched = bool(offers) and all(q.durability == QoSDurabilityPolicy.TRANSIENT_LOCAL for q in offers)
        return self._qos("reliable" if reliable else "best_effort", "transient_local" if latched else "volatile")

    def _subscribe(self, full: str, type_name: str, qos: Any) -> None:
        from rclpy.event_handler import SubscriptionEventCallbacks

        msg_type = import_message_type(type_name)
        type_name = normalize_type_name(type_name)
        self.stats.setdefault(full, TopicStats())
        # Taken by hand (take_all, every TAKE_PERIOD_S), never by the executor: a wake-up per message
        # was a wait-set round of Python each, five or six a lockstep step. No QoS-event handlers
        # either (one in the wait set for a subscription that is not wakes the executor in a busy
        # loop): an incompatible offer shows as a publisher the subscription has not matched (discover).
        events = SubscriptionEventCallbacks(use_default_callbacks=False)
        sub = self.node.create_subscription(
            msg_type, full, _never_called, qos, raw=True, event_callbacks=events, callback_group=self.by_hand
        )
        self.subscriptions[full] = sub
        self.sub_types[full] = type_name
        self.wanted.pop(full, None)
        self.node.get_logger().info(
            f"subscribed to {full} [{type_name}] ({qos.reliability.name.lower()}, "
            f"{qos.durability.name.lower()}, depth {qos.depth})"
        )

    def discover(self) -> None:
        """Subscribe to wanted topics (and, with all_topics, any topic) that now have publishers;
        re-subscribe, adapted to the offers, where a publisher's QoS was incompatible."""
        self._find_unmatched()
        for topic in sorted(self.incompatible):
            self.incompatible.discard(topic)
            sub = self.subscriptions.get(topic)
            if sub is None:
                continue
            if self.error is None:  # keep what is already queued
                self._take_queued(sub, topic, self.sub_types[topic], self.stats[topic], 10**9)
            qos = self._adapted_qos(topic)
            if (qos.reliability, qos.durability) == (sub.qos_profile.reliability, sub.qos_profile.durability):
                continue  # adapting would not help (publishers with mixed QoS): keep what matches
            self.node.get_logger().warn(
                f"{topic}: a publisher's QoS is incompatible with the subscription; re-subscribing "
                f"{qos.reliability.name.lower()}/{qos.durability.name.lower()}"
            )
            type_name = self.sub_types[topic]
            self.node.destroy_subscription(sub)
            del self.subscriptions[topic]
            self._subscribe(topic, type_name, qos)
        if not self.wanted and not self.cfg.all_topics:
            return
        for name, types in self.node.get_topic_names_and_types():
            if name in self.subscriptions or not types:
                continue
            if name not in self.wanted and not (self.cfg.all_topics and name not in EXCLUDED_BY_DEFAULT):
                continue
            if not self.node.get_publishers_info_by_topic(name):
                continue  # a subscriber only: wait for a publisher to learn its QoS
            try:
                self._subscribe(name, types[0], self._adapted_qos(name))
            except ValueError as exc:
                self.node.get_logger().warn(f"not recording {name}: {exc}", throttle_duration_sec=30.0)

    def _on_message(self, topic: str, type_name: str, stats: TopicStats, data: bytes, info: dict[str, Any]) -> None:
        if self.error is not None:
            return
        try:
            channel = self.channels.get(topic)
            if channel is None:
                channel = self._register(topic, type_name)
            recv = info.get("received_timestamp") or time.time_ns()
            seq = info.get("publication_sequence_number")
            self.writer.write(channel, data, recv, info.get("source_timestamp") or recv, seq or 0)
            stats.update(seq)
        except RecordingError as exc:
            self.error = exc

    def _register(self, topic: str, type_name: str) -> int:
        qos: list[QosProfile] = []
        type_hash: str | None = None
        try:
            for ep in self.node.get_publishers_info_by_topic(topic):
                qos.append(qos_profile_from_rclpy(ep.qos_profile))
                h = str(ep.topic_type_hash)
                if h.startswith("RIHS01_"):
                    type_hash = h
        except Exception as exc:  # graph queries can fail during shutdown
            self.node.get_logger().warn(f"{topic}: publisher QoS unknown ({exc})")
        channel = self.writer.add_topic(topic, type_name, offered_qos_profiles=qos, type_hash=type_hash)
        self.channels[topic] = channel
        return channel

    def _find_unmatched(self) -> None:
        """Topics with a publisher in the graph that the subscription has not matched: an incompatible offer
        (or one discovered a moment before its match; adapting then changes nothing and is skipped)."""
        for topic, sub in self.subscriptions.items():
            try:
                if self.node.count_publishers(topic) > sub.get_publisher_count():
                    self.incompatible.add(topic)
            except Exception:  # graph queries can fail during shutdown
                return

    def take_all(self) -> None:
        """Every subscription's queue (each up to its depth a call, so that a flood cannot hold the node)."""
        for topic, sub in list(self.subscriptions.items()):
            if self.error is not None:
                return
            self._take_queued(sub, topic, self.sub_types[topic], self.stats[topic], int(self.cfg.qos_depth))

    def on_idle(self) -> None:
        if self.error is not None:
            return
        try:
            self.writer.poll()
        except RecordingError as exc:
            self.error = exc

    def _take_queued(self, sub: Any, topic: str, type_name: str, stats: TopicStats, limit: int) -> int:
        n = 0
        while n < limit and self.error is None:
            try:
                with sub.handle:
                    taken = sub.handle.take_message(sub.msg_type, True)
            except Exception:  # the subscription is being destroyed
                break
            if taken is None:
                break
            self._on_message(topic, type_name, stats, taken[0], taken[1])
            n += 1
        return n

    def drain(self) -> None:
        """Take every message already queued in the subscriptions (after a stop request)."""
        for topic, sub in self.subscriptions.items():
            self._take_queued(sub, topic, self.sub_types[topic], self.stats[topic], 10**9)

    def summary(self) -> str:
        parts = []
        for topic, s in sorted(self.stats.items()):
            if not s.received and topic not in self.channels:
                continue
            if s.seq_resets:  # numbers from several publishers interleave: gaps mean nothing
                extra = ""
            else:
                extra = f", {s.seq_gaps} missing by sequence number" if s.seq_gaps else ""
            parts.append(f"{topic}: {s.received}{extra}")
        return "; ".join(parts) if parts else "no messages"


if __name__ == "__main__":
    sys.exit(main())
