"""Real-time-paced runs through separate processes: 20 s at factor 1.0 holding the last command on a
missed deadline (a real vessel's timing), and x10 waiting for each step's command.

What a loaded machine can change in real time is *which* command each step
applies: a command that misses its step's deadline is replaced by the
previous one. It cannot change what each node computes from what it is
given. So the test checks, step by step and whatever the load:

- the simulator never runs ahead of real time, and every step it reports as
  applied is the controller's answer to that step, the previous step's
  wrench held (a counted deadline miss), or zero thrust (the failsafe, or
  the controller's own answer to stale inputs), never anything else;
- the plant integrated exactly the wrench it reports (the recorded state at
  t_k+1 is one integrator step from the recorded state at t_k);
- the controller computed exactly the sampled law from the odometry it was
  given (re-run open loop on the recorded states, it gives the recorded
  commands), up to the first odometry sample it skipped (a stalled controller
  answers the newest sample, as a real-time controller must);
- with no held or zero step the run equals the offline sampled run (1e-9).

The deadline misses and how far the tracking metrics moved are reported, not
asserted: they measure the machine, not the code.
"""

from __future__ import annotations

import math

import pytest

from iqv_controller.factory import sensed_velocity
from iqv_metrics.nodeset import experiment
from iqv_trajectory.reference import ReferenceGenerator
from iqv_vessel_sim.frames import wrap_angle
from iqv_vessel_sim.ros.conversions import decode_odometry, decode_wrench, stamp_ns
from iqv_vessel_sim.sim.integrators import get_integrator
from iqv_vessel_sim.sim.plant import Plant

from e2e_util import SCENARIOS, describe, max_rel_diff, offline_metrics, run_nodes
from node_harness import experiment_on

SETS = ["duration=20"]
TRACKING = ("MIA_xE", "MIA_yE", "MIA_psie", "MIA_xe", "MIA_ye", "RMS_e")
REL = 1e-9


def _close(a: float, b: float, scale: float) -> bool:
    return abs(a - b) <= REL * max(abs(b), scale)


Streams = tuple[dict[int, tuple[float, ...]], dict[int, tuple[float, float]], dict[int, tuple[float, float]]]


def _run_realtime(tmp_path) -> tuple[experiment.ExperimentResult, Streams]:
    """The run, and every recorded sample by stamp: odometry, commands (internals), applied wrench."""
    exp = experiment_on(
        SCENARIOS / "kambara_cycloid_var.yaml",
        SETS,
        tmp_path,
        pacing="realtime",
        real_time_factor=1.0,
        record=False,
        param_overrides={"sim": {"real_time_deadline": "hold"}},  # a real vessel's timing: never wait
    )
    exp.open()
    try:
        res = exp.run()
        rec = exp.recorder
        assert rec is not None
        odom: dict[int, tuple[float, ...]] = {}
        for m in rec.messages("odom"):
            o = decode_odometry(m)
            odom.setdefault(o.stamp_ns, (o.x, o.y, o.psi, o.u, o.v, o.r))
        cmd: dict[int, tuple[float, float]] = {}
        for m in rec.messages("internals"):
            row = dict(zip(m.name, m.position, strict=True))
            cmd.setdefault(stamp_ns(m.header.stamp), (row["tau_u"], row["tau_r"]))
        applied: dict[int, tuple[float, float]] = {}
        for m in rec.messages("applied"):
            w = decode_wrench(m)
            applied.setdefault(w.stamp_ns, (w.tau_u, w.tau_r))
    finally:
        exp.close()
    return res, (odom, cmd, applied)


