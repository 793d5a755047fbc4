"""Real-time-paced runs through separate processes: 20 s at factor 1.0 holding the last command on a
missed deadline (a real vessel's timing), and x10 waiting for each step's command.

Stated tolerance: with the command held over each step, a step whose command
arrived in time is exactly the lockstep step, so a run without deadline
misses equals the offline sampled run (1e-9); every miss holds the previous
command for one step. The tracking metrics (MIA of x_E, y_E, psi_e, x_e, y_e
and RMS) must stay within 2 % of the offline run whatever the misses, and
the misses are reported.
"""
from __future__ import annotations

from e2e_util import describe, max_rel_diff, offline_metrics, run_nodes

SETS = ["duration=20"]
TRACKING = ("MIA_xE", "MIA_yE", "MIA_psie", "MIA_xe", "MIA_ye", "RMS_e")


def test_real_time_run_tracks_like_the_offline_run(tmp_path, record_property):
    res = run_nodes("kambara_cycloid_var", tmp_path, SETS, pacing="realtime", real_time_factor=1.0,
                    param_overrides={"sim": {"real_time_deadline": "hold"}})
    assert res.ok, describe(res)
    s = res.sim_stats
    misses = int(s["deadline_misses"])
    record_property("deadline_misses", misses)
    rtf = float(s["real_time_factor"])
    print(f"real time: {s['steps']} steps, factor {rtf:.4f}, deadline misses {misses}, overruns {s['overruns']}, "
          f"controller p50/p99 {res.controller_stats.get('latency_p50_us')}/{res.controller_stats.get('latency_p99_us')} us")
    assert 0.8 < rtf <= 1.01, s  # paced at 1.0: never faster; slower only when timer ticks come late (load)
    offline = offline_metrics("kambara_cycloid_var", SETS)
    worst, key = max_rel_diff({k: res.metrics[k] for k in TRACKING}, {k: offline[k] for k in TRACKING})
    print(f"tracking metrics within {worst:.3g} of the offline run ({key})")
    assert worst <= 0.02, (key, res.metrics[key], offline[key], misses)
    if misses == 0:
        assert max_rel_diff(res.metrics, offline)[0] <= 1e-9


def test_fast_real_time_waits_for_commands_and_equals_the_offline_run(tmp_path):
    """x10 (a step every 3 ms): a step whose command is late waits for it, so the plant never runs a step
    without its command; the run equals the offline sampled run and the achieved factor is reported."""
    sets = ["duration=10"]
    res = run_nodes("kambara_cycloid_var", tmp_path, sets, pacing="realtime", real_time_factor=10.0,
                    param_overrides={"sim": {"diagnostics_period": 0.2}})
    assert res.ok, describe(res)
    s = res.sim_stats
    print(f"x10 (wait): factor {s['real_time_factor']}, deadline misses {s['deadline_misses']}, "
          f"slipped {s['slipped_s']} s")
    assert 0.0 < float(s["real_time_factor"]) <= 10.0 * 1.01, s
    assert int(s["timeouts"]) == 0 and int(s["failsafe_steps"]) == 0, s
    worst, key = max_rel_diff(res.metrics, offline_metrics("kambara_cycloid_var", sets))
    assert worst <= 1e-9, key
