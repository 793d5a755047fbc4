"""Who may command the vessel: one commander, decided from the ROS graph and the sequence numbers.

The one home of the rule: the simulator (``iqv_vessel_sim.sim.sim_node``) and
thrust_allocator_node (``iqv_controller``) both feed it. Pure: no rclpy.

A command subscription gets no publisher identity with each message (rclpy on
Jazzy gives the timestamps and the publication sequence number; no GID), so the
policy uses what is there:

- the graph of the command topic (fully qualified node name and endpoint GID of
  every publisher, polled): who is on the topic, and whether the commander is;
- the publication sequence number of each message: a writer numbers its
  messages 1, 2, 3, ... (a lost message leaves a gap), so the commands of one
  writer come as one increasing sequence. A number that does not increase is a
  second writer's sequence interleaved with the first;
- the number of publishers matched to the subscription (read per message), for
  a middleware that gives no sequence numbers: then a second matched publisher
  is all that can be seen, and commands are refused while it is there.

Rule: commands are accepted while they come as one increasing sequence. A
publisher that is on the topic but silent changes nothing (a second node that
merely exists cannot stop the vessel); two interleaved sequences are refused:
the policy is then ``contested`` (with a reason), and the node applies zero
thrust, as for a lost commander. A contest ends only when the graph shows
exactly one acceptable publisher (nobody can tell two sequences' writers apart
while both are there); the next command starts a fresh sequence baseline. A new
sole publisher (a restarted controller: a new GID) becomes the commander. The
rule needs no graph observation to accept (a command that comes before the
graph shows its publisher is not refused for that); with ``expected_node``
set, commands are accepted only once the graph shows a publisher of that node
on the topic, and while it is there; a command while it is not is a contest
(a silent other node is not). Names are not authenticated: see
docs/security.md.

A contest's end fences off what came during it: a command received (the
middleware's reception timestamp, system clock, ns) no later than the graph
observation that ended the contest is refused. Such a command may be the
departed publisher's, still queued (in lockstep both answer the same odometry
stamp, and whichever is read first would be applied); the commander's next one
is accepted. A middleware without reception timestamps (0) gets no fence.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass


@dataclass(frozen=True)
class Endpoint:
    """One publisher on the command topic, as the graph shows it."""

    node: str  # fully qualified node name, e.g. "/iqv_controller"; "" while the graph does not know it
    gid: bytes  # endpoint GID

    def describe(self) -> str:
        return f"{self.node or '(node not yet known)'} (gid {self.gid.hex()[:16]}...)"


def fully_qualified(namespace: str, name: str) -> str:
    """'/ns/name' from the graph's fields; '' while the graph does not know the node yet."""
    if name.startswith("_NODE_NAME_UNKNOWN_") or namespace.startswith("_NODE_NAMESPACE_UNKNOWN_"):
        return ""
    return ("" if namespace in ("", "/") else namespace.rstrip("/")) + "/" + name


