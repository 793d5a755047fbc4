"""replay_node: republishes a recording's messages with their original timing.

    ros2 run iqv_metrics replay_node --ros-args -p recording:=run.mcap \
        -p rate:=2.0 -p "topics:=[/odom, /reference, /clock]"

Messages go out serialized, as recorded, in log-time order; message i is
published at  start + (log_time_i - log_time_first) / rate  (wall clock).
With ``timing: publish_time`` the publishers' source timestamps are used
instead of the receive times: the order and pace in which the messages were
sent. That is the faithful choice for a lockstep run, whose receive times
bunch up whenever the recorder fell behind for a moment.

- ``rate``: the rate factor (2.0 = twice as fast);
- ``start_offset``: skip the first seconds of the recording;
- ``loop``: start over at the end;
- ``topics`` / ``exclude_topics``: topic selection (default: every topic);
- ``remap``: ``["/from:=/to", ...]`` renames topics on the way out (quote the
  items on the command line: ``-p "remap:=['/odom:=/replay/odom']"``);
- ``clock``: ``auto`` (default) republishes the recorded ``/clock`` if the
  recording has one, else publishes ``/clock`` from the log times
  (``clock_rate`` Hz, and just before every message, like
  ``ros2 bag play --clock``); ``recorded``, ``log_time`` or ``none`` force a
  choice. Nodes with ``use_sim_time`` then follow the recording's time;
- ``wait_for_topics`` / ``wait_timeout``: before starting, wait until these
  (output) topics have a subscriber;
- ``start_delay``: wall seconds to wait before the first message (discovery);
- ``publish_tf`` (default true): each replayed ``odom`` message's pose also
  goes out on ``/tf`` (world -> body frame, as the simulator publishes it) when
  tf2_msgs is installed and the recording has no ``/tf`` of its own;
- ``lockstep_reply`` (e.g. ``/wrench_cmd``): after each message on
  ``lockstep_trigger`` (default ``/odom``) wait, at most ``lockstep_timeout``
  s, until a message on the reply topic is stamped at least as late as the
  trigger, then go on with the original spacing. This is the simulator's
  lockstep applied to a replay: an open-loop re-run of a controller against
  recorded odometry then sees every sample however loaded the machine is.
  Waiting starts with the first reply (a controller still waiting for its
  reference does not answer the start-up handshake).

Publishers offer the recorded QoS (reliability and durability of the
recorded publishers, as rosbag2's adapt_offer_to_recorded_offers) with
keep-last ``qos_depth``. The node exits (status 0) when the recording has been
played, unless ``loop``; 1 when the recording cannot be read or a parameter
is invalid (parameters are declared with ranges and choices, as every node's;
one the node does not have is refused); SIGINT/SIGTERM stop it cleanly.
"""

from __future__ import annotations

import struct
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.serialization import deserialize_message

from iqv_metrics.bag.node_parameters import CLOCK_MODES, REPLAY_NODE, TIMINGS
from iqv_metrics.bag.reader import RawMessage, Recording, RecordingReadError, read_recording
from iqv_metrics.bag.recorder_node import import_message_type
from iqv_vessel_sim.ros.viz import TF_TOPIC, OdomTfPublisher
from iqv_vessel_sim.validation import parse_yaml

CLOCK_TOPIC = "/clock"
ODOMETRY_TYPE = "nav_msgs/msg/Odometry"


@dataclass(frozen=True)
class ReplayPlan:
    """What to publish, when (relative wall seconds), on which output topic."""

    events: list[tuple[float, str, RawMessage]]  # (offset s, output topic, message), sorted
    topics: dict[str, tuple[str, str]]  # output topic -> (recorded topic, type)
    clock_mode: str  # "recorded" | "log_time" | "none" (resolved)
    log_start_ns: int


def parse_remaps(items: Sequence[str]) -> dict[str, str]:
    out: dict[str, str] = {}
    for item in items:
        if ":=" not in item:
            raise ValueError(f"remap: expected 'from:=to', got {item!r}")
        a, b = (x.strip() for x in item.split(":=", 1))
        if not a or not b:
            raise ValueError(f"remap: expected 'from:=to', got {item!r}")
        out[a] = b
    return out


