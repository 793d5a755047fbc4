"""Recordings made without running nodes: an offline engine run encoded as the node set's messages.

The messages are built with ``iqv_vessel_sim.ros.conversions`` (the encoders the
nodes use) and serialized by rclpy, so a file written here has the same
content as a recording of the node set playing that run in lockstep.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from rclpy.serialization import serialize_message

from iqv_metrics.bag.reader import build_manifest
from iqv_metrics.bag.writer import QosProfile, Rosbag2McapWriter
from iqv_metrics.offline.engine import RunResult, run
from iqv_metrics.scenario import Scenario, load_scenario
from iqv_vessel_sim import frames
from iqv_vessel_sim.ros import conversions as conv

from procs import ROOT

STATE = ("t", "x", "y", "psi", "u", "v", "r", "tau_u_applied", "tau_r_applied")


def short_scenario(name: str = "sirene_linear_const", duration: float = 20.0, **sets: Any) -> Scenario:
    items = [f"duration={duration}"] + [f"{k}={v}" for k, v in sets.items()]
    return load_scenario(ROOT / "config" / "scenarios" / f"{name}.yaml", items)


def write_run(
    path: Path,
    scenario: Scenario,
    result: RunResult | None = None,
    *,
    convention: str = frames.ENU,
    chunk_size: int = 64 * 1024,
    log_period_ns: int = 1_000_000,
    with_clock: bool = True,
    finish: bool = True,
    extra: Callable[[Rosbag2McapWriter], None] | None = None,
) -> RunResult:
    """Write ``result`` (default: run(scenario)) as odom, controller/internals, wrench_applied, /clock.

    Per-thruster signals of a plant_thrusters run (``thrust_*``) are not the controller's: left out.
    ``extra(writer)`` may add more topics before the file is finished."""
    if result is None:
        result = run(scenario)
    s = result.series
    names = [k for k in s if k not in STATE and not k.startswith("thrust_")]
    world, body = frames.DEFAULT_WORLD_FRAME[convention], frames.DEFAULT_BODY_FRAME[convention]
    odom = conv.new_odometry(world, body)
    internals = conv.new_named_scalars(names)
    applied = conv.new_wrench(body)
    dt_ns = int(round(scenario.dt * 1e9))
    qos = [QosProfile(history="keep_last", depth=100, durability="transient_local")]
    w = Rosbag2McapWriter(path, chunk_size=chunk_size)
    w.add_manifest(build_manifest(scenario, "synthetic"), "synthetic: true\n")
    ch_clock = w.add_topic("/clock", "rosgraph_msgs/msg/Clock", offered_qos_profiles=[QosProfile(depth=1)])
    ch_odom = w.add_topic("/odom", "nav_msgs/msg/Odometry", offered_qos_profiles=qos)
    ch_int = w.add_topic("/controller/internals", "sensor_msgs/msg/JointState", offered_qos_profiles=qos)
    ch_app = w.add_topic("/wrench_applied", "geometry_msgs/msg/WrenchStamped", offered_qos_profiles=qos)
    log = 1_700_000_000_000_000_000
    for k in range(len(s["t"])):
        ns = int(round(s["t"][k] / scenario.dt)) * dt_ns  # t_k = k dt, also when rows were left out
        if with_clock:
            w.write(ch_clock, serialize_message(conv.make_clock(ns)), log, log, k + 1)
        conv.fill_odometry(odom, ns, convention, s["x"][k], s["y"][k], s["psi"][k], s["u"][k], s["v"][k], s["r"][k])
        w.write(ch_odom, serialize_message(odom), log + 1000, log, k + 1)
        conv.fill_named_scalars(internals, ns, [s[n][k] for n in names])
        w.write(ch_int, serialize_message(internals), log + 2000, log, k + 1)
        conv.fill_wrench(applied, ns, convention, s["tau_u_applied"][k], s["tau_r_applied"][k])
        w.write(ch_app, serialize_message(applied), log + 3000, log, k + 1)
        log += log_period_ns
    if extra is not None:
        extra(w)
    if finish:
        w.finish()
    else:
        w.flush()
        w._stream.close()  # abandon the file as a killed process would (no summary)
    return result
