"""What an odometry stamp's distance from the node clock says about the set-up (pure: no rclpy).

The controller runtime (``runtime.py``) measures the offset; these functions name its likely
cause, so that each set-up mistake gets its own message (docs/controller.md, "misconfiguration")
and a simulator in lockstep running ahead of its best-effort /clock is not reported as one.
"""

from __future__ import annotations

#: |odometry stamp - node clock| beyond this (s) means two time bases, not a drifting clock: one side on
#: sim time (seconds since the run began), the other on the wall clock (seconds since 1970).
TIME_BASE_GAP_S = 1.0e6


def clock_offset_cause(offset_s: float, use_sim_time: bool, clock_messages: int) -> tuple[str, str]:
    """What an offset (odometry stamp - node clock, s) beyond max_clock_offset means: (kind, explanation).

    - ``clock_lag``: sim time with /clock arriving and the odometry ahead by less than TIME_BASE_GAP_S:
      a simulator in lockstep runs ahead of its best-effort /clock (expected; not a misconfiguration);
    - ``no_clock``: sim time and no /clock received yet;
    - ``time_base``: one side on sim time, the other on the wall clock (use_sim_time differs);
    - ``behind``: sim time, the odometry behind /clock (a source replaying old stamps, or two simulators);
    - ``unsynchronised``: both on the wall clock, whose machines' clocks differ.
    """
    if use_sim_time and clock_messages == 0:
        return "no_clock", "use_sim_time is on but no /clock has arrived"
    if abs(offset_s) >= TIME_BASE_GAP_S:
        mine = "sim time" if use_sim_time else "the wall clock"
        theirs = "the wall clock" if use_sim_time else "sim time"
        return "time_base", (
            f"this node runs on {mine} and the odometry is stamped on {theirs}: set use_sim_time alike on the "
            "odometry source and this node"
        )
    if use_sim_time:
        if offset_s > 0.0:
            return "clock_lag", "the simulator's clock runs ahead of the best-effort /clock this node receives"
        return "behind", "the odometry is stamped behind /clock: a source replaying old stamps, or a second simulator"
    return "unsynchronised", (
        "the machines' wall clocks are not synchronised (or the source stamps late): synchronise them (chrony, PTP)"
    )


def stale_cause(age_s: float, use_sim_time: bool) -> str:
    """Why odometry is older than odom_timeout, as far as its age tells."""
    if age_s >= TIME_BASE_GAP_S:
        return "another time base: use_sim_time set as the odometry source needs?"
    if use_sim_time:
        return "the source stopped or fell behind /clock"
    return "the source or this machine stalled, or the machines' clocks are not synchronised"