def make_plan(
    rec: Recording,
    *,
    rate: float,
    start_offset: float,
    topics: Sequence[str],
    exclude: Sequence[str],
    remap: dict[str, str],
    clock: str,
    timing: str = "log_time",
) -> ReplayPlan:
    """The replay schedule of a recording (pure: testable without ROS)."""
    if timing not in TIMINGS:
        raise ValueError(f"timing: expected one of {', '.join(TIMINGS)}, got {timing!r}")
    when = (lambda m: m.log_time) if timing == "log_time" else (lambda m: m.publish_time)
    if not rate > 0:
        raise ValueError(f"rate: expected a factor > 0, got {rate}")
    if start_offset < 0:
        raise ValueError(f"start_offset: expected >= 0 s, got {start_offset}")
    if clock not in CLOCK_MODES:
        raise ValueError(f"clock: expected one of {', '.join(CLOCK_MODES)}, got {clock!r}")
    types = rec.topic_types()
    unknown = [t for t in topics if t not in types]
    if unknown:
        raise ValueError(f"topics: {', '.join(unknown)} not in the recording (it has {', '.join(sorted(types))})")
    selected = [t for t in (topics or sorted(types)) if t not in set(exclude)]
    has_clock = CLOCK_TOPIC in selected
    if clock == "auto":
        clock = "none" if CLOCK_TOPIC in exclude else ("recorded" if CLOCK_TOPIC in types else "log_time")
    if clock == "recorded" and CLOCK_TOPIC not in types:
        raise ValueError("clock: recorded, but the recording has no /clock")
    if clock == "recorded" and not has_clock and CLOCK_TOPIC in types:
        selected.append(CLOCK_TOPIC)
    if clock in ("log_time", "none") and has_clock:
        selected.remove(CLOCK_TOPIC)  # do not mix a synthesized clock with the recorded one
    if not rec.messages:
        raise ValueError(f"{rec.path}: the recording holds no messages")
    msgs = sorted((m for m in rec.messages if m.topic in set(selected)), key=when)
    log_start = min(when(m) for m in rec.messages) + int(round(start_offset * 1e9))
    events = [
        ((when(m) - log_start) / 1e9 / rate, remap.get(m.topic, m.topic), m) for m in msgs if when(m) >= log_start
    ]
    out_topics = {remap.get(t, t): (t, types[t]) for t in selected}
    return ReplayPlan(events, out_topics, clock, log_start)


def offered_qos(rec: Recording, topic: str, depth: int) -> Any:
    """QoS for republishing ``topic``: the recorded publishers' reliability/durability."""
    from rclpy.qos import QoSDurabilityPolicy, QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy

    profiles: list[dict[str, Any]] = []
    for ch in rec.channels.values():
        if ch.topic == topic:
            try:  # the configuration files' loader: a hostile recording's metadata is bounded too
                loaded = parse_yaml(
                    ch.metadata.get("offered_qos_profiles", "") or "[]", f"{topic}: offered_qos_profiles"
                )
            except ValueError:
                loaded = []
            if isinstance(loaded, list):
                profiles = [p for p in loaded if isinstance(p, dict)]
    reliable = all(p.get("reliability") == "reliable" for p in profiles) if profiles else True
    transient = bool(profiles) and all(p.get("durability") == "transient_local" for p in profiles)
    return QoSProfile(
        history=QoSHistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=QoSReliabilityPolicy.RELIABLE if reliable else QoSReliabilityPolicy.BEST_EFFORT,
        durability=QoSDurabilityPolicy.TRANSIENT_LOCAL if transient else QoSDurabilityPolicy.VOLATILE,
    )


