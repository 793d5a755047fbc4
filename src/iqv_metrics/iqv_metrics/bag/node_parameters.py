"""The bag nodes' parameters, declared once (iqv_vessel_sim.schema): ``RECORDER_NODE`` (recorder_node)
and ``REPLAY_NODE`` (replay_node).

The node declares every field (iqv_vessel_sim.ros.node_support.declare_block), docs/configuration.md
lists them (tools/config_tables.py). Pure: no rclpy.
"""

from __future__ import annotations

from iqv_vessel_sim.node_parameters import node_block, odom_reliability
from iqv_vessel_sim.schema import Field

#: Values of recorder_node's qos_reliability, qos_durability and compression.
RELIABILITIES = ("auto", "reliable", "best_effort")
DURABILITIES = ("auto", "volatile", "transient_local")
COMPRESSIONS = ("none", "zstd", "lz4")

RECORDER_NODE = node_block(
    "recorder_node",
    "recorder_node (iqv_metrics): the node set's topics into one MCAP file.",
    Field(
        "output",
        "",
        "path",
        "MCAP file to write (default iqv_<date-time>.mcap in the working directory).",
        kind="string",
    ),
    Field("topics", (), "", "Topics to record (default: every topic of the node set).", kind="strings"),
    Field(
        "all_topics",
        False,
        "",
        "Also record every other topic discovered (except /rosout, /parameter_events).",
        kind="bool",
    ),
    Field("overwrite", False, "", "Replace an existing output file (default: refuse).", kind="bool"),
    Field(
        "chunk_size",
        768 * 1024,
        "bytes",
        "MCAP chunk size; a chunk is written when full.",
        kind="integer",
        minimum=1,
        maximum=2**31,
    ),
    Field(
        "flush_interval", 1.0, "s", "At the latest, write the open chunk after this long.", minimum=1e-3, maximum=3600.0
    ),
    Field("compression", "none", "", "Chunk compression.", kind="choice", choices=COMPRESSIONS),
    Field("fsync", False, "", "Also fsync the file at every flush (survives power loss; slower).", kind="bool"),
    Field("qos_depth", 1000, "messages", "Subscription queue depth.", kind="integer", minimum=1, maximum=100000),
    Field(
        "qos_reliability",
        "auto",
        "",
        "Subscription reliability for every topic: auto adapts to the publishers, as rosbag2.",
        kind="choice",
        choices=RELIABILITIES,
    ),
    Field(
        "qos_durability",
        "auto",
        "",
        "Subscription durability for every topic: auto adapts to the publishers.",
        kind="choice",
        choices=DURABILITIES,
    ),
    Field("scenario_file", "", "path", "Scenario YAML whose manifest goes into the file (optional).", kind="string"),
    Field("scenario_set", (), "", "dotted.key=value overrides applied to scenario_file.", kind="strings"),
    Field(
        "vessel_file", "", "path", "Vessel YAML for the manifest when there is no scenario (optional).", kind="string"
    ),
    Field(
        "manifest_file",
        "",
        "path",
        "JSON {manifest: {...}, scenario_yaml: text} to store (written by iqv-experiment; takes precedence over "
        "scenario_file).",
        kind="string",
    ),
    Field("discovery_period", 0.1, "s", "How often to look for new publishers.", minimum=1e-3, maximum=60.0),
    odom_reliability(
        "Reliability of the odom subscription: reliable (the node set) or best_effort "
        "(matches any publisher, e.g. an INS driver; volatile durability then), as the "
        "controller's. qos_reliability other than auto takes precedence."
    ),
)

#: Values of replay_node's clock and timing (see replay_node's module doc).
CLOCK_MODES = ("auto", "recorded", "log_time", "none")
TIMINGS = ("log_time", "publish_time")

REPLAY_NODE = node_block(
    "replay_node",
    "replay_node (iqv_metrics): a recording back onto its topics.",
    Field("recording", "", "path", "MCAP file to replay (required).", kind="string"),
    Field("rate", 1.0, "1", "Rate factor: 2.0 plays twice as fast.", minimum=1e-6, maximum=1e6),
    Field("start_offset", 0.0, "s", "Seconds of the recording to skip at the start.", minimum=0.0),
    Field("loop", False, "", "Start over when the end is reached.", kind="bool"),
    Field("topics", (), "", "Recorded topics to replay (default: all).", kind="strings"),
    Field("exclude_topics", (), "", "Recorded topics not to replay.", kind="strings"),
    Field("remap", (), "", "Output renames, e.g. ['/odom:=/replay/odom'].", kind="strings"),
    Field("clock", "auto", "", "Clock source (see the module doc).", kind="choice", choices=CLOCK_MODES),
    Field(
        "timing",
        "log_time",
        "",
        "Schedule by receive times (log_time, as rosbag2) or by the publishers' source timestamps (publish_time).",
        kind="choice",
        choices=TIMINGS,
    ),
    Field("clock_rate", 100.0, "Hz", "Rate of /clock when clock is log_time.", minimum=1e-3, maximum=1e6),
    Field(
        "qos_depth", 1000, "messages", "Keep-last depth of the publishers.", kind="integer", minimum=1, maximum=100000
    ),
    Field("wait_for_topics", (), "", "Output topics that need a subscriber before playing.", kind="strings"),
    Field("wait_timeout", 10.0, "s", "Time to wait for wait_for_topics.", minimum=1e-3, maximum=3600.0),
    Field("start_delay", 0.5, "s", "Wall time before the first message (discovery).", minimum=0.0, maximum=3600.0),
    Field("publish_tf", True, "", "Publish each replayed odometry pose on /tf (tf2_msgs installed).", kind="bool"),
    Field("lockstep_reply", "", "", "Topic whose reply each trigger waits for ('' = off).", kind="string"),
    Field("lockstep_trigger", "/odom", "", "Output topic whose messages wait for a reply.", kind="string"),
    Field("lockstep_timeout", 2.0, "s", "Longest wait for a reply.", minimum=1e-3, maximum=3600.0),
    Field(
        "lockstep_reply_type",
        "geometry_msgs/msg/WrenchStamped",
        "",
        "Message type of lockstep_reply when the recording has no such topic.",
        kind="string",
    ),
)
