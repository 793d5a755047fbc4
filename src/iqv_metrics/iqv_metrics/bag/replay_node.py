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
is invalid; SIGINT/SIGTERM stop it cleanly.
"""
from __future__ import annotations

import struct
import sys
import time
from dataclasses import dataclass
from typing import Any, Sequence

import yaml

from iqv_metrics.bag.recorder_node import import_message_type
from iqv_metrics.bag.reader import RawMessage, Recording, RecordingReadError, read_recording

CLOCK_TOPIC = "/clock"
CLOCK_MODES = ("auto", "recorded", "log_time", "none")
TIMINGS = ("log_time", "publish_time")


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


def make_plan(rec: Recording, *, rate: float, start_offset: float, topics: Sequence[str],
              exclude: Sequence[str], remap: dict[str, str], clock: str, timing: str = "log_time") -> ReplayPlan:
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
    events = [((when(m) - log_start) / 1e9 / rate, remap.get(m.topic, m.topic), m)
              for m in msgs if when(m) >= log_start]
    out_topics = {remap.get(t, t): (t, types[t]) for t in selected}
    return ReplayPlan(events, out_topics, clock, log_start)


def offered_qos(rec: Recording, topic: str, depth: int) -> Any:
    """QoS for republishing ``topic``: the recorded publishers' reliability/durability."""
    from rclpy.qos import QoSDurabilityPolicy, QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy

    profiles: list[dict[str, Any]] = []
    for ch in rec.channels.values():
        if ch.topic == topic:
            try:
                loaded = yaml.safe_load(ch.metadata.get("offered_qos_profiles", "") or "[]")
            except yaml.YAMLError:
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