class ReplayNode(Node):
    """Publishes a recording's messages on their original schedule (see the module doc).

    The constructor reads the recording, plans the replay and creates the
    publishers (ValueError / RecordingReadError on bad input); :meth:`play`
    runs it until the end (or each pass, with ``loop``) or a stop signal.
    """

    def __init__(self, **kwargs: Any) -> None:
        from iqv_vessel_sim.ros.node_support import set_up_or_destroy

        super().__init__("replay", **kwargs)
        set_up_or_destroy(self, self._set_up)  # a node that refuses to start leaves nothing on the domain

    def _set_up(self) -> None:
        """Parameters, the recording and its plan, the publishers."""
        from rclpy.qos import QoSProfile, QoSReliabilityPolicy
        from rosgraph_msgs.msg import Clock

        from iqv_vessel_sim.ros.node_support import declare_block

        p = declare_block(self, REPLAY_NODE)  # every parameter, checked by its field (bag.node_parameters)
        self.path = str(p["recording"])
        self.rate = float(p["rate"])
        start_offset = float(p["start_offset"])
        self.loop = bool(p["loop"])
        topics, exclude = list(p["topics"]), list(p["exclude_topics"])
        remap = parse_remaps(list(p["remap"]))
        clock, timing, clock_rate = str(p["clock"]), str(p["timing"]), float(p["clock_rate"])
        qos_depth = int(p["qos_depth"])
        self.wait_topics = list(p["wait_for_topics"])
        self.wait_timeout = float(p["wait_timeout"])
        self.start_delay = float(p["start_delay"])
        publish_tf = bool(p["publish_tf"])
        self.lockstep_reply = str(p["lockstep_reply"])
        self.lockstep_trigger = str(p["lockstep_trigger"])
        self.lockstep_timeout = float(p["lockstep_timeout"])
        lockstep_type = str(p["lockstep_reply_type"])
        if not self.path:
            raise ValueError("recording: the path of the MCAP file to replay is required")
        log = self.get_logger()
        rec = read_recording(self.path)
        for problem in rec.problems:
            log.warn(f"{self.path}: {problem}")
        self.plan = make_plan(
            rec,
            rate=self.rate,
            start_offset=start_offset,
            topics=topics,
            exclude=exclude,
            remap=remap,
            clock=clock,
            timing=timing,
        )
        self.pubs: dict[str, Any] = {}
        for out, (recorded, type_name) in self.plan.topics.items():
            self.pubs[out] = self.create_publisher(
                import_message_type(type_name), out, offered_qos(rec, recorded, qos_depth)
            )
        # /tf from the replayed odometry (a recording of the node set holds no /tf of its own)
        self.tf_topics = {o for o, (_, t) in self.plan.topics.items() if t == ODOMETRY_TYPE and o.endswith("odom")}
        tf_on = publish_tf and bool(self.tf_topics) and TF_TOPIC not in self.plan.topics
        self.tf = OdomTfPublisher(self, tf_on, max_rate=0.0)  # one per replayed message, at the replay's pace
        self.newest_reply = -1  # stamp (ns) of the newest reply
        if self.lockstep_reply:
            if self.lockstep_trigger not in self.plan.topics:
                raise ValueError(f"lockstep_trigger: {self.lockstep_trigger} is not among the replayed topics")
            reply_type = rec.topic_types().get(self.lockstep_reply) or lockstep_type
            self.create_subscription(
                import_message_type(reply_type),
                self.lockstep_reply,
                self._on_reply,
                QoSProfile(depth=100, reliability=QoSReliabilityPolicy.RELIABLE),
                raw=True,
            )
        self.clock_pub = None
        if self.plan.clock_mode == "log_time":
            self.clock_pub = self.create_publisher(
                Clock, CLOCK_TOPIC, QoSProfile(depth=1, reliability=QoSReliabilityPolicy.RELIABLE)
            )
        self.clock_msg = Clock()
        self.clock_period = 1.0 / clock_rate
        self.published = 0
        log.info(
            f"replaying {len(self.plan.events)} messages on {len(self.pubs)} topics from {self.path} at "
            f"rate {self.rate:g} (clock: {self.plan.clock_mode})"
        )

    def _on_reply(self, data: bytes) -> None:
        self.newest_reply = max(self.newest_reply, header_stamp_ns(data))

    def _spin_once(self, timeout: float) -> None:
        import rclpy

        rclpy.spin_once(self, timeout_sec=timeout)

    def wait_for_start(self, stop: list[str]) -> None:
        """Wait for the subscribers of wait_for_topics (ValueError after wait_timeout), then start_delay."""
        deadline = time.monotonic() + self.wait_timeout
        for t in self.wait_topics:
            while not stop and self.count_subscribers(t) == 0:
                if time.monotonic() > deadline:
                    raise ValueError(f"wait_for_topics: no subscriber on {t} after {self.wait_timeout:g} s")
                self._spin_once(0.02)
        end = time.monotonic() + self.start_delay
        while not stop and time.monotonic() < end:
            self._spin_once(min(0.05, max(0.0, end - time.monotonic())))

    def play(self, stop: list[str]) -> None:
        """Publish every planned message at its time (again and again with loop) until stopped."""
        while not stop:
            self._play_once(stop)
            if not self.loop:
                break
        self.get_logger().info(
            f"replay {'stopped by ' + stop[0] if stop else 'finished'}: {self.published} messages published"
        )
        # let reliable subscribers fetch the last samples before the publishers go away
        end = time.monotonic() + 0.3
        while time.monotonic() < end:
            self._spin_once(0.05)

    def _play_once(self, stop: list[str]) -> None:
        start = time.monotonic()
        next_clock = 0.0
        for offset, topic, m in self.plan.events:
            if stop:
                return
            target = start + offset
            while not stop:
                now = time.monotonic()
                if self.clock_pub is not None and now - start >= next_clock and now < target:
                    self._publish_clock(int((now - start) * self.rate * 1e9))
                    next_clock = now - start + self.clock_period
                if now >= target:
                    break
                wait = target - now
                if self.clock_pub is not None:
                    wait = min(wait, max(0.0, start + next_clock - now))
                if wait > 0.002:
                    self._spin_once(min(wait - 0.001, 0.05))
                elif wait > 0:
                    time.sleep(wait)
            if stop:
                return
            if self.clock_pub is not None:
                self._publish_clock(int(offset * self.rate * 1e9))
            self.pubs[topic].publish(m.data)
            self.published += 1
            if topic in self.tf_topics and self.tf.active:
                self.tf.publish(deserialize_message(m.data, Odometry))
            if self.lockstep_reply and topic == self.lockstep_trigger and self.newest_reply >= 0:
                start += self._wait_for_reply(header_stamp_ns(m.data), stop)  # keep the original spacing after it

    def _publish_clock(self, offset_ns: int) -> None:
        _set_clock(self.clock_msg, self.plan.log_start_ns + offset_ns)
        assert self.clock_pub is not None
        self.clock_pub.publish(self.clock_msg)

    def _wait_for_reply(self, stamp: int, stop: list[str]) -> float:
        """Spin until a reply stamped >= ``stamp`` arrives or lockstep_timeout passes; the wall s waited."""
        t_wait = time.monotonic()
        while not stop and self.newest_reply < stamp and time.monotonic() - t_wait < self.lockstep_timeout:
            self._spin_once(0.01)
        if self.newest_reply < stamp and not stop:
            self.get_logger().warn(
                f"no reply on {self.lockstep_reply} to the message stamped {stamp * 1e-9:.6f} s within "
                f"{self.lockstep_timeout:g} s",
                throttle_duration_sec=5.0,
            )
        return time.monotonic() - t_wait

    def run_stats(self) -> dict[str, Any]:
        return {"published": self.published, "events": len(self.plan.events)}


