"""The controller package's node parameters, declared once (iqv_vessel_sim.schema).

``CONTROLLER_NODE`` (controller_node; its ``gains.*`` parameters are the gains blocks' fields,
IQV_GAINS or CL_GAINS by controller_type), ``ALLOCATOR_NODE`` (thrust_allocator_node) and
``MANOEUVRE_NODE`` (manoeuvre_node). Each node declares every field
(iqv_vessel_sim.ros.node_support.declare_block); docs/configuration.md lists them
(tools/config_tables.py). Pure: no rclpy.
"""

from __future__ import annotations

from dataclasses import replace

from iqv_controller.factory import CONTROLLER_OPTIONS
from iqv_vessel_sim.node_parameters import (
    COMMANDER,
    DIAGNOSTICS_PERIOD,
    FRAME_PARAMETERS,
    VESSEL_PARAMETERS,
    graph_check_period,
    node_block,
    odom_reliability,
)
from iqv_vessel_sim.schema import Field
from iqv_vessel_sim.thrusters import ALLOCATOR_WEIGHTS

#: The prefix of the gain parameters (gains.<name>, the fields of the controller type's gains block).
GAINS_PREFIX = "gains."

#: Limits a parameter update may change at run time (validated by RuntimeConfig, applied after the set);
#: 0.0 for max_speed/max_yaw_rate means "from the vessel file".
RUNTIME_LIMIT_FIELDS = (
    Field(
        "odom_timeout",
        0.5,
        "s",
        "Odometry older than this (node clock: sim time with use_sim_time) gives a zero wrench, or is dropped"
        " when stamped before the last answer; no odometry for this long after a non-zero command gives a "
        "zero wrench.",
        minimum=0.001,
        maximum=1e12,
        runtime=True,
    ),
    Field(
        "reference_timeout",
        0.5,
        "s",
        "An odometry stamp this far past the end of the newest reference window (or waiting this long for a "
        "first reference) gives a zero wrench.",
        minimum=0.001,
        maximum=1e12,
        runtime=True,
    ),
    Field(
        "max_speed",
        0.0,
        "m/s",
        "Odometry with |(u, v)| above this is rejected; 0: plausibility_margin x |(u_max, v_max)| of the vessel file.",
        minimum=0.0,
        maximum=1e12,
        runtime=True,
    ),
    Field(
        "max_yaw_rate",
        0.0,
        "rad/s",
        "Odometry with |r| above this is rejected; 0: plausibility_margin x the vessel's steady turn rate at "
        "tau_r_max.",
        minimum=0.0,
        maximum=1e12,
        runtime=True,
    ),
    Field(
        "max_position",
        10000000.0,
        "m",
        "Odometry or reference with |x| or |y| above this is rejected.",
        minimum=0.001,
        maximum=1e12,
        runtime=True,
    ),
    Field(
        "max_position_jump",
        5.0,
        "m",
        "A position step beyond max_speed x dt plus this between consecutive odometry samples makes the "
        "sample an outlier.",
        minimum=0.0,
        maximum=1e12,
        runtime=True,
    ),
    Field(
        "max_stamp_jump",
        1.0,
        "s",
        "An odometry stamp this far past the last one (or any earlier stamp) makes the sample an outlier.",
        minimum=0.001,
        maximum=1e12,
        runtime=True,
    ),
    Field(
        "outlier_reset_samples",
        3,
        "samples",
        "Consecutive outliers consistent with each other that reset the controller states and follow the new stream.",
        kind="integer",
        minimum=1,
        maximum=1000,
        runtime=True,
    ),
    Field(
        "max_reference_jump",
        1.0,
        "m",
        "A reference window overlapping the current one must agree with it to this at its first stamp.",
        minimum=0.001,
        maximum=1e12,
        runtime=True,
    ),
    Field(
        "max_command_ratio",
        1000.0,
        "1",
        "An unsaturated command above this x the vessel's thrust limit is absurd: zero wrench, states reset.",
        minimum=0.001,
        maximum=1e12,
        runtime=True,
    ),
    Field(
        "max_future_stamp",
        60.0,
        "s",
        "Odometry stamped this far after the node clock is dropped, once the clock runs (use_sim_time off, or"
        " a /clock received); raise it with a large clock_every.",
        minimum=0.001,
        maximum=1e12,
        runtime=True,
    ),
    Field(
        "max_clock_offset",
        1.0,
        "s",
        "Odometry stamps further than this from the node clock are reported as a clock offset.",
        minimum=0.001,
        maximum=1e12,
        runtime=True,
    ),
)

_OPTIONS = CONTROLLER_OPTIONS