class CommanderPolicy:
    """Decides, message by message, whether a command comes from the one commander."""

    def __init__(self, topic: str = "wrench_cmd", expected_node: str = "") -> None:
        self.topic = topic
        self.expected_node = expected_node
        self.commander: Endpoint | None = None  # the publisher known to command (named when it was alone)
        self.reason = ""  # why commands are refused; "" when not contested
        self.publishers: tuple[Endpoint, ...] = ()
        self.ready = not expected_node  # may accept: no node is required, or the graph showed it on the topic
        self._last_seq: int | None = None
        self._fence_ns: int | None = None  # commands received no later than this (ns) came during a contest
        self.contests = 0  # times a contest began
        self._refused_because = f"no commander on {topic} yet"
        self.fenced = 0  # commands refused as received during a contest that had ended when they were read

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

    def _names(self, publishers: Sequence[Endpoint]) -> str:
        return ", ".join(p.describe() for p in publishers)

    def refusal(self) -> str:
        """Why the last command refused was refused (for the node's warning)."""
        return self.reason or self._refused_because

    def observe_graph(self, publishers: Sequence[Endpoint], now_ns: int | None = None) -> list[str]:
        """A fresh look at the command topic's publishers; returns what changed (for the log).

        ``now_ns``: the time of the look on the clock of the messages' reception timestamps (system
        time, ns); a contest that ends here fences off the commands received until then."""
        events: list[str] = []
        before = set(self.publishers)
        self.publishers = tuple(publishers)
        if not publishers:
            if self.commander is not None:
                events.append(f"commander {self.commander.describe()} left {self.topic}")
            self.commander = None
            self.ready = not self.expected_node
            self._last_seq = None
            if self.reason:
                events.append("no publisher left: contest over")
                self._fence_ns = now_ns
            self.reason = ""
            return events
        if self.expected_node and not any(p.node == self.expected_node for p in publishers):
            if all(p.node for p in publishers) and (self.ready or set(publishers) != before):
                events.append(
                    f"the commander {self.expected_node} is not on {self.topic} ({self._names(publishers)}): "
                    "commands refused until it is"
                )
            self.ready = False  # a silent other node is no contest; one that commands is (admit)
            return events
        if len(publishers) > 1:
            self.ready = True
            if set(publishers) != before:
                events.append(
                    f"{len(publishers)} publishers on {self.topic}: {self._names(publishers)}; commands are "
                    "accepted while they come as one sequence"
                )
            if self.commander is not None and self.commander not in publishers:
                events.append(f"commander {self.commander.describe()} left {self.topic}")
                self.commander = None
            return events
        sole = publishers[0]
        self.ready = True
        if self.commander is None or sole.gid != self.commander.gid:
            self.commander = sole
            self._last_seq = None
            events.append(f"commander: {sole.describe()}")
        elif sole.node != self.commander.node:
            self.commander = sole  # the same endpoint, its node's name now known
        if self.reason:
            self.reason = ""
            self._last_seq = None
            self._fence_ns = now_ns
            events.append(f"one publisher on {self.topic} again ({sole.describe()}): accepting commands")
        return events

    def admit_or_look(
        self,
        sequence_number: int | None,
        matched_publishers: Callable[[], int],
        look: Callable[[], None],
        received_ns: int | None = None,
    ) -> bool:
        """admit(); when it could not judge (the commander not yet seen: the first command came before the
        first look at the graph), ``look`` at the graph once (it calls observe_graph) and admit() again.

        ``matched_publishers``: the subscription's matched count now (asked again after the look).
        """
        ok, _ = self.admit(sequence_number, matched_publishers(), received_ns)
        if not ok and not self.contested and not self._fenced(received_ns):
            look()
            ok, _ = self.admit(sequence_number, matched_publishers(), received_ns)
        return ok

    def _fenced(self, received_ns: int | None) -> bool:
        return self._fence_ns is not None and bool(received_ns) and received_ns <= self._fence_ns  # type: ignore[operator]

    def admit(
        self, sequence_number: int | None, matched_publishers: int, received_ns: int | None = None
    ) -> tuple[bool, str | None]:
        """(accept?, the reason if a contest began with this message).

        ``sequence_number``: the message's publication sequence number (None or 0
        when the middleware does not provide it); ``matched_publishers``:
        publishers matched to the subscription now; ``received_ns``: the
        message's reception timestamp (system time, ns; None or 0 when unknown).
        """
        if self.reason:
            return False, None
        if self._fenced(received_ns):
            self.fenced += 1
            self._refused_because = f"received while {self.topic} was contested (the contest has ended since)"
            return False, None
        self._refused_because = f"no commander on {self.topic} yet"
        self._fence_ns = None  # the first command from after the contest: the fence has done its work
        if not self.ready:  # the expected node is not on the topic (or not yet seen there)
            if self.publishers and all(p.node for p in self.publishers):
                return False, self._contest(
                    f"a command on {self.topic} while the commander {self.expected_node} is not on it: "
                    f"{self._names(self.publishers)}"
                )
            return False, None  # the graph does not show who is there yet: no judgement
        if not sequence_number:
            if matched_publishers > 1:  # no sequence to tell the writers apart: presence is all there is
                return False, self._contest(
                    f"{matched_publishers} publishers matched on {self.topic} and no sequence numbers"
                )
            return True, None
        if self._last_seq is not None and sequence_number <= self._last_seq:
            return False, self._contest(
                f"publication sequence number went from {self._last_seq} to {sequence_number}: "
                f"two interleaved command sequences on {self.topic}"
            )
        self._last_seq = sequence_number
        return True, None
