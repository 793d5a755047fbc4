"""Who may command the vessel: one commander, decided from the ROS graph and the sequence numbers.

The command subscription gets no publisher identity with each message (rclpy on
Jazzy gives timestamps and the publication sequence number only), so the
policy uses what is there:

- the graph of the command topic (fully qualified node name and endpoint GID of
  every publisher, polled), which names the commander and any intruder;
- the number of publishers matched to the subscription (exact and cheap, read
  for every message), which sees a second publisher before the next poll;
- the publication sequence number of each message: one writer's numbers
  increase, so a number that does not increase is a second stream (an intruder
  that came and went between polls, or one not yet in the graph).

While more than one publisher is on the topic, or after a foreign stream, every
command is refused (the node applies zero thrust, as for a lost commander) and
the policy reports ``contested`` with a reason. It recovers on its own: a graph
observation with exactly one acceptable publisher ends the contest and starts a
fresh sequence baseline. A new sole publisher (a restarted controller: a new
GID) becomes the commander. With ``expected_node`` set, only that node may be
the commander (names are not authenticated: see docs/security.md).

Pure: no rclpy; the simulator node feeds it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass


@dataclass(frozen=True)
class Endpoint:
    """One publisher on the command topic, as the graph shows it."""

    node: str  # fully qualified node name, e.g. "/iqv_controller"; "" while the graph does not know it
    gid: bytes  # endpoint GID

    def describe(self) -> str:
        return f"{self.node or '(node not yet known)'} (gid {self.gid.hex()[:16]}...)"


class CommanderPolicy:
    """Decides, message by message, whether a command comes from the one commander."""

    def __init__(self, topic: str = "wrench_cmd", expected_node: str = "") -> None:
        self.topic = topic
        self.expected_node = expected_node
        self.commander: Endpoint | None = None
        self.reason = ""  # why commands are refused; "" when not contested
        self.publishers: tuple[Endpoint, ...] = ()
        self._last_seq: int | None = None
        self.contests = 0  # times a contest began

    @property
    def contested(self) -> bool:
        return bool(self.reason)

    def _contest(self, reason: str) -> str | None:
        """Enter (or stay in) the contested state; the reason is returned once, on entry."""
        if self.reason:
            self.reason = reason
            return None
        self.reason = reason
        self.contests += 1
        return reason

    def observe_graph(self, publishers: Sequence[Endpoint]) -> list[str]:
        """A fresh look at the command topic's publishers; returns what changed (for the log)."""
        events: list[str] = []
        self.publishers = tuple(publishers)
        if len(publishers) > 1:
            names = ", ".join(p.describe() for p in publishers)
            entered = self._contest(f"{len(publishers)} publishers on {self.topic}: {names}")
            if entered:
                events.append(entered)
            return events
        if not publishers:
            if self.commander is not None:
                events.append(f"commander {self.commander.describe()} left {self.topic}")
            self.commander = None
            self._last_seq = None
            if self.reason:
                events.append("no publisher left: contest over")
            self.reason = ""
            return events
        sole = publishers[0]
        if self.expected_node and not sole.node:
            return events  # the graph has the endpoint but not yet its node's name: decide on a later look
        if self.expected_node and sole.node != self.expected_node:
            entered = self._contest(
                f"publisher {sole.describe()} on {self.topic} is not the commander {self.expected_node}"
            )
            if entered:
                events.append(entered)
            return events
        if self.commander is None or sole.gid != self.commander.gid:
            self.commander = sole
            self._last_seq = None
            events.append(f"commander: {sole.describe()}")
        elif sole.node != self.commander.node:
            self.commander = sole  # the same endpoint, its node's name now known
        if self.reason:
            self.reason = ""
            self._last_seq = None
            events.append(f"one publisher on {self.topic} again ({sole.describe()}): accepting commands")
        return events

    def admit(self, sequence_number: int | None, matched_publishers: int) -> tuple[bool, str | None]:
        """(accept?, the reason if a contest began with this message).

        ``sequence_number``: the message's publication sequence number (None or 0
        when the middleware does not provide it: no stream check then);
        ``matched_publishers``: publishers matched to the subscription now.
        """
        if matched_publishers > 1:
            return False, self._contest(f"{matched_publishers} publishers matched on {self.topic}")
        if self.reason:
            return False, None
        if self.commander is None:
            return False, None  # no graph observation has named a commander yet
        if sequence_number:
            if self._last_seq is not None and sequence_number <= self._last_seq:
                return False, self._contest(
                    f"publication sequence number went from {self._last_seq} to {sequence_number}: "
                    f"commands from a second stream on {self.topic}"
                )
            self._last_seq = sequence_number
        return True, None
