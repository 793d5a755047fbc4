"""vessel_sim_node's parameters, declared once (iqv_vessel_sim.schema): ``SIM_NODE``.

The fields a scenario file shares with the node (dt, start_pose, the actuators block, ...) are the
scenario's own (iqv_vessel_sim.sim.settings); the rest are the node's. ``plant_scale.<key>`` are
factors (> 0, default 1) of the simulated plant's inertia and damping parameters, applied after
vessel_overrides and damping_model, as the scenario's ``vessel.plant_scale`` is: e.g.
``--ros-args -p plant_scale.m11:=1.2 -p plant_scale.N_r:=0.8``, or in a parameter file
``plant_scale: {m11: 1.2, N_r: 0.8}``. Pure: no rclpy.
"""

from __future__ import annotations

from dataclasses import replace

from iqv_vessel_sim.model import PACKED_KEYS
from iqv_vessel_sim.node_parameters import (
    COMMANDER,
    DIAGNOSTICS_PERIOD,
    FRAME_PARAMETERS,
    VESSEL_PARAMETERS,
    VIEWER_PARAMETERS,
    graph_check_period,
    node_block,
)
from iqv_vessel_sim.schema import Field
from iqv_vessel_sim.sim.settings import ACTUATORS, SIMULATION
from iqv_vessel_sim.thrusters import ALLOCATOR_WEIGHTS

PACING_MODES = ("lockstep", "realtime")
#: The parameter of each plant_scale factor: plant_scale.<inertia or damping key>.
PLANT_SCALE_PREFIX = "plant_scale."


def _scale(key: str) -> Field:
    return Field(
        f"{PLANT_SCALE_PREFIX}{key}",
        1.0,
        "1",
        f"Factor of the simulated plant's {key} (after vessel_overrides and damping_model; the scenario's "
        "vessel.plant_scale).",
        minimum=0.0,
        exclusive_minimum=True,
    )


_RUN = (
    Field(
        "duration",
        0.0,
        "s",
        "Run length; the node stops advancing after t_n, n = round(duration/dt). 0 runs forever.",
        minimum=0.0,
    ),
    SIMULATION["start_pose"],
    SIMULATION["start_velocity"],
    Field(
        "disturbance",
        "",
        "YAML, N and N m",
        "Body-frame disturbance f_E as a YAML string, the scenario's 'disturbance' block "
        "(type none | constant with f_u, f_v, f_r | sinusoids); empty for none.",
        kind="string",
    ),
    Field(
        "current",
        (0.0, 0.0),
        "m/s",
        "Constant ocean current [V_x, V_y] in the NED earth frame.",
        kind="vector",
        length=2,
    ),
    SIMULATION["integrator"],
    SIMULATION["plant_saturation"],
    SIMULATION["control_period"],
    *ACTUATORS.fields,
    Field(
        "sensors",
        "",
        "YAML, SI units",
        "The scenario's sensors block as a YAML string (noise, drift, latency, dropout, seed); empty: odom is "
        "the true state.",
        kind="string",
    ),
    Field(
        "plant_thrusters",
        False,
        "",
        "Run the command through the vessel file's thrusters: allocation (the allocator of "
        "thrust_allocator_node) and each thruster's first-order lag, after the optional "
        "plant_saturation box; wrench_applied then shows the achieved wrench.",
        kind="bool",
    ),
    replace(ALLOCATOR_WEIGHTS["yaw_weight"], name="thruster_yaw_weight"),
    replace(ALLOCATOR_WEIGHTS["sway_weight"], name="thruster_sway_weight"),
)

_PACING = (
    Field(
        "pacing",
        "lockstep",
        "",
        "lockstep: advance when the command for the current step has arrived; realtime: "
        "one step every dt / real_time_factor wall seconds.",
        kind="choice",
        choices=PACING_MODES,
    ),
    Field(
        "real_time_factor",
        1.0,
        "1",
        "Sim seconds per wall second in realtime pacing.",
        minimum=1e-3,
        maximum=1e4,
    ),
    Field(
        "real_time_deadline",
        "wait",
        "",
        "Realtime: what a step does when its command has not arrived by its deadline. wait: "
        "wait for the command (up to command_timeout wall s), slipping the schedule: the run "
        "equals lockstep, the factor is at most the requested one and the achieved factor is "
        "reported; hold: step on time with the last command (a real vessel's timing: a "
        "deadline miss, and a late command is dropped).",
        kind="choice",
        choices=("wait", "hold"),
    ),
    Field(
        "command_timeout",
        1.0,
        "s",
        "Failsafe. Lockstep (and realtime with real_time_deadline wait): wall time "
        "to wait for the command of a step before integrating it with zero thrust. "
        "Realtime (hold): once the last accepted command is older than this (sim "
        "time), zero thrust until a fresh one.",
        minimum=1e-3,
        maximum=3600.0,
        runtime=True,
    ),
    COMMANDER,
    graph_check_period("matched-publisher count and sequence numbers are"),
    Field(
        "real_time_tolerance",
        0.05,
        "1",
        "Realtime: warn (log and /diagnostics) when the factor achieved over a "
        "diagnostics period is below real_time_factor * (1 - this).",
        minimum=0.0,
        maximum=1.0,
    ),
)

_HANDSHAKE = (
    Field(
        "wait_for_controller",
        True,
        "",
        "Start-up handshake: re-publish t_0 until a command answers it.",
        kind="bool",
    ),
    Field(
        "wait_for_subscribers",
        0,
        "subscriptions",
        "Start-up handshake: also wait until odom (and odom_true, counted together) has this many "
        "matched subscriptions (the controller and any recorders), so that no sample is lost.",
        kind="integer",
        minimum=0,
        maximum=100,
    ),
    Field(
        "wait_for_applied_subscribers",
        0,
        "subscriptions",
        "Start-up handshake: also wait until wrench_applied has this many matched subscriptions "
        "(the recorders, and the controller with anti_windup): a subscription that matches after "
        "qos_depth steps would miss the first samples.",
        kind="integer",
        minimum=0,
        maximum=100,
    ),
    Field(
        "startup_republish_period",
        0.2,
        "s",
        "Wall period of re-publishing t_0 during the handshake.",
        minimum=1e-3,
        maximum=60.0,
        runtime=True,
    ),
    Field(
        "qos_depth",
        100,
        "messages",
        "Keep-last depth of odom, odom_true and wrench_applied (reliable, volatile).",
        kind="integer",
        minimum=1,
        maximum=100000,
    ),
    Field(
        "clock_every",
        1,
        "steps",
        "Publish /clock every this many steps (1: every step; odometry is always "
        "published every step and carries the exact stamp).",
        kind="integer",
        minimum=1,
        maximum=1000,
    ),
)

SIM_NODE = node_block(
    "vessel_sim_node",
    "vessel_sim_node (iqv_vessel_sim): the simulated vessel.",
    VESSEL_PARAMETERS,
    *(_scale(k) for k in PACKED_KEYS),
    SIMULATION["dt"],
    *_RUN,
    *_PACING,
    *_HANDSHAKE,
    DIAGNOSTICS_PERIOD,
    FRAME_PARAMETERS,
    VIEWER_PARAMETERS,
)


def plant_scale_factors(values: dict[str, object]) -> dict[str, float]:
    """{key: factor} of the plant_scale.<key> parameters that differ from 1 (``values``: SIM_NODE's)."""
    out: dict[str, float] = {}
    for key in PACKED_KEYS:
        factor = float(values.get(PLANT_SCALE_PREFIX + key, 1.0))  # type: ignore[arg-type]
        if factor != 1.0:
            out[key] = factor
    return out
