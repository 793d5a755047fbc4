"""Stamp plausibility of wrench commands for thrust_allocator_node (pure: no rclpy).

Rules, per command from the one commander (``iqv_vessel_sim.commander``):

1. stamped more than ``max_future_stamp`` after the node clock: dropped and
   counted (``future_commands``), as the controller drops future odometry.
   Not judged while the node clock reads 0 or less (use_sim_time on and no
   /clock yet: there is no clock to compare with);
2. stamped before the last accepted command: out of order, dropped and
   counted (``out_of_order``). So that no stamp can lock the commander out
   (a far-future stamp that came while the clock could not judge it, a source
   restarted on an earlier time base), ``reset_after`` consecutive
   out-of-order commands whose stamps go forward among themselves are a new
   time base: the last of them is accepted and followed (``stamp_resets``).

A dropped stamp is never remembered as the last accepted one, so an outlier
costs at most ``reset_after - 1`` of the commander's commands, and none when
the clock could judge it.
"""

from __future__ import annotations

NS_PER_S = 1_000_000_000


class CommandStamps:
    """Decides, command by command, whether a stamp is plausible (module doc)."""

    def __init__(self, max_future_stamp: float, reset_after: int = 3) -> None:
        if not (max_future_stamp > 0.0):
            raise ValueError(f"max_future_stamp: expected a number of seconds > 0, got {max_future_stamp!r}")
        if not (isinstance(reset_after, int) and reset_after >= 1):
            raise ValueError(f"reset_after: expected an integer >= 1, got {reset_after!r}")
        self.future_ns = int(round(max_future_stamp * NS_PER_S))
        self.max_future_stamp = max_future_stamp
        self.reset_after = reset_after
        self.last: int | None = None  # stamp (ns) of the last accepted command
        self._behind: list[int] = []  # consecutive out-of-order stamps, going forward among themselves
        self.stats = {"future_commands": 0, "out_of_order": 0, "stamp_resets": 0}

    def admit(self, stamp_ns: int, now_ns: int) -> tuple[bool, str | None]:
        """(accept?, what to log): a reason when dropped, a note when a new time base is followed."""
        if now_ns > 0 and stamp_ns - now_ns > self.future_ns:
            self.stats["future_commands"] += 1
            return False, (
                f"stamp {stamp_ns / NS_PER_S:.6f} s is {(stamp_ns - now_ns) / NS_PER_S:.6g} s after the node "
                f"clock (> max_future_stamp {self.max_future_stamp} s): dropped"
            )
        if self.last is not None and stamp_ns < self.last:
            if self._behind and stamp_ns < self._behind[-1]:
                self._behind = []
            self._behind.append(stamp_ns)
            if len(self._behind) < self.reset_after:
                self.stats["out_of_order"] += 1
                return False, (
                    f"stamp {stamp_ns / NS_PER_S:.6f} s is older than the last command's "
                    f"{self.last / NS_PER_S:.6f} s (out of order): dropped ({len(self._behind)} of "
                    f"{self.reset_after} consecutive ones start a new time base)"
                )
            self.stats["stamp_resets"] += 1
            note = (
                f"{self.reset_after} consecutive commands from t = {self._behind[0] / NS_PER_S:.6f} s break "
                f"with the last accepted stamp {self.last / NS_PER_S:.6f} s: following the new time base"
            )
            self._behind = []
            self.last = stamp_ns
            return True, note
        self._behind = []
        self.last = stamp_ns
        return True, None
