"""The controller node's runtime rules, pure (no rclpy): guards, queueing, reference lookup.

The node decodes a message, calls one method of ``ControllerRuntime`` and
publishes the ``Answer`` values it returns (a wrench, and the internals when
the controller stepped). Every rule below is unit-tested here without DDS;
docs/controller.md states them for users.

Odometry, in this order (the cheap checks first; ``screen`` holds the ones on
the stamp alone, which the node runs on the serialised message before decoding it):
0. a negative stamp (or a non-finite value, found by the decoder): rejected
   (``rejected_inputs``), not answered; older than ``odom_timeout`` on the node
   clock and stamped before the last answered sample (or not after the last
   stale one answered): dropped (``late_odometry``), not answered: it carries
   no news, and a zero wrench for it would override a fresher command;
   stamped more than ``max_future_stamp`` after the node clock: dropped
   (``future_odometry``); with use_sim_time on and no /clock received yet,
   every sample is dropped (``no_clock_odometry``): the node clock does not run,
   so no timeout could work;
1. plausibility: |x|, |y| <= max_position, |(u, v)| <= max_speed,
   |r| <= max_yaw_rate; otherwise rejected (``implausible_odometry``), not answered;
2. the same stamp as the last answered one (the simulator's start-up
   handshake re-publishes t_0): answered with the same command, no step, at
   most once every ``REPEAT_ANSWER_S`` (wall; more copies are counted only);
3. older than ``odom_timeout`` on the node clock (and newer than every answer,
   by rule 0): a zero wrench at its stamp;
4. continuity with the last accepted sample: the stamp must not go back, nor
   jump ahead by more than ``max_stamp_jump`` (unless it agrees with the node
   clock to ``max_clock_offset``: a source resuming after a silence), and the
   position must not move more than ``max_position_jump + max_speed * dt``. A sample that breaks it
   is an outlier: ignored (``outlier_odometry``, not answered, states kept).
   When ``outlier_reset_samples`` consecutive outliers are consistent with one
   another (a restarted source, a re-acquired position fix), the controller
   states are reset and the new stream is followed (``resets``); an outlier
   repeating the last outlier's stamp counts towards the reset only when the
   node clock agrees with it (within ``max_clock_offset``) and not with the
   last accepted sample (a restarted simulator re-sending t_0, its clock gone
   back), else the same sample sent again (replayed, flooded) would reset the
   states;
5. the reference at the stamp (the sample with that stamp, else linear
   interpolation): none yet -> queued (newest only; answered when a covering
   window arrives, with a zero wrench after ``reference_timeout``, dropped when
   a newer sample is answered first); the newest window ended more than
   ``reference_timeout`` before the stamp -> a zero wrench;
6. one controller step; its states and outputs must be finite and
   |tau_unsat| <= max_command_ratio x the vessel's thrust limit, otherwise
   a zero wrench and the states reset (``nonfinite_outputs``, ``absurd_outputs``).

Reference windows: rejected when a value is not finite or a position is beyond
``max_position``; a window stamped before the current one is rejected
(``discontinuous_references``) unless no odometry was answered yet (kept as a
candidate, adopted when the odometry stream resets to its time base); a
window that overlaps the current one must agree with it at its first stamp
to ``max_reference_jump`` in position.

Clock: ``clock_offset`` is reported while odometry stamps differ from the node
clock by more than ``max_clock_offset`` (judged on the samples that are
answered: an ignored outlier does not set or clear it); ``no_clock`` when use_sim_time is on and
no /clock message arrived ``no_clock_grace`` (wall) after the first odometry.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

from iqv_controller.clock_checks import clock_offset_cause, stale_cause
from iqv_controller.errors import REFERENCE_SIGNALS, TRACKING_SIGNALS, reference_signal_values, tracking_signal_values
from iqv_controller.factory import Controller, sensed_velocity
from iqv_controller.iqv import IqvController
from iqv_controller.latency import LatencyHistogram
from iqv_trajectory.reference import Reference, derive_reference
from iqv_trajectory.trajectories import PathSample
from iqv_vessel_sim.current import OceanCurrent
from iqv_vessel_sim.model import VesselParams
from iqv_vessel_sim.ros.conversions import OdometrySample, ReferencePoint, ReferenceWindow, seconds_to_ns

#: controller/internals names every controller publishes; the controller's own
#: ``internal_names`` (IQV: zeta_1 ... tau_r_unsat; CL: zeta1 ... tau_r_unsat) follow.
COMMON_INTERNALS = TRACKING_SIGNALS + REFERENCE_SIGNALS

#: Counters reported in /diagnostics and at shutdown, all start at 0.
COUNTERS = (
    "samples",
    "rejected_inputs",
    "implausible_odometry",
    "outlier_odometry",
    "queued",
    "superseded",
    "stale_odometry",
    "stale_reference",
    "zero_wrenches",
    "repeated_stamps",
    "resets",
    "interpolated",
    "nonfinite_outputs",
    "absurd_outputs",
    "discontinuous_references",
    "rejected_clock",
    "clock_offset_samples",
    "clock_lag_samples",
    "applied_limited",
    "late_odometry",
    "future_odometry",
    "no_clock_odometry",
)


#: Wall seconds between two answers to copies of the last answered stamp (a simulator re-sends its t_0
#: every 0.2 s until answered; a flood of copies must not get one answer each).
REPEAT_ANSWER_S = 0.01


def internal_values(out: Any, ref: Reference) -> tuple[float, ...]:
    """The controller/internals values of one sample: COMMON_INTERNALS, then out.internals()."""
    return tracking_signal_values(out) + reference_signal_values(ref) + tuple(out.internals())


def reference_from_point(p: ReferencePoint, t: float) -> Reference:
    """Rebuild the Reference of a received sample with the same formulas as the generator.

    psi_d, u_d, u_d', r_d come from derive_reference on the transported
    position derivatives (so in NED they equal the generator's bit for bit);
    the transported heading is the held one where the speed is zero; r_d'
    (which needs the third derivative) is taken as transported.
    """
    path = PathSample(p.x, p.y, p.x1, p.y1, p.x2, p.y2, math.nan, math.nan)
    ref = derive_reference(t, path, held_heading=p.psi)
    return ref._replace(r_d_dot=p.r_d_dot if ref.u_d > 0.0 else 0.0)


def interpolate_points(a: ReferencePoint, b: ReferencePoint, f: float, ns: int) -> ReferencePoint:
    """Linear interpolation of two samples (psi: the earlier one's, it is only used at zero speed)."""
    if f == 0.0:
        return a
    g = 1.0 - f
    return ReferencePoint(
        ns,
        g * a.x + f * b.x,
        g * a.y + f * b.y,
        g * a.x1 + f * b.x1,
        g * a.y1 + f * b.y1,
        g * a.x2 + f * b.x2,
        g * a.y2 + f * b.y2,
        a.psi,
        g * a.r_d + f * b.r_d,
        g * a.r_d_dot + f * b.r_d_dot,
    )


def steady_yaw_rate(vessel: VesselParams) -> float:
    """r (rad/s) where the yaw damping N_r r + N_|r|r r^2 balances tau_r_max (the vessel's top turn rate)."""
    a, b, c = vessel.N_abs_r_r, vessel.N_r, vessel.limits.tau_r_max
    if a > 0.0:
        return (-b + math.sqrt(b * b + 4.0 * a * c)) / (2.0 * a)
    return c / b if b > 0.0 else math.inf


def plausibility_defaults(vessel: VesselParams, margin: float) -> tuple[float, float]:
    """(max_speed m/s, max_yaw_rate rad/s): margin x the vessel's speed limits and steady turn rate."""
    lim = vessel.limits
    return margin * math.hypot(lim.u_max, lim.v_max), margin * steady_yaw_rate(vessel)


@dataclass(frozen=True)
class RuntimeConfig:
    """The runtime's limits (SI units); the node's parameters of the same names."""

    sample_period: float  # s, the controller's Euler step
    max_speed: float  # m/s, |(u, v)| of plausible odometry
    max_yaw_rate: float  # rad/s, |r| of plausible odometry
    tau_limits: tuple[float, float]  # (N, N m), the vessel's thrust limits, for the output bound
    odom_timeout: float = 0.5  # s
    reference_timeout: float = 0.5  # s
    max_position: float = 1.0e7  # m, |x|, |y| of plausible odometry and reference
    max_position_jump: float = 5.0  # m, allowed beyond max_speed * dt between consecutive samples
    max_stamp_jump: float = 1.0  # s, a forward step of the odometry stamp beyond this is an outlier
    outlier_reset_samples: int = 3  # consecutive consistent outliers that reset the states
    max_reference_jump: float = 1.0  # m, disagreement of an overlapping window
    max_command_ratio: float = 1000.0  # |tau_unsat| / thrust limit beyond which an output is absurd
    max_clock_offset: float = 1.0  # s, |odometry stamp - node clock| reported as a clock offset
    max_future_stamp: float = 60.0  # s, odometry stamped further ahead of the running node clock is dropped
    use_sim_time: bool = False
    no_clock_grace: float = 2.0  # s (wall) after the first odometry without any /clock

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        for name in (
            "sample_period",
            "max_speed",
            "max_yaw_rate",
            "odom_timeout",
            "reference_timeout",
            "max_position",
            "max_stamp_jump",
            "max_reference_jump",
            "max_command_ratio",
            "max_clock_offset",
            "max_future_stamp",
            "no_clock_grace",
        ):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and value > 0.0 and not math.isnan(value)):
                raise ValueError(f"{name}: expected a number > 0, got {value!r}")
        if not (self.max_position_jump >= 0.0):
            raise ValueError(f"max_position_jump: expected a number >= 0, got {self.max_position_jump!r}")
        if not (isinstance(self.outlier_reset_samples, int) and self.outlier_reset_samples >= 1):
            raise ValueError(f"outlier_reset_samples: expected an integer >= 1, got {self.outlier_reset_samples!r}")


class Answer(NamedTuple):
    """One wrench to publish; ``internals`` only when the controller stepped."""

    stamp_ns: int
    tau_u: float  # N
    tau_r: float  # N m
    internals: tuple[float, ...] | None = None
    t_recv: float = -1.0  # receive time of the odometry (perf_counter s) for a latency sample, -1: none


class ControllerRuntime:
    """The guards, queueing and reference lookup of the controller node, for one controller."""

    def __init__(
        self,
        controller: Controller,
        config: RuntimeConfig,
        measured_velocity: str = "ground",
        current: OceanCurrent | None = None,
        ready: Callable[[], bool] = lambda: True,
    ) -> None:
        config.validate()
        self.controller = controller
        self.config = config
        self.measured_velocity = measured_velocity
        self.current = current if current is not None else OceanCurrent(0.0, 0.0)
        self.ready = ready  # False: hold the first answer (subscribers of the internals still missing)
        self.dt_ns = seconds_to_ns(config.sample_period)
        self._odom_timeout_ns = seconds_to_ns(config.odom_timeout)
        self._future_ns = seconds_to_ns(config.max_future_stamp)
        self.states: tuple[float, ...] | None = None
        self.last_stamp: int | None = None  # last odometry stamp answered
        self.last_cmd = (0.0, 0.0)
        self.windows: list[ReferenceWindow] = []  # newest last, at most two
        self.pending: tuple[OdometrySample, float] | None = None
        self.stats: dict[str, int] = dict.fromkeys(COUNTERS, 0)
        self.latency = LatencyHistogram()
        #: (key, text) warnings for the node's log, drained by the node (throttled per key there)
        self.events: list[tuple[str, str]] = []
        #: misconfigurations detected now (key -> text), for the log and /diagnostics
        self.problems: dict[str, str] = {}
        self.clock_messages = 0
        self.max_clock_lag = 0.0  # s, the largest lead of odometry stamps over the sim clock (clock_lag)
        self._accepted: OdometrySample | None = None  # last sample that passed the continuity rule
        self._stale_answered = -1  # stamp (ns) of the last stale sample answered with a zero wrench
        self._repeat_answered = -math.inf  # wall s of the last answer to a repeated stamp
        self._outliers: list[OdometrySample] = []  # consecutive outliers consistent with one another
        self._candidate_window: ReferenceWindow | None = None
        self._first_odom_wall: float | None = None
        self._sent: deque[tuple[int, float, float]] = deque(maxlen=16)  # (stamp, tau_u, tau_r) published
        self._applied_flags: tuple[int, bool, bool] | None = None
        self._bumpless = False

    # ------------------------------------------------------------------ helpers
    def _warn(self, key: str, text: str) -> None:
        self.events.append((key, text))

    def drain_events(self) -> list[tuple[str, str]]:
        events, self.events = self.events, []
        return events

    def _zero(self, ns: int, key: str, text: str) -> Answer:
        self.stats["zero_wrenches"] += 1
        self.last_cmd = (0.0, 0.0)
        self._warn(key, text + " -> zero wrench")
        self._sent.append((ns, 0.0, 0.0))
        return Answer(ns, 0.0, 0.0)

    def _answered(self, odom: OdometrySample) -> None:
        if self.last_stamp is None or odom.stamp_ns > self.last_stamp:
            self.last_stamp = odom.stamp_ns
        self._accepted = odom
        if self.pending is not None and self.pending[0].stamp_ns <= odom.stamp_ns:
            self.pending = None  # superseded: never answered later with an older stamp

    def restart(self, bumpless: bool = False) -> None:
        """Start again from the vessel's current state (lifecycle activation).

        The controller states are initialised at the next odometry sample as at a
        first start. ``bumpless``: that first command equals the zero thrust the
        vessel has while the controller is inactive; for IQV the adaptive terms
        f_u_hat, f_zeta3_hat absorb the difference (tau is linear in them, eqs.
        42/51) and the adaptation (f_hat' = S/beta) takes it from there. CL has no
        such term: it starts as at a first start.
        """
        self.states = None
        self.last_stamp = None
        self.last_cmd = (0.0, 0.0)
        self.pending = None
        self._accepted = None
        self._stale_answered = -1
        self._outliers = []
        self._applied_flags = None
        self._bumpless = bumpless

    def _bumpless_start(self, odom: OdometrySample, u: float, v: float, ref: Reference, out: Any) -> Any:
        """The first output after a bumpless restart: f_hat shifted so that tau = 0 (IQV), else ``out``."""
        self._bumpless = False
        if not isinstance(self.controller, IqvController):
            return out
        st = out.states
        shifted = (st[0], st[1], st[2] + out.tau_u_unsat, st[3] + out.tau_r_unsat)
        return self.controller.output(odom.x, odom.y, odom.psi, u, v, odom.r, ref, shifted)[0]

    def set_config(self, config: RuntimeConfig) -> None:
        config.validate()
        self.config = config
        self._odom_timeout_ns = seconds_to_ns(config.odom_timeout)
        self._future_ns = seconds_to_ns(config.max_future_stamp)

    def set_controller(self, controller: Controller) -> None:
        """A new controller (changed gains); the states carry over (same layout)."""
        self.controller = controller

    # --------------------------------------------------------------- odometry
    def _implausible(self, o: OdometrySample) -> str | None:
        c = self.config
        if abs(o.x) > c.max_position or abs(o.y) > c.max_position:
            return f"position ({o.x:.6g}, {o.y:.6g}) m beyond max_position {c.max_position} m"
        speed = math.hypot(o.u, o.v)
        if speed > c.max_speed:
            return f"speed {speed:.6g} m/s > max_speed {c.max_speed:.4g} m/s"
        if abs(o.r) > c.max_yaw_rate:
            return f"yaw rate {o.r:.6g} rad/s beyond max_yaw_rate {c.max_yaw_rate:.4g} rad/s"
        return None

    def _consistent(self, a: OdometrySample, b: OdometrySample, now_ns: int) -> bool:
        """b may follow a: its stamp not earlier, not more than max_stamp_jump later unless the node clock
        vouches for it (a source resuming after a silence), its position reachable in the time between."""
        c = self.config
        gap = (b.stamp_ns - a.stamp_ns) * 1e-9
        if gap < 0.0:
            return False
        if gap > c.max_stamp_jump and abs(b.stamp_ns - now_ns) * 1e-9 > c.max_clock_offset:
            return False
        return math.hypot(b.x - a.x, b.y - a.y) <= c.max_position_jump + c.max_speed * gap

    def _clock_prefers(self, new: OdometrySample, current: OdometrySample, now_ns: int) -> bool:
        """The node clock agrees with ``new`` (to max_clock_offset) and not with ``current``: the clock went
        back with a restarted source, e.g. a simulator re-sending its t_0 until it is answered."""
        limit = seconds_to_ns(self.config.max_clock_offset)
        return abs(new.stamp_ns - now_ns) <= limit < abs(current.stamp_ns - now_ns)

    def _check_clock(self, stamp_ns: int, now_ns: int, wall_s: float) -> None:
        c = self.config
        if self._first_odom_wall is None:
            self._first_odom_wall = wall_s
        offset = (stamp_ns - now_ns) * 1e-9
        if abs(offset) > c.max_clock_offset:
            kind, why = clock_offset_cause(offset, c.use_sim_time, self.clock_messages)
            if kind == "clock_lag":  # lockstep outpacing /clock: counted and reported, not a misconfiguration
                self.stats["clock_lag_samples"] += 1
                self.max_clock_lag = max(self.max_clock_lag, offset)
                self.problems.pop("clock_offset", None)
                return
            self.stats["clock_offset_samples"] += 1
            self.problems["clock_offset"] = (
                f"clock offset: odometry stamps are {offset:+.3f} s from the node clock (> max_clock_offset "
                f"{c.max_clock_offset} s): {why}"
            )
        else:
            self.problems.pop("clock_offset", None)

    def screen(self, stamp_ns: int, now_ns: int, wall_s: float = 0.0) -> bool:
        """Rule 0 on the stamp alone (no decoding needed); False: dropped and counted, not answered.

        ``now_ns`` is the node clock, ``wall_s`` a monotonic wall time. Costs a few
        comparisons, so that a flood of bad or replayed odometry is cheap to refuse.
        """
        if stamp_ns < 0:
            self.stats["rejected_inputs"] += 1
            self._warn(
                "bad_odom",
                f"rejected odometry ({self.stats['rejected_inputs']} inputs so far): stamp "
                f"{stamp_ns * 1e-9:.9f} s is negative",
            )
            return False
        if self.config.use_sim_time and self.clock_messages == 0:
            # the node clock does not run yet: its timeouts could not work (no_clock after the grace)
            if self._first_odom_wall is None:
                self._first_odom_wall = wall_s
            self.stats["no_clock_odometry"] += 1
            self._warn(
                "no_clock_odom",
                "odometry not answered: use_sim_time is on and no /clock has arrived "
                f"({self.stats['no_clock_odometry']} samples so far)",
            )
            return False
        if now_ns - stamp_ns > self._odom_timeout_ns and (
            (self.last_stamp is not None and stamp_ns < self.last_stamp) or stamp_ns <= self._stale_answered
        ):
            self.stats["late_odometry"] += 1
            self._warn(
                "late_odom",
                f"dropped odometry stamped {stamp_ns * 1e-9:.6f} s: older than odom_timeout "
                f"{self.config.odom_timeout} s and than the last answer ({self.stats['late_odometry']} so far)",
            )
            return False
        if stamp_ns - now_ns > self._future_ns:
            self.stats["future_odometry"] += 1
            ahead = (stamp_ns - now_ns) * 1e-9
            kind, why = clock_offset_cause(ahead, self.config.use_sim_time, self.clock_messages)
            self._warn(
                "future_odom",
                f"dropped odometry stamped {stamp_ns * 1e-9:.6f} s: "
                f"{ahead:.6g} s after the node clock (> max_future_stamp "
                f"{self.config.max_future_stamp} s; "
                f"{self.stats['future_odometry']} so far)" + (f"; {why}" if kind == "time_base" else ""),
            )
            return False
        return True

    def on_odometry(self, odom: OdometrySample, now_ns: int, t_recv: float = -1.0, wall_s: float = 0.0) -> list[Answer]:
        """One decoded odometry sample; ``now_ns`` the node clock, ``t_recv`` its receive time (perf_counter)."""
        c = self.config
        if not self.screen(odom.stamp_ns, now_ns, wall_s):
            return []
        reason = self._implausible(odom)
        if reason is not None:
            self.stats["implausible_odometry"] += 1
            self._warn(
                "implausible_odom",
                f"rejected odometry at t = {odom.stamp_ns * 1e-9:.6f} s "
                f"({self.stats['implausible_odometry']} so far): {reason}",
            )
            return []
        ns = odom.stamp_ns
        if self.last_stamp is not None and ns == self.last_stamp:
            self._check_clock(ns, now_ns, wall_s)
            self.stats["repeated_stamps"] += 1
            if wall_s - self._repeat_answered < REPEAT_ANSWER_S:
                return []  # a burst of copies (replayed, flooded): one answer is enough
            self._repeat_answered = wall_s
            return [Answer(ns, *self.last_cmd)]
        age = (now_ns - ns) * 1e-9
        if age > c.odom_timeout:
            self._check_clock(ns, now_ns, wall_s)
            self.stats["stale_odometry"] += 1
            self._stale_answered = ns
            return [
                self._zero(
                    ns,
                    "stale_odom",
                    f"odometry stamped {ns * 1e-9:.6f} s is {age:.3f} s old "
                    f"(> odom_timeout {c.odom_timeout} s; {stale_cause(age, c.use_sim_time)})",
                )
            ]
        if self._accepted is not None and not self._consistent(self._accepted, odom, now_ns):
            prev = self._accepted
            self.stats["outlier_odometry"] += 1
            last = self._outliers[-1] if self._outliers else None
            if last is not None and ns == last.stamp_ns and not self._clock_prefers(odom, prev, now_ns):
                return []  # the same outlier again, the clock not on its side: no step towards a reset
            if not (last is not None and self._consistent(last, odom, now_ns)):
                self._outliers = []
            self._outliers.append(odom)
            if len(self._outliers) < c.outlier_reset_samples:
                self._warn(
                    "outlier_odom",
                    f"outlier odometry ignored: t = {ns * 1e-9:.6f} s at ({odom.x:.6g}, "
                    f"{odom.y:.6g}) m after t = {prev.stamp_ns * 1e-9:.6f} s at ({prev.x:.6g}, {prev.y:.6g}) m "
                    f"({len(self._outliers)} of {c.outlier_reset_samples} consistent outliers reset)",
                )
                return []
            self._reset(
                f"{len(self._outliers)} consistent odometry samples from t = "
                f"{self._outliers[0].stamp_ns * 1e-9:.6f} s break with t = {prev.stamp_ns * 1e-9:.6f} s"
            )
        self._outliers = []
        self._check_clock(ns, now_ns, wall_s)
        return self._process(odom, t_recv)

    def _reset(self, why: str) -> None:
        self.stats["resets"] += 1
        self._warn("reset", f"{why}: controller states reset")
        self.states = None
        self.last_stamp = None
        self._accepted = None
        self._stale_answered = -1
        self._outliers = []
        self.pending = None
        if self._candidate_window is not None:
            self.windows = [self._candidate_window]
            self._candidate_window = None

    def _lookup(self, ns: int) -> ReferencePoint | None:
        for w in reversed(self.windows):
            p = w.exact(ns)
            if p is not None:
                return p
        for w in reversed(self.windows):
            br = w.bracket(ns)
            if br is not None:
                self.stats["interpolated"] += 1
                return interpolate_points(br[0], br[1], br[2], ns)
        return None

    def _process(self, odom: OdometrySample, t_recv: float) -> list[Answer]:
        c = self.config
        ns = odom.stamp_ns
        try:
            point = self._lookup(ns)
        except ValueError as exc:
            self.stats["rejected_inputs"] += 1
            self._warn("bad_reference", f"rejected reference sample: {exc}")
            return []
        if point is None:
            if self.windows and ns > self.windows[-1].last_ns + seconds_to_ns(c.reference_timeout):
                self.stats["stale_reference"] += 1
                ans = self._zero(
                    ns,
                    "stale_reference",
                    f"no reference for t = {ns * 1e-9:.6f} s: the newest window ended at "
                    f"{self.windows[-1].last_ns * 1e-9:.6f} s (> reference_timeout "
                    f"{c.reference_timeout} s)",
                )
                self._answered(odom)
                return [ans]
            self.stats["queued"] += 1
            self.pending = (odom, -1.0)  # answered late: not a latency sample
            return []
        if self.states is None and not self.ready():
            self._warn("subscribers", "waiting for the subscribers of controller/internals")
            return []  # the simulator re-publishes t_0 until answered
        k, rem = divmod(ns, self.dt_ns)
        t = k * c.sample_period if rem == 0 else ns * 1e-9
        dt = c.sample_period
        if self.last_stamp is not None and self.states is not None:
            gap = ns - self.last_stamp
            if abs(gap - self.dt_ns) > 1 and 0 < gap <= 5 * self.dt_ns:
                dt = gap * 1e-9  # irregular odometry (a real driver): integrate over the real interval
        ref = reference_from_point(point, t)
        u, v = sensed_velocity(self.measured_velocity, self.current, odom.psi, odom.u, odom.v)
        saturated = self._applied_saturation()
        if saturated is None:
            out = self.controller.sampled_step(odom.x, odom.y, odom.psi, u, v, odom.r, ref, self.states, dt)
        else:
            out = self.controller.sampled_step(
                odom.x, odom.y, odom.psi, u, v, odom.r, ref, self.states, dt, saturated=saturated
            )
        if self._bumpless and self.states is None:
            out = self._bumpless_start(odom, u, v, ref, out)
        values = internal_values(out, ref)
        if not (all(map(math.isfinite, values)) and all(map(math.isfinite, out.states))):
            self.stats["nonfinite_outputs"] += 1
            self.states = None
            ans = self._zero(ns, "nonfinite", f"non-finite controller output at t = {ns * 1e-9:.6f} s: states reset")
            self._answered(odom)
            return [ans]
        um, rm = c.tau_limits
        ratio = c.max_command_ratio
        if abs(out.tau_u_unsat) > ratio * um or abs(out.tau_r_unsat) > ratio * rm:
            self.stats["absurd_outputs"] += 1
            self.states = None
            ans = self._zero(
                ns,
                "absurd",
                f"controller output ({out.tau_u_unsat:.6g} N, {out.tau_r_unsat:.6g} N m) "
                f"at t = {ns * 1e-9:.6f} s beyond max_command_ratio {ratio:g} x the thrust limits: "
                "states reset",
            )
            self._answered(odom)
            return [ans]
        self.states = out.states
        self._answered(odom)
        self.last_cmd = (out.tau_u, out.tau_r)
        self._sent.append((ns, out.tau_u, out.tau_r))
        self.stats["samples"] += 1
        return [Answer(ns, out.tau_u, out.tau_r, values, t_recv)]

    # ------------------------------------------------------- achieved wrench
    def on_applied(self, stamp_ns: int, tau_u: float, tau_r: float) -> None:
        """The wrench the vessel achieved for the command stamped ``stamp_ns`` (wrench_applied)."""
        if not (math.isfinite(tau_u) and math.isfinite(tau_r)):
            self.stats["rejected_inputs"] += 1
            return
        for s, cu, cr in reversed(self._sent):
            if s == stamp_ns:
                lim_u = abs(tau_u - cu) > 1e-9 * max(1.0, abs(cu))
                lim_r = abs(tau_r - cr) > 1e-9 * max(1.0, abs(cr))
                self._applied_flags = (stamp_ns, lim_u, lim_r)
                return

    def _applied_saturation(self) -> tuple[bool, bool] | None:
        """Per axis: the last command was not achieved (anti-windup from the real envelope), or None."""
        if getattr(self.controller, "limits", None) is None or self._applied_flags is None:
            return None
        stamp, lim_u, lim_r = self._applied_flags
        if stamp != self.last_stamp:
            return None
        if lim_u or lim_r:
            self.stats["applied_limited"] += 1
        return lim_u, lim_r

    # -------------------------------------------------------------- reference
    def on_reference(self, window: ReferenceWindow) -> list[Answer]:
        """A decoded reference window; may answer the queued odometry sample."""
        c = self.config
        try:
            first = window.point(0)
            last = window.point(len(window.stamps) - 1)
            reason = None
            for p in (first, last):
                if abs(p.x) > c.max_position or abs(p.y) > c.max_position:
                    reason = f"position ({p.x:.6g}, {p.y:.6g}) m beyond max_position {c.max_position} m"
            if reason is None and self.windows:
                reason = self._discontinuity(window, first)
        except ValueError as exc:
            reason = str(exc)
        if reason is not None:
            self.stats["discontinuous_references"] += 1
            self._warn("bad_reference", f"rejected reference window from t = {window.first_ns * 1e-9:.6f} s: {reason}")
            return []
        self.windows = (self.windows + [window])[-2:]
        if self.pending is not None:
            odom, t_recv = self.pending
            self.pending = None
            return self._process(odom, t_recv)
        return []

    def _discontinuity(self, window: ReferenceWindow, first: ReferencePoint) -> str | None:
        cur = self.windows[-1]
        if window.first_ns < cur.first_ns:
            if self.last_stamp is None and self.states is None:
                self.windows = []  # nothing answered yet: a restarted trajectory replaces the old one
                return None
            self._candidate_window = window  # adopted if the odometry resets to its time base
            return (
                f"stamped before the current window (from t = {cur.first_ns * 1e-9:.6f} s); "
                "kept only if the odometry time base resets"
            )
        if window.first_ns <= cur.last_ns:
            p = cur.exact(window.first_ns)
            if p is None:
                br = cur.bracket(window.first_ns)
                if br is None:
                    return None
                p = interpolate_points(br[0], br[1], br[2], window.first_ns)
            jump = math.hypot(first.x - p.x, first.y - p.y)
            if jump > self.config.max_reference_jump:
                return (
                    f"disagrees with the current window by {jump:.6g} m at t = {window.first_ns * 1e-9:.6f} s "
                    f"(> max_reference_jump {self.config.max_reference_jump} m)"
                )
        return None

    # ------------------------------------------------------------------ clock
    def on_clock(self, ok: bool) -> None:
        """A /clock message arrived (``ok``: usable; else it was rejected)."""
        if ok:
            self.clock_messages += 1
            self.problems.pop("no_clock", None)
        else:
            self.stats["rejected_clock"] += 1

    # ------------------------------------------------------------------ watch
    def on_watch(self, now_ns: int, wall_s: float = 0.0) -> list[Answer]:
        """The periodic check (node's steady timer): the queued sample, a silent odometry source, the clock."""
        c = self.config
        answers: list[Answer] = []
        if (
            c.use_sim_time
            and self.clock_messages == 0
            and self._first_odom_wall is not None
            and wall_s - self._first_odom_wall > c.no_clock_grace
        ):
            self.problems["no_clock"] = (
                f"use_sim_time is true but no /clock message arrived in {wall_s - self._first_odom_wall:.1f} s "
                "of odometry: start the /clock source (the simulator) or set use_sim_time false (a wall-clock vessel)"
            )
        if self.pending is not None:
            odom, _ = self.pending
            if self.last_stamp is not None and odom.stamp_ns <= self.last_stamp:
                self.pending = None  # superseded by a newer answer: never answer backwards
                self.stats["superseded"] += 1
                return answers
            waited = (now_ns - odom.stamp_ns) * 1e-9
            if waited > c.reference_timeout:
                self.pending = None
                self.stats["stale_reference"] += 1
                answers.append(
                    self._zero(
                        odom.stamp_ns,
                        "no_reference",
                        f"no reference covering t = {odom.stamp_ns * 1e-9:.6f} s after {waited:.3f} s",
                    )
                )
                self._answered(odom)
            else:
                self._warn("waiting", f"waiting for a reference covering t = {odom.stamp_ns * 1e-9:.6f} s")
            return answers
        if self.last_stamp is not None and self.last_cmd != (0.0, 0.0):
            age = (now_ns - self.last_stamp) * 1e-9
            if age > c.odom_timeout:
                self.stats["stale_odometry"] += 1
                answers.append(
                    self._zero(
                        now_ns,
                        "stale_odom_watch",
                        f"no odometry since t = {self.last_stamp * 1e-9:.6f} s ({age:.3f} s, > "
                        f"odom_timeout {c.odom_timeout} s)",
                    )
                )
        return answers

    # ------------------------------------------------------------- statistics
    def latency_stats(self) -> dict[str, Any]:
        h = self.latency
        if h.count == 0:
            return {"latency_count": 0}
        return {
            "latency_count": h.count,
            "latency_p50_us": f"{h.quantile(0.5) * 1e6:.1f}",
            "latency_p99_us": f"{h.quantile(0.99) * 1e6:.1f}",
            "latency_max_us": f"{h.max * 1e6:.1f}",
        }

    def run_stats(self) -> dict[str, Any]:
        out: dict[str, Any] = dict(self.stats)
        out.update(self.latency_stats())
        if self.last_stamp is not None:
            out["last_stamp_s"] = f"{self.last_stamp * 1e-9:.9f}"
        if self.problems:
            out["misconfiguration"] = "; ".join(self.problems.values())
        return out