CONTROLLER_NODE = node_block(
    "controller_node",
    "controller_node (iqv_controller): IQV or CL, a lifecycle node; gains.* are the gains block's fields.",
    VESSEL_PARAMETERS,
    Field(
        "autostart",
        True,
        "",
        "Configure and activate at start-up (the simulator runs, lockstep); false: wait "
        "for the lifecycle services (change_state configure, activate).",
        kind="bool",
    ),
    _OPTIONS["W"],
    replace(_OPTIONS["type"], name="controller_type"),
    Field(
        "gains_file",
        "",
        "",
        "A gains file (config/gains/*.yaml, e.g. kambara_iqv_eq70.yaml, or iqv-tune's gains.yaml): the "
        "default of every gains.* parameter; a gains.* parameter given as well overrides it. Empty: none.",
        kind="string",
    ),
    _OPTIONS["anti_windup"],
    _OPTIONS["saturation"],
    _OPTIONS["sampled_order"],
    _OPTIONS["integral_init"],
    _OPTIONS["error_rotation"],
    _OPTIONS["measured_velocity"],
    Field(
        "current",
        (0.0, 0.0),
        "m/s",
        "Ocean current [V_x, V_y] (NED) the controller assumes with measured_velocity = water.",
        kind="vector",
        length=2,
    ),
    Field(
        "sample_period",
        0.03,
        "s",
        "Controller sample period dt (the Euler step of its states); equal to the "
        "simulator's dt and the trajectory's sample_period.",
        minimum=1e-6,
        maximum=10.0,
    ),
    Field(
        "plausibility_margin",
        3.0,
        "1",
        "Factor on the vessel file's speed limits and steady turn rate for the default max_speed and max_yaw_rate.",
        minimum=1.0,
        maximum=1000.0,
    ),
    *RUNTIME_LIMIT_FIELDS,
    odom_reliability(
        "Reliability of the odometry subscription: 'reliable' (the simulator; "
        "lockstep needs it) or 'best_effort' (many INS/GNSS drivers publish best "
        "effort)."
    ),
    Field(
        "odom_qos_depth",
        1000,
        "messages",
        "Keep-last depth of the odom subscription: bounded (~0.8 kB a message), and deep "
        "enough that a burst of flooded messages does not push a real sample out before "
        "the node takes them (docs/controller.md, flooded input).",
        kind="integer",
        minimum=1,
        maximum=100000,
    ),
    Field(
        "qos_depth",
        100,
        "messages",
        "Keep-last depth of wrench_cmd and controller/internals.",
        kind="integer",
        minimum=1,
        maximum=100000,
    ),
    Field(
        "wait_for_subscribers",
        0,
        "subscriptions",
        "Answer the first odometry only once controller/internals has this many "
        "matched subscriptions (recorders), so that no sample is lost.",
        kind="integer",
        minimum=0,
        maximum=100,
    ),
    Field("publish_internals", True, "", "Publish controller/internals every sample.", kind="bool"),
    DIAGNOSTICS_PERIOD,
    FRAME_PARAMETERS,
)

ALLOCATOR_NODE = node_block(
    "thrust_allocator_node",
    "thrust_allocator_node (iqv_controller): on a real vessel, wrench_cmd to per-thruster commands.",
    VESSEL_PARAMETERS,
    ALLOCATOR_WEIGHTS,
    Field(
        "command_timeout",
        0.5,
        "s",
        "No accepted wrench_cmd for this long (steady wall clock) -> every "
        "thruster commanded to 0 N until a fresh command arrives.",
        minimum=1e-3,
        maximum=3600.0,
        runtime=True,
    ),
    Field(
        "thruster_topic",
        "thrusters/{name}/cmd",
        "",
        "Command topic of each thruster; {name} is the thruster's name in the vessel file.",
        kind="string",
    ),
    Field(
        "qos_depth",
        10,
        "messages",
        "Keep-last depth of the thruster and wrench topics.",
        kind="integer",
        minimum=1,
        maximum=100000,
    ),
    COMMANDER,
    graph_check_period("sequence numbers are"),
    Field(
        "max_future_stamp",
        60.0,
        "s",
        "A wrench_cmd stamped further ahead of the node clock is dropped (not judged while "
        "the clock reads 0: use_sim_time without /clock).",
        minimum=1e-3,
        maximum=1e9,
        runtime=True,
    ),
    Field(
        "stamp_reset_commands",
        3,
        "commands",
        "Consecutive out-of-order commands, going forward among themselves, that are followed "
        "as a new time base (so that no stamp can lock the commander out).",
        kind="integer",
        minimum=1,
        maximum=1000,
    ),
    DIAGNOSTICS_PERIOD,
    FRAME_PARAMETERS,
)

MANOEUVRE_NODE = node_block(
    "manoeuvre_node",
    "manoeuvre_node (iqv_controller): open-loop manoeuvres on wrench_cmd, for identification recordings.",
    VESSEL_PARAMETERS,
    FRAME_PARAMETERS,
    Field(
        "plan",
        "",
        "YAML",
        "The manoeuvres as a YAML list, e.g. '[{programme: prbs, duration: 120, period: 4}]' (keys in "
        "docs/identification.md); empty: every programme, 360 s.",
        kind="string",
    ),
    Field("sample_period", 0.05, "s", "Period of wrench_cmd.", minimum=0.001, maximum=1.0),
    Field(
        "odom_timeout",
        0.5,
        "s",
        "Odometry older than this (or none yet) gives zero wrench.",
        minimum=0.01,
        maximum=60.0,
    ),
    odom_reliability("QoS reliability of the odom subscription."),
    DIAGNOSTICS_PERIOD,
)
