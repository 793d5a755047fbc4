"""trajectory_node's parameters, declared once (iqv_vessel_sim.schema): ``TRAJECTORY_NODE``.

The node declares every field (iqv_vessel_sim.ros.node_support.declare_block), docs/configuration.md
lists them (tools/config_tables.py). Pure: no rclpy.
"""

from __future__ import annotations

from iqv_vessel_sim.node_parameters import FRAME_PARAMETERS, node_block, odom_reliability
from iqv_vessel_sim.schema import Field

TRAJECTORY_NODE = node_block(
    "trajectory_node",
    "trajectory_node (iqv_trajectory): the reference with its derivatives.",
    Field(
        "trajectory",
        "{type: cycloid}",
        "YAML, m, m/s, rad/s",
        "The trajectory as a YAML mapping string, the scenario's 'trajectory' block: type "
        "(linear | cycloid | circle | figure_eight) and its parameters, NED, SI units.",
        kind="string",
    ),
    Field(
        "sample_period",
        0.03,
        "s",
        "Spacing of the samples, t_j = j sample_period; equal to the simulator's dt.",
        minimum=1e-6,
        maximum=10.0,
    ),
    Field(
        "preview_samples", 200, "samples", "Samples per published window.", kind="integer", minimum=2, maximum=100000
    ),
    Field(
        "publish_every",
        150,
        "samples",
        "A new window after the clock moved this many samples past the last one's start "
        "(at most preview_samples - back_samples - 1).",
        kind="integer",
        minimum=1,
        maximum=100000,
    ),
    Field(
        "back_samples",
        2,
        "samples",
        "Samples before the current time in each window.",
        kind="integer",
        minimum=0,
        maximum=100000,
    ),
    Field(
        "initial_heading",
        0.0,
        "rad",
        "Heading psi_d held while the desired speed is zero before any defined heading (NED; "
        "the experiment passes the start heading).",
    ),
    Field(
        "start_time",
        0.0,
        "s",
        "Stamp of the trajectory's t = 0 (sim time starts at 0). Without use_sim_time, 0 means the moment the "
        "node starts.",
        minimum=0.0,
    ),
    Field(
        "publish_path",
        True,
        "",
        "Also publish reference_path (nav_msgs/Path) and reference_marker (visualization_msgs/Marker).",
        kind="bool",
    ),
    Field(
        "anchor_to_vessel",
        False,
        "",
        "Start the trajectory where the vessel is: wait for the first odometry on 'odom' and join the path "
        "from its position and velocity at its stamp with a C^3 septic over join_duration (publishes "
        "nothing until then). False: the path from t = 0, odometry not read.",
        kind="bool",
    ),
    Field(
        "join_duration",
        10.0,
        "s",
        "Duration of the join from the vessel's state into the path (anchor_to_vessel); long enough for the "
        "vessel to cover the gap at a speed it can reach.",
        minimum=1e-6,
        maximum=1e6,
    ),
    odom_reliability(
        "Reliability of the odom subscription used by anchor_to_vessel: 'reliable' (the simulator) or "
        "'best_effort' (many INS/GNSS drivers)."
    ),
    FRAME_PARAMETERS,
)