def main(args: list[str] | None = None) -> int:
    """Console entry point (``ros2 run iqv_metrics replay_node``); returns the exit code."""
    import rclpy

    from iqv_vessel_sim.ros.node_support import (
        check_no_unknown_parameters,
        ignore_further_stop_signals,
        init_collecting_stop_signals,
        try_shutdown_quietly,
    )

    stop = init_collecting_stop_signals(args)
    log = rclpy.logging.get_logger("replay")
    node: ReplayNode | None = None
    status = 0
    try:
        node = ReplayNode()
        check_no_unknown_parameters(node)
        node.wait_for_start(stop)
        node.play(stop)
    except (ValueError, RecordingReadError) as exc:
        status = 1
        (node.get_logger() if node is not None else log).error(str(exc))
    finally:
        ignore_further_stop_signals()  # the play is over: nothing left for a signal to stop
        if node is not None:
            node.destroy_node()
        try_shutdown_quietly()
    return status


def header_stamp_ns(data: bytes) -> int:
    """header.stamp (ns) of a serialized message whose first field is a std_msgs/Header (CDR)."""
    if len(data) < 12:
        return -1
    fmt = "<iI" if data[1] & 1 else ">iI"  # encapsulation CDR_LE (0x0001) or CDR_BE (0x0000)
    sec, nsec = struct.unpack_from(fmt, data, 4)
    return sec * 1_000_000_000 + nsec


def _set_clock(msg: Any, ns: int) -> None:
    msg.clock.sec, msg.clock.nanosec = divmod(max(0, int(ns)), 1_000_000_000)


if __name__ == "__main__":
    sys.exit(main())