@pytest.mark.full  # 20 s of wall clock; test_fast_real_time_waits_for_commands... stays in the default tier
@pytest.mark.timeout(240)
def test_real_time_run_is_the_sampled_loop_with_the_misses_held(tmp_path, record_property):
    res, (odom, cmd, applied) = _run_realtime(tmp_path)
    assert res.completed and not res.problems and res.error is None, describe(res)
    stats = res.sim_stats
    misses = int(stats["deadline_misses"])
    rtf = float(stats["real_time_factor"])
    record_property("deadline_misses", misses)
    print(
        f"real time: {stats['steps']} steps, factor {rtf:.4f}, deadline misses {misses}, "
        f"overruns {stats['overruns']}, controller p50/p99 {res.controller_stats.get('latency_p50_us')}/"
        f"{res.controller_stats.get('latency_p99_us')} us"
    )
    sc = res.scenario
    n = sc.steps
    assert int(stats["steps"]) == n, stats
    assert rtf <= 1.01, stats  # paced at 1.0: load can only make it slower, never faster
    stamps = [k * round(sc.dt * 1e9) for k in range(n + 1)]
    assert sorted(odom) == stamps and sorted(applied) == stamps  # every step published and recorded
    skipped = [k for k, ns in enumerate(stamps) if ns not in cmd]
    print(f"odometry samples the controller skipped: {len(skipped)}")

    # 1. every applied wrench is the step's own answer, the previous one held, or zero (the failsafe once
    #    no fresh command came for command_timeout, or the controller's own zero wrench on stale inputs)
    held, zero = [], []
    for k in range(n):  # the wrench of t_n is never integrated
        a = applied[stamps[k]]
        if a == cmd.get(stamps[k]):
            continue
        if a == (0.0, 0.0):
            zero.append(k)
            continue
        assert k > 0 and a == applied[stamps[k - 1]], (k, a, cmd.get(stamps[k]), applied[stamps[k - 1]])
        held.append(k)
    failsafe = int(stats.get("failsafe_steps", 0))
    ctrl_zero = int(res.controller_stats.get("zero_wrenches", 0))
    print(
        f"held steps {len(held)}, zero-thrust steps {len(zero)} (failsafe {failsafe}, controller {ctrl_zero}), "
        f"deadline misses {misses}"
    )
    # each held step is a counted miss, and each miss a held or failsafe step (a miss at t_n is never integrated)
    assert len(held) <= misses <= len(held) + len(zero) + 1, (held, zero, misses)
    assert len(zero) <= failsafe + ctrl_zero + 1, (zero, failsafe, ctrl_zero)

    # 2. the plant integrated what it applied: one step from each recorded state gives the next
    plant = Plant(sc.vessel, sc.disturbance, sc.current)
    step = get_integrator(sc.integrator)
    for k in range(n):
        now, want = odom[stamps[k]], odom[stamps[k + 1]]
        nxt = step(plant.derivative, k * sc.dt, list(now), sc.dt, *applied[stamps[k]])
        assert abs(wrap_angle(nxt[2] - want[2])) <= REL, (k, "psi", nxt[2], want[2])
        for i in (0, 1, 3, 4, 5):
            assert _close(nxt[i], want[i], 1e-3), (k, i, nxt[i], want[i])

    # 3. the controller computed the sampled law from the odometry it was given (until it skipped one or
    #    a zero wrench replaced its answer)
    controller = sc.make_controller()
    refgen = ReferenceGenerator(sc.trajectory, initial_heading=sc.start_pose[2])
    tau_scale = max(abs(v) for c in cmd.values() for v in c)
    ctrl_states = None
    for k in range(min([*skipped, *zero, n + 1])):
        x, y, psi, u, v, r = odom[stamps[k]]
        um, vm = sensed_velocity(controller.measured_velocity, sc.current, psi, u, v)
        out = controller.sampled_step(x, y, psi, um, vm, r, refgen(k * sc.dt), ctrl_states, sc.dt)
        ctrl_states = out.states
        want_u, want_r = cmd[stamps[k]]
        assert _close(out.tau_u, want_u, tau_scale) and _close(out.tau_r, want_r, tau_scale), (
            k,
            (out.tau_u, out.tau_r),
            (want_u, want_r),
        )

    # 4. reported, not asserted: how far the held steps moved the tracking metrics
    if res.metrics:  # computed when the controller answered every sample
        offline = offline_metrics("kambara_cycloid_var", SETS)
        worst, key = max_rel_diff({k: res.metrics[k] for k in TRACKING}, {k: offline[k] for k in TRACKING})
        record_property("tracking_rel_diff", worst)
        print(f"tracking metrics within {worst:.3g} of the offline run ({key}) after {len(held)} held steps")
        assert all(math.isfinite(v) for v in res.metrics.values())
        if not held and not zero:
            assert max_rel_diff(res.metrics, offline)[0] <= REL


@pytest.mark.full  # ~7 s; the simulator's real-time fail-safe stays in the default tier
def test_fast_real_time_waits_for_commands_and_equals_the_offline_run(tmp_path):
    """x10 (a step every 3 ms): a step whose command is late waits for it, so the plant never runs a step
    without its command; the run equals the offline sampled run and the achieved factor is reported."""
    sets = ["duration=10"]
    res = run_nodes(
        "kambara_cycloid_var",
        tmp_path,
        sets,
        pacing="realtime",
        real_time_factor=10.0,
        param_overrides={"sim": {"diagnostics_period": 0.2}},
    )
    assert res.ok, describe(res)
    s = res.sim_stats
    print(
        f"x10 (wait): factor {s['real_time_factor']}, deadline misses {s['deadline_misses']}, "
        f"slipped {s['slipped_s']} s"
    )
    assert 0.0 < float(s["real_time_factor"]) <= 10.0 * 1.01, s
    assert int(s["timeouts"]) == 0 and int(s["failsafe_steps"]) == 0, s
    worst, key = max_rel_diff(res.metrics, offline_metrics("kambara_cycloid_var", sets))
    assert worst <= 1e-9, key