def main(args: list[str] | None = None) -> int:
    import rclpy
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.qos import QoSProfile, QoSReliabilityPolicy
    from rcl_interfaces.msg import ParameterDescriptor
    from rosgraph_msgs.msg import Clock
    from iqv_vessel_sim.ros.node_support import init_collecting_stop_signals

    stop = init_collecting_stop_signals(args)
    node = Node("replay")
    log = node.get_logger()
    status = 0
    try:
        def declare(name: str, default: Any, description: str) -> Any:
            d = ParameterDescriptor(description=description)
            if default is None:
                return node.declare_parameter(name, Parameter.Type.STRING_ARRAY, d).value or []
            return node.declare_parameter(name, default, d).value

        path = declare("recording", "", "MCAP file to replay (required)")
        rate = float(declare("rate", 1.0, "rate factor (> 0): 2.0 plays twice as fast"))
        start_offset = float(declare("start_offset", 0.0, "s (>= 0) of the recording to skip at the start"))
        loop = bool(declare("loop", False, "start over when the end is reached"))
        topics = list(declare("topics", None, "recorded topics to replay (default: all)"))
        exclude = list(declare("exclude_topics", None, "recorded topics not to replay"))
        remap = parse_remaps(list(declare("remap", None, "output renames, e.g. ['/odom:=/replay/odom']")))
        clock = str(declare("clock", "auto", "auto | recorded | log_time | none (see module doc)"))
        timing = str(declare("timing", "log_time", "log_time (receive times, as rosbag2) | publish_time "
                             "(the publishers' source timestamps)"))
        clock_rate = float(declare("clock_rate", 100.0, "Hz (> 0) of /clock when clock is log_time"))
        qos_depth = int(declare("qos_depth", 1000, "keep-last depth of the publishers (1..100000)"))
        wait_topics = list(declare("wait_for_topics", None, "output topics that need a subscriber before playing"))
        wait_timeout = float(declare("wait_timeout", 10.0, "s (> 0) to wait for wait_for_topics"))
        start_delay = float(declare("start_delay", 0.5, "wall s (>= 0) before the first message (discovery)"))
        lockstep_reply = str(declare("lockstep_reply", "", "topic whose reply each trigger waits for ('' = off)"))
        lockstep_trigger = str(declare("lockstep_trigger", "/odom", "output topic whose messages wait for a reply"))
        lockstep_timeout = float(declare("lockstep_timeout", 2.0, "s (> 0) to wait for a reply"))
        lockstep_type = str(declare("lockstep_reply_type", "geometry_msgs/msg/WrenchStamped",
                                    "message type of lockstep_reply when the recording has no such topic"))
        if not path:
            raise ValueError("recording: the path of the MCAP file to replay is required")
        if not clock_rate > 0:
            raise ValueError(f"clock_rate: expected > 0 Hz, got {clock_rate}")
        if not 1 <= qos_depth <= 100000:
            raise ValueError(f"qos_depth: expected 1..100000, got {qos_depth}")
        if start_delay < 0 or not wait_timeout > 0:
            raise ValueError("start_delay must be >= 0 s and wait_timeout > 0 s")
        rec = read_recording(path)
        for p in rec.problems:
            log.warn(f"{path}: {p}")
        plan = make_plan(rec, rate=rate, start_offset=start_offset, topics=topics, exclude=exclude,
                         remap=remap, clock=clock, timing=timing)
        pubs: dict[str, Any] = {}
        for out, (recorded, type_name) in plan.topics.items():
            pubs[out] = node.create_publisher(import_message_type(type_name), out, offered_qos(rec, recorded, qos_depth))
        replies: list[int] = [-1]  # newest reply stamp (ns)
        if lockstep_reply:
            if not lockstep_timeout > 0:
                raise ValueError(f"lockstep_timeout: expected > 0 s, got {lockstep_timeout}")
            if lockstep_trigger not in plan.topics:
                raise ValueError(f"lockstep_trigger: {lockstep_trigger} is not among the replayed topics")
            reply_type = rec.topic_types().get(lockstep_reply) or lockstep_type

            def on_reply(data: bytes) -> None:
                replies[0] = max(replies[0], header_stamp_ns(data))

            node.create_subscription(import_message_type(reply_type), lockstep_reply, on_reply,
                                     QoSProfile(depth=100, reliability=QoSReliabilityPolicy.RELIABLE), raw=True)
        clock_pub = None
        if plan.clock_mode == "log_time":
            clock_pub = node.create_publisher(Clock, CLOCK_TOPIC, QoSProfile(depth=1, reliability=QoSReliabilityPolicy.RELIABLE))
        log.info(f"replaying {len(plan.events)} messages on {len(pubs)} topics from {path} at rate {rate:g} "
                 f"(clock: {plan.clock_mode})")

        deadline = time.monotonic() + wait_timeout
        for t in wait_topics:
            while not stop and node.count_subscribers(t) == 0:
                if time.monotonic() > deadline:
                    raise ValueError(f"wait_for_topics: no subscriber on {t} after {wait_timeout:g} s")
                rclpy.spin_once(node, timeout_sec=0.02)
        end = time.monotonic() + start_delay
        while not stop and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=min(0.05, max(0.0, end - time.monotonic())))

        clock_msg = Clock()
        clock_period = 1.0 / clock_rate
        published = 0
        while not stop:
            start = time.monotonic()
            next_clock = 0.0
            for offset, topic, m in plan.events:
                if stop:
                    break
                target = start + offset
                while not stop:
                    now = time.monotonic()
                    if clock_pub is not None and now - start >= next_clock and now < target:
                        _set_clock(clock_msg, plan.log_start_ns + int((now - start) * rate * 1e9))
                        clock_pub.publish(clock_msg)
                        next_clock = now - start + clock_period
                    if now >= target:
                        break
                    wait = target - now
                    if clock_pub is not None:
                        wait = min(wait, max(0.0, start + next_clock - now))
                    if wait > 0.002:
                        rclpy.spin_once(node, timeout_sec=min(wait - 0.001, 0.05))
                    elif wait > 0:
                        time.sleep(wait)
                if stop:
                    break
                if clock_pub is not None:
                    _set_clock(clock_msg, plan.log_start_ns + int(offset * rate * 1e9))
                    clock_pub.publish(clock_msg)
                pubs[topic].publish(m.data)
                published += 1
                if lockstep_reply and topic == lockstep_trigger and replies[0] >= 0:
                    stamp = header_stamp_ns(m.data)
                    t_wait = time.monotonic()
                    while not stop and replies[0] < stamp and time.monotonic() - t_wait < lockstep_timeout:
                        rclpy.spin_once(node, timeout_sec=0.01)
                    if replies[0] < stamp and not stop:
                        log.warn(f"no reply on {lockstep_reply} to the message stamped {stamp * 1e-9:.6f} s "
                                 f"within {lockstep_timeout:g} s", throttle_duration_sec=5.0)
                    start += time.monotonic() - t_wait  # keep the original spacing after the wait
            if not loop:
                break
        log.info(f"replay {'stopped by ' + stop[0] if stop else 'finished'}: {published} messages published")
        # let reliable subscribers fetch the last samples before the publishers go away
        end = time.monotonic() + 0.3
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
    except (ValueError, RecordingReadError) as exc:
        status = 1
        log.error(str(exc))
        print(f"replay_node: error: {exc}", file=sys.stderr)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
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
