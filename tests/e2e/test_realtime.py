"""A real-time-paced run (20 s at factor 1.0) through separate processes.

What a loaded machine can change in real time is *which* command each step
applies: a command that misses its step's deadline is replaced by the
previous one. It cannot change what each node computes from what it is
given. So the test checks, step by step and whatever the load:

- the simulator never runs ahead of real time, and every step it reports as
  applied is either the controller's answer to that step or the previous
  step's wrench held, never anything else; each held step is a counted
  deadline miss;
- the plant integrated exactly the wrench it reports (the recorded state at
  t_k+1 is one integrator step from the recorded state at t_k);
- the controller computed exactly the sampled law from the odometry it was
  given (re-run open loop on the recorded states, it gives the recorded
  commands);
- with no deadline miss the run equals the offline sampled run (1e-9).

The deadline misses and how far the tracking metrics moved are reported, not
asserted: they measure the machine, not the code.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from iqv_controller.factory import sensed_velocity
from iqv_trajectory.reference import ReferenceGenerator
from iqv_vessel_sim.frames import wrap_angle
from iqv_vessel_sim.sim.integrators import get_integrator
from iqv_vessel_sim.sim.plant import Plant

from e2e_util import describe, max_rel_diff, offline_metrics, run_nodes

SETS = ["duration=20"]
TRACKING = ("MIA_xE", "MIA_yE", "MIA_psie", "MIA_xe", "MIA_ye", "RMS_e")
REL = 1e-9


def _close(a: float, b: float, scale: float) -> bool:
    return abs(a - b) <= REL * max(abs(b), scale)


@pytest.mark.timeout(240)
def test_real_time_run_is_the_sampled_loop_with_the_misses_held(tmp_path, record_property):
    res = run_nodes("kambara_cycloid_var", tmp_path, SETS, pacing="realtime", real_time_factor=1.0)
    assert res.ok, describe(res)
    stats = res.sim_stats
    misses = int(stats["deadline_misses"])
    rtf = float(stats["real_time_factor"])
    record_property("deadline_misses", misses)
    print(
        f"real time: {stats['steps']} steps, factor {rtf:.4f}, deadline misses {misses}, "
        f"overruns {stats['overruns']}, controller p50/p99 {res.controller_stats.get('latency_p50_us')}/"
        f"{res.controller_stats.get('latency_p99_us')} us"
    )
    assert int(stats["steps"]) == res.scenario.steps, stats
    assert rtf <= 1.01, stats  # paced at 1.0: load can only make it slower, never faster

    sc = res.scenario
    s = res.series.series
    n = len(s["t"])
    assert n == sc.steps + 1
    cmd = np.column_stack([s["tau_u"], s["tau_r"]])
    applied = np.column_stack([s["tau_u_applied"], s["tau_r_applied"]])
    tau_scale = float(np.max(np.abs(cmd)))

    # 1. every applied wrench is the step's own answer, or the previous one held
    held = 0
    for k in range(n - 1):  # the last sample's wrench is never integrated
        if np.array_equal(applied[k], cmd[k]):
            continue
        assert k > 0 and np.array_equal(applied[k], applied[k - 1]), (k, applied[k], cmd[k], applied[k - 1])
        held += 1
    print(f"held steps {held}, deadline misses {misses}")
    # each held step is a counted miss, and each miss a held step (a miss at t_n holds a wrench never integrated)
    assert held <= misses <= held + 1, (held, misses)

    # 2. the plant integrated what it applied: one step from each recorded state gives the next
    plant = Plant(sc.vessel, sc.disturbance, sc.current)
    step = get_integrator(sc.integrator)
    states = np.column_stack([s[k] for k in ("x", "y", "psi", "u", "v", "r")])
    for k in range(n - 1):
        t_k = k * sc.dt
        nxt = step(plant.derivative, t_k, list(states[k]), sc.dt, applied[k][0], applied[k][1])
        want = states[k + 1]
        assert abs(wrap_angle(nxt[2] - want[2])) <= 1e-9, (k, "psi", nxt[2], want[2])
        for i in (0, 1, 3, 4, 5):
            assert _close(nxt[i], want[i], 1e-3), (k, i, nxt[i], want[i])

    # 3. the controller computed the sampled law from the odometry it was given
    controller = sc.make_controller()
    refgen = ReferenceGenerator(sc.trajectory, initial_heading=sc.start_pose[2])
    ctrl_states = None
    for k in range(n):
        x, y, psi, u, v, r = states[k]
        um, vm = sensed_velocity(controller.measured_velocity, sc.current, psi, u, v)
        out = controller.sampled_step(x, y, psi, um, vm, r, refgen(k * sc.dt), ctrl_states, sc.dt)
        ctrl_states = out.states
        assert _close(out.tau_u, cmd[k][0], tau_scale) and _close(out.tau_r, cmd[k][1], tau_scale), (
            k,
            (out.tau_u, out.tau_r),
            tuple(cmd[k]),
        )

    # 4. reported, not asserted: how far the held steps moved the tracking metrics
    offline = offline_metrics("kambara_cycloid_var", SETS)
    worst, key = max_rel_diff({k: res.metrics[k] for k in TRACKING}, {k: offline[k] for k in TRACKING})
    record_property("tracking_rel_diff", worst)
    print(f"tracking metrics within {worst:.3g} of the offline run ({key}) after {held} held steps")
    assert all(math.isfinite(v) for v in res.metrics.values())
    if held == 0:
        assert max_rel_diff(res.metrics, offline)[0] <= REL
