"""The controller node's runtime rules (iqv_controller.runtime), without DDS.

Each guard is driven with decoded samples and compared against an independent
expectation: the bare controller stepped by hand on the clean sequence, numpy's
percentiles for the latency histogram, closed-form counts for the rules.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

pytest.importorskip("trajectory_msgs")

from iqv_controller.factory import controller_from_config
from iqv_controller.latency import LatencyHistogram
from iqv_controller.runtime import (
    ControllerRuntime,
    RuntimeConfig,
    clock_offset_cause,
    plausibility_defaults,
    reference_from_point,
    steady_yaw_rate,
)
from iqv_vessel_sim.config_paths import resolve_config_file
from iqv_vessel_sim.model import load_vessel
from iqv_vessel_sim.ros import conversions as conv
from iqv_vessel_sim.ros.conversions import OdometrySample, ReferencePoint

DT = 0.03
DT_NS = 30_000_000
SPEED = 0.5  # m/s, the reference: x_d = SPEED t, y_d = 0 (NED), heading north
VESSEL = load_vessel(resolve_config_file("kambara.yaml", "vessels"))


def point(k: int, x_offset: float = 0.0) -> ReferencePoint:
    t = k * DT
    return ReferencePoint(k * DT_NS, SPEED * t + x_offset, 0.0, SPEED, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def window(k0: int, n: int = 200, x_offset: float = 0.0) -> conv.ReferenceWindow:
    msg = conv.encode_reference_window([point(k0 + j, x_offset) for j in range(n)], "ned", "odom_ned")
    return conv.ReferenceWindow(msg)


def odom(
    k: int, x: float | None = None, y: float = 0.3, u: float = 0.4, r: float = 0.0, ns: int | None = None
) -> OdometrySample:
    stamp = k * DT_NS if ns is None else ns
    return OdometrySample(stamp, SPEED * k * DT - 0.5 if x is None else x, y, 0.05, u, 0.0, r)


def controller(**cfg):
    return controller_from_config(VESSEL, {"type": "iqv", "W": 0.2, **cfg})


def config(**kw) -> RuntimeConfig:
    speed, yaw_rate = plausibility_defaults(VESSEL, 3.0)
    values: dict[str, Any] = dict(
        sample_period=DT,
        max_speed=speed,
        max_yaw_rate=yaw_rate,
        tau_limits=(VESSEL.limits.tau_u_max, VESSEL.limits.tau_r_max),
    )
    values.update(kw)
    return RuntimeConfig(**values)


def runtime(ctrl=None, **kw) -> ControllerRuntime:
    rt = ControllerRuntime(ctrl or controller(), config(**kw))
    rt.on_reference(window(0))
    return rt


def step(rt: ControllerRuntime, o: OdometrySample, now_ns: int | None = None):
    return rt.on_odometry(o, o.stamp_ns if now_ns is None else now_ns)


def by_hand(samples: list[OdometrySample]) -> list[tuple[float, float]]:
    """The bare controller stepped on a clean sequence: the independent expectation."""
    ctrl, states, out = controller(), None, []
    for o in samples:
        k = o.stamp_ns // DT_NS
        ref = reference_from_point(point(k), k * DT)
        res = ctrl.sampled_step(o.x, o.y, o.psi, o.u, o.v, o.r, ref, states, DT)
        states = res.states
        out.append((res.tau_u, res.tau_r))
    return out


# ------------------------------------------------------------------------- latency
def test_latency_histogram_matches_numpy_percentiles_in_bounded_memory():
    rng = np.random.default_rng(7)
    data = rng.lognormal(mean=math.log(300e-6), sigma=0.8, size=50_000)
    h = LatencyHistogram()
    bins = len(h.counts)
    for x in data:
        h.add(float(x))
    assert len(h.counts) == bins  # memory does not grow with the samples
    tol = 2.0 ** (1.0 / h.k) - 1.0  # one bin
    for q in (0.01, 0.5, 0.9, 0.99, 0.999):
        expected = float(np.percentile(data, 100.0 * q))
        assert h.quantile(q) == pytest.approx(expected, rel=tol), q
    assert h.max == data.max() and h.count == data.size
    single = LatencyHistogram()
    single.add(123e-6)
    assert single.quantile(0.5) == 123e-6 and single.quantile(0.99) == 123e-6
    assert math.isnan(LatencyHistogram().quantile(0.5))


def test_plausibility_defaults_from_the_vessel_limits():
    r = steady_yaw_rate(VESSEL)
    # N_r r + N_|r|r r^2 = tau_r_max at the steady turn rate
    assert VESSEL.N_r * r + VESSEL.N_abs_r_r * r * r == pytest.approx(VESSEL.limits.tau_r_max)
    speed, yaw_rate = plausibility_defaults(VESSEL, 3.0)
    assert speed == pytest.approx(3.0 * math.hypot(1.0, 0.2)) and yaw_rate == pytest.approx(3.0 * r)


# --------------------------------------------------------------------- the happy path
def test_answers_equal_the_bare_controller_and_repeats_do_not_step():
    rt = runtime()
    samples = [odom(k) for k in range(6)]
    got = []
    for o in samples:
        (a,) = step(rt, o)
        assert a.internals is not None
        got.append((a.tau_u, a.tau_r))
    assert got == by_hand(samples)
    (again,) = step(rt, samples[-1])  # the simulator's handshake re-sends a stamp
    assert (again.tau_u, again.tau_r) == got[-1] and rt.stats["repeated_stamps"] == 1
    assert rt.stats["samples"] == 6


# ------------------------------------------------------------------ bad single inputs
def test_negative_stamp_is_rejected_and_the_node_goes_on():
    rt = runtime()
    assert step(rt, odom(0, ns=-1_000_000_000)) == []
    assert rt.stats["rejected_inputs"] == 1
    assert len(step(rt, odom(0))) == 1


def test_absurd_position_is_rejected_and_does_not_poison_the_states():
    rt = runtime()
    clean = [odom(k) for k in range(5)]
    got = []
    for k, o in enumerate(clean):
        if k == 2:
            assert step(rt, odom(2, x=1e300)) == []
        got.append(step(rt, o)[0][1:3])
    assert got == by_hand(clean)
    assert rt.stats["implausible_odometry"] == 1


@pytest.mark.parametrize("bad", [dict(u=50.0), dict(r=20.0), dict(y=2e7)])
def test_implausible_speed_yaw_rate_or_position_is_rejected(bad):
    rt = runtime()
    step(rt, odom(0))
    assert step(rt, odom(1, **bad)) == []
    assert rt.stats["implausible_odometry"] == 1 and rt.stats["samples"] == 1


def test_one_far_future_or_backwards_stamp_is_ignored():
    rt = runtime()
    clean = [odom(k) for k in range(6)]
    got = []
    for k, o in enumerate(clean):
        if k == 3:
            assert step(rt, odom(3, ns=10**18), now_ns=o.stamp_ns) == []  # far future
            assert step(rt, odom(0, ns=DT_NS // 2), now_ns=o.stamp_ns) == []  # backwards
        got.append(step(rt, o)[0][1:3])
    assert got == by_hand(clean)
    # 1e18 ns is beyond max_future_stamp of the (running) node clock: dropped before the continuity rule
    assert rt.stats["future_odometry"] == 1
    assert rt.stats["outlier_odometry"] == 1 and rt.stats["resets"] == 0


def test_a_flood_of_bad_odometry_is_dropped_without_answers_or_resets():
    """NaN-free copies of the three flooded kinds: old, far-future and near-future stamps, many each."""
    rt = runtime(outlier_reset_samples=3)
    clean = [odom(k) for k in range(40)]
    got = []
    for k, o in enumerate(clean):
        got.append(step(rt, o)[0][1:3])
        if k >= 30:  # older than odom_timeout (0.5 s) and than the last answer: no zero wrench each
            for _ in range(50):
                assert step(rt, odom(0, x=0.0, y=0.0, ns=0), now_ns=o.stamp_ns) == []
                assert step(rt, odom(k, ns=10**18), now_ns=o.stamp_ns) == []  # far future
                # 5 s ahead (within max_future_stamp): an outlier, the same copy again and again
                assert step(rt, odom(k, x=3.0, ns=o.stamp_ns + 5 * 10**9), now_ns=o.stamp_ns) == []
    assert got == by_hand(clean)  # the controller never noticed
    s = rt.stats
    assert s["late_odometry"] == 500 and s["future_odometry"] == 500 and s["outlier_odometry"] == 500
    assert s["resets"] == 0 and s["zero_wrenches"] == 0 and s["stale_odometry"] == 0


def test_stale_odometry_is_answered_with_a_zero_only_when_newer_than_every_answer():
    rt = runtime(odom_timeout=0.5)
    step(rt, odom(10))
    now = 10 * DT_NS + 10**9  # 1 s later, nothing since
    (z,) = step(rt, odom(11), now_ns=now)  # newer than the last answer, 0.97 s old: a zero wrench at its stamp
    assert (z.stamp_ns, z.tau_u, z.tau_r) == (11 * DT_NS, 0.0, 0.0) and rt.stats["stale_odometry"] == 1
    assert step(rt, odom(11), now_ns=now) == []  # the same stale sample again: already answered
    assert step(rt, odom(9), now_ns=now) == []  # older than the last answer
    assert rt.stats["late_odometry"] == 2 and rt.stats["zero_wrenches"] == 1


def test_negative_stamp_is_screened_before_decoding():
    rt = runtime()
    assert not rt.screen(-1, 0) and rt.stats["rejected_inputs"] == 1
    assert rt.screen(0, 0)
    step(rt, odom(50))
    assert not rt.screen(10 * DT_NS, 50 * DT_NS + 10**9)  # old and before the last answer
    assert rt.screen(50 * DT_NS, 50 * DT_NS + 10**9)  # the last answer's stamp: the repeat rule decides
    assert not rt.screen(50 * DT_NS + 61 * 10**9, 50 * DT_NS)  # beyond max_future_stamp (60 s)


def test_no_odometry_is_answered_on_sim_time_before_the_first_clock():
    """use_sim_time without any /clock: the node clock stands at 0, so neither odom_timeout nor the
    stamp rules could work; nothing is answered until /clock runs (no_clock is named after the grace)."""
    rt = runtime(use_sim_time=True, no_clock_grace=2.0)
    assert rt.on_odometry(odom(0), 0, wall_s=100.0) == [] and rt.stats["no_clock_odometry"] == 1
    rt.on_watch(0, wall_s=102.5)
    assert "no /clock" in rt.problems["no_clock"]
    rt.on_clock(True)
    (a,) = rt.on_odometry(odom(0), 0, wall_s=102.6)
    assert a.internals is not None and "no_clock" not in rt.problems


def test_copies_of_the_last_answered_stamp_get_one_answer_per_interval():
    rt = runtime()
    step(rt, odom(0))
    answers = [rt.on_odometry(odom(0), 0, wall_s=1.0 + i * 1e-4) for i in range(50)]  # 5 ms of copies
    assert sum(len(a) for a in answers) == 1 and rt.stats["repeated_stamps"] == 50
    assert len(rt.on_odometry(odom(0), 0, wall_s=1.2)) == 1  # the simulator's next re-send, 0.2 s later


def test_restarted_source_resending_t0_resets_the_states():
    """A simulator restarted under a running controller re-sends t_0 (its clock back at 0) until answered."""
    rt = runtime(outlier_reset_samples=3)
    for k in range(100, 110):
        step(rt, odom(k))
    assert step(rt, odom(0), now_ns=0) == [] and step(rt, odom(0), now_ns=0) == []
    (a,) = step(rt, odom(0), now_ns=0)
    assert rt.stats["resets"] == 1 and (a.tau_u, a.tau_r) == by_hand([odom(0)])[0]


def test_consistent_outliers_reset_the_states_after_n_samples():
    rt = runtime(outlier_reset_samples=3)
    for k in range(100, 110):
        step(rt, odom(k))
    before = rt.states
    # a restarted source: time back at 0, three consistent samples
    assert step(rt, odom(0), now_ns=0) == []
    assert step(rt, odom(1), now_ns=DT_NS) == []
    assert rt.states == before
    (a,) = step(rt, odom(2), now_ns=2 * DT_NS)
    assert rt.stats["resets"] == 1 and rt.stats["outlier_odometry"] == 3
    # the states restarted at sample 2, as a fresh controller would
    assert (a.tau_u, a.tau_r) == by_hand([odom(2)])[0]


def test_position_jump_is_an_outlier_until_consistent():
    rt = runtime(outlier_reset_samples=2, max_position_jump=5.0)
    for k in range(5):
        step(rt, odom(k))
    assert step(rt, odom(5, y=50.0)) == []  # 50 m in one step
    assert rt.stats["outlier_odometry"] == 1
    assert len(step(rt, odom(6, y=50.0))) == 1  # a second, consistent: the new fix is followed
    assert rt.stats["resets"] == 1


def test_absurd_controller_output_gives_a_zero_wrench_and_resets():
    rt = runtime(controller(gains={"k_x": 1e9}))
    (a,) = step(rt, odom(0, x=-10.0))
    assert (a.tau_u, a.tau_r, a.internals) == (0.0, 0.0, None)
    assert rt.stats["absurd_outputs"] == 1 and rt.states is None


# ----------------------------------------------------------------------- reference
def test_older_stamped_reference_window_does_not_replace_the_current_one():
    rt = runtime()
    rt.on_reference(window(150))
    step(rt, odom(160))
    assert rt.on_reference(window(0, x_offset=1000.0)) == []  # older header stamp, x_d 1000 m off
    assert rt.stats["discontinuous_references"] == 1
    (a,) = step(rt, odom(161))
    clean = runtime()
    clean.on_reference(window(150))
    step(clean, odom(160))
    assert a == step(clean, odom(161))[0]


def test_overlapping_window_must_agree_with_the_current_one():
    rt = runtime(max_reference_jump=1.0)
    assert rt.on_reference(window(150, x_offset=30.0)) == []
    assert rt.stats["discontinuous_references"] == 1
    rt.on_reference(window(150, x_offset=0.5))  # within max_reference_jump
    assert rt.stats["discontinuous_references"] == 1 and rt.windows[-1].first_ns == 150 * DT_NS


def test_restarted_trajectory_is_adopted_when_the_odometry_resets():
    rt = runtime(outlier_reset_samples=2)
    rt.on_reference(window(150))
    for k in range(160, 165):
        step(rt, odom(k))
    rt.on_reference(window(0))  # the restarted trajectory: rejected for now
    assert rt.stats["discontinuous_references"] == 1
    step(rt, odom(0), now_ns=0)
    (a,) = step(rt, odom(1), now_ns=DT_NS)
    assert a.internals is not None and rt.windows[-1].first_ns == 0


# ---------------------------------------------------------------------- queueing
def test_a_stale_queued_sample_is_never_answered_after_a_newer_one():
    rt = ControllerRuntime(controller(), config(reference_timeout=0.5))
    assert step(rt, odom(10)) == []  # no reference yet: queued
    assert rt.stats["queued"] == 1
    assert rt.on_reference(window(12)) == []  # covers from t_12 only: still queued
    (a,) = step(rt, odom(12))
    assert a.internals is not None and rt.last_stamp == 12 * DT_NS
    # long after reference_timeout: the watch must not answer t_10 and move last_stamp back
    answers = rt.on_watch(12 * DT_NS + 10**9)
    assert all(x.stamp_ns >= 12 * DT_NS for x in answers)
    assert rt.last_stamp == 12 * DT_NS


def test_queued_sample_is_answered_when_its_reference_arrives():
    rt = ControllerRuntime(controller(), config())
    assert step(rt, odom(3)) == []
    (a,) = rt.on_reference(window(0))
    assert a.stamp_ns == 3 * DT_NS and a.internals is not None and a.t_recv < 0  # not a latency sample


def test_watch_zeroes_after_odom_timeout():
    rt = runtime(odom_timeout=0.5)
    step(rt, odom(0))
    assert rt.on_watch(int(0.4e9)) == []
    (z,) = rt.on_watch(int(0.6e9))
    assert (z.tau_u, z.tau_r) == (0.0, 0.0) and rt.stats["stale_odometry"] == 1


# ------------------------------------------------------------------------- clock
def test_clock_offset_is_named():
    rt = runtime(max_clock_offset=1.0)
    step(rt, odom(0), now_ns=5 * 10**9)
    assert "clock offset" in rt.problems["clock_offset"] and rt.stats["clock_offset_samples"] == 1
    step(rt, odom(1), now_ns=DT_NS)
    assert "clock_offset" not in rt.problems


def test_sim_time_without_clock_is_named():
    rt = runtime(use_sim_time=True, no_clock_grace=2.0)
    rt.on_odometry(odom(0), 0, wall_s=100.0)
    rt.on_watch(0, wall_s=101.0)
    assert "no_clock" not in rt.problems
    rt.on_watch(0, wall_s=102.5)
    assert "no /clock" in rt.problems["no_clock"]
    assert "misconfiguration" in rt.run_stats()
    rt.on_clock(True)
    assert "no_clock" not in rt.problems
    rt.on_clock(False)
    assert rt.stats["rejected_clock"] == 1


# ----------------------------------------------------------------- anti-windup
def test_anti_windup_uses_the_achieved_wrench():
    aw = controller(anti_windup=True)
    rt = ControllerRuntime(aw, config())
    rt.on_reference(window(0))
    o0, o1 = odom(0, x=-0.01, y=0.0, u=SPEED), odom(1, x=-0.01 + SPEED * DT, y=0.0, u=SPEED)
    (a0,) = step(rt, o0)
    assert 0.0 < abs(a0.tau_u) < VESSEL.limits.tau_u_max  # inside the box
    rt.on_applied(0, 0.5 * a0.tau_u, a0.tau_r)  # the thrusters gave only half the surge force
    (a1,) = step(rt, o1)
    assert rt.stats["applied_limited"] == 1
    # independent: the bare controller told that surge was not achieved
    ref0, ref1 = (reference_from_point(point(k), k * DT) for k in (0, 1))
    s0 = aw.sampled_step(o0.x, o0.y, o0.psi, o0.u, o0.v, o0.r, ref0, None, DT).states
    frozen = aw.sampled_step(o1.x, o1.y, o1.psi, o1.u, o1.v, o1.r, ref1, s0, DT, saturated=(True, False))
    free = aw.sampled_step(o1.x, o1.y, o1.psi, o1.u, o1.v, o1.r, ref1, s0, DT)
    assert (a1.tau_u, a1.tau_r) == (frozen.tau_u, frozen.tau_r) != (free.tau_u, free.tau_r)
    assert frozen.states[0] == s0[0] and frozen.states[2] == s0[2]  # surge integrators frozen


def test_config_is_validated():
    with pytest.raises(ValueError, match="max_speed"):
        config(max_speed=-1.0)
    with pytest.raises(ValueError, match="outlier_reset_samples"):
        config(outlier_reset_samples=0).validate()


def test_a_source_resuming_after_a_silence_is_followed_when_the_clock_agrees():
    rt = runtime(max_stamp_jump=1.0, max_clock_offset=1.0)
    step(rt, odom(0))
    late = odom(100)  # 3 s later, and the node clock says so too: not an outlier
    assert len(step(rt, late, now_ns=late.stamp_ns)) == 1
    assert rt.stats["outlier_odometry"] == 0
    ahead = odom(200)  # 3 s later again, but 3 s ahead of the node clock: an outlier
    assert step(rt, ahead, now_ns=late.stamp_ns) == []
    assert rt.stats["outlier_odometry"] == 1


def test_bumpless_restart_starts_from_zero_thrust_and_stays_continuous():
    rt = runtime()
    first_start = step(rt, odom(0, x=-2.0))[0]
    assert abs(first_start.tau_u) > 100.0  # a first start answers the law's full command
    rt.restart(bumpless=True)
    (a0,) = step(rt, odom(1, x=-2.0 + SPEED * DT))
    assert a0.tau_u == pytest.approx(0.0, abs=1e-9) and a0.tau_r == pytest.approx(0.0, abs=1e-9)
    taus = [a0.tau_u] + [step(rt, odom(k, x=-2.0 + SPEED * k * DT))[0].tau_u for k in range(2, 6)]
    steps = np.abs(np.diff(taus))
    assert steps.max() < 0.2 * abs(first_start.tau_u)  # no jump: the command moves away from zero gradually
    names = ("x_E", "y_E", "psi_e", "x_e", "y_e", "tau_u", "tau_r")
    assert dict(zip(names, a0.internals, strict=False))["tau_u"] == a0.tau_u


@pytest.mark.parametrize(
    ("use_sim_time", "offset_s", "kind", "words"),
    [
        (True, 1.02, "clock_lag", "ahead of the best-effort /clock"),
        (True, 1.7e9, "time_base", "set use_sim_time alike"),
        (False, -1.7e9, "time_base", "stamped on sim time"),
        (False, 1.02, "unsynchronised", "not synchronised"),
        (True, -3.0, "behind", "replaying old stamps"),
    ],
)
def test_each_clock_offset_cause_has_its_own_message(use_sim_time, offset_s, kind, words):
    got, text = clock_offset_cause(offset_s, use_sim_time, clock_messages=5)
    assert got == kind and words in text
    assert clock_offset_cause(offset_s, True, clock_messages=0)[0] == "no_clock"


def test_lockstep_running_ahead_of_clock_is_no_misconfiguration():
    """Sim time, /clock arriving, odometry 1.02 s ahead of the node clock: counted, not an error."""
    rt = runtime(use_sim_time=True, max_clock_offset=1.0)
    rt.on_clock(True)
    step(rt, odom(40), now_ns=40 * DT_NS - int(1.02e9))
    assert "clock_offset" not in rt.problems
    assert rt.stats["clock_lag_samples"] == 1 and rt.stats["clock_offset_samples"] == 0
    assert rt.max_clock_lag == pytest.approx(1.02)
    # odometry on the wall clock with this node on sim time is dropped, the warning naming the cause
    rt.drain_events()
    step(rt, odom(41, ns=1_700_000_000 * 10**9), now_ns=41 * DT_NS)
    assert rt.stats["future_odometry"] == 1
    assert "use_sim_time alike" in " ".join(text for _, text in rt.drain_events())


def test_stale_odometry_names_a_stall_not_use_sim_time_on_the_wall_clock():
    rt = runtime(use_sim_time=False, odom_timeout=0.5)
    step(rt, odom(0))
    rt.drain_events()
    step(rt, odom(20), now_ns=20 * DT_NS + int(0.583e9))
    text = " ".join(t for _, t in rt.drain_events())
    assert "0.583 s old" in text and "stalled" in text and "use_sim_time" not in text
