"""The parameters several nodes share, declared once (iqv_vessel_sim.schema), and ``node_block``.

Each node's parameters are one ``Block`` (its module's ``*_NODE``): the node declares every field
with a ``ParameterDescriptor`` (``iqv_vessel_sim.ros.node_support.declare_block``: description with
the unit, range, read-only unless ``runtime``), the node set writes its parameter files against it
and docs/configuration.md's node tables are written from it (tools/config_tables.py).

Pure: no rclpy, so the node set and the docs generator read the blocks without starting a node.
"""

from __future__ import annotations

from dataclasses import replace

from iqv_vessel_sim import frames
from iqv_vessel_sim.model import VESSEL
from iqv_vessel_sim.schema import Block, Field

#: vessel_file, vessel_overrides, damping_model: the simulator's, the controller's, the allocator's and the
#: manoeuvre node's vessel (iqv_vessel_sim.vessel_setup builds it).
VESSEL_PARAMETERS = Block(
    "vessel parameters",
    (
        replace(VESSEL["file"], name="vessel_file"),
        Field(
            "vessel_overrides",
            "",
            "YAML",
            "Per-parameter overrides of the vessel file as a YAML mapping string, e.g. '{m11: 180.0}' "
            "(SI units of the vessel file); empty for none.",
            kind="string",
        ),
        VESSEL["damping_model"],
    ),
)

#: frame_convention, world_frame_id, body_frame_id (frames.resolve_frame_ids).
FRAME_PARAMETERS = Block(
    "frame parameters",
    (
        Field(
            "frame_convention",
            frames.ENU,
            "",
            "Frame convention of the published messages: 'enu' (REP-103/105: odom, base_link) or 'ned' "
            "(draft REP-156: odom_ned, base_link_frd). Received messages are read by their frame ids.",
            kind="choice",
            choices=frames.CONVENTIONS,
        ),
        Field(
            "world_frame_id",
            "",
            "",
            "World frame id of published poses; empty for the convention's default (odom / odom_ned). "
            "An id ending in '_ned' is read as NED.",
            kind="string",
        ),
        Field(
            "body_frame_id",
            "",
            "",
            "Body frame id; empty for the convention's default (base_link / base_link_frd). An id ending in "
            "'_frd' is read as FRD.",
            kind="string",
        ),
    ),
)

#: The wall period of a node's /diagnostics (every node that reports).
DIAGNOSTICS_PERIOD = Field("diagnostics_period", 1.0, "s", "Wall period of /diagnostics.", minimum=0.01, maximum=3600.0)

#: The most /tf transforms per wall-clock second the simulator publishes (Hz).
TF_MAX_RATE = 60.0

#: The simulator's viewer topics (iqv_vessel_sim.ros.viz.VesselViz).
VIEWER_PARAMETERS = Block(
    "viewer parameters",
    (
        Field(
            "publish_tf",
            True,
            "",
            "Publish each odometry pose on /tf (world -> body frame) when tf2_msgs is installed.",
            kind="bool",
        ),
        Field("outline_length", 1.5, "m", "Hull length of the vessel_marker outline.", minimum=0.01),
        Field("outline_beam", 0.8, "m", "Hull beam of the vessel_marker outline.", minimum=0.01),
        Field(
            "tf_max_rate",
            TF_MAX_RATE,
            "Hz",
            "Most /tf transforms per wall-clock second (0: one per odometry message).",
            minimum=0.0,
        ),
    ),
)

#: Reliability choices of an odometry subscription (node_support.odometry_qos).
ODOMETRY_RELIABILITY = ("reliable", "best_effort")

# The one-commander rule's parameters (iqv_vessel_sim.commander), in the simulator and the allocator.
COMMANDER = Field(
    "commander",
    "",
    "",
    "Fully qualified name of the node that must be on wrench_cmd for its commands to be "
    "accepted (e.g. /iqv_controller); empty: any, while the commands come as one sequence.",
    kind="string",
)


def graph_check_period(checked: str) -> Field:
    """How often the node reads wrench_cmd's publishers from the graph; ``checked``: what it checks per message."""
    return Field(
        "graph_check_period",
        0.1,
        "s",
        f"Wall period of reading the publishers of wrench_cmd from the graph (the {checked} checked per message).",
        minimum=0.005,
        maximum=60.0,
    )


def odom_reliability(description: str) -> Field:
    """The ``odom_reliability`` parameter of a node that subscribes odometry."""
    return Field("odom_reliability", "reliable", "", description, kind="choice", choices=ODOMETRY_RELIABILITY)


def node_block(name: str, description: str, *parts: Block | Field) -> Block:
    """One node's parameters: the fields of ``parts`` (blocks or single fields) in declaration order."""
    fields: list[Field] = []
    for part in parts:
        fields.extend(part.fields if isinstance(part, Block) else (part,))
    return Block(name, tuple(fields), description)
