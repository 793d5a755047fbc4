"""A recording back onto the topics: replay_node (with /clock, and /tf from the recorded odometry).

    ros2 launch iqv_metrics replay.launch.py recording:=run.mcap [rate:=1.0] [loop:=false]
        [namespace:=NS] [use_sim_time:=true]

The launch ends when the recording has been played (docs/recording.md, docs/launch.md).
"""

from iqv_metrics.nodeset.launching import generate_nodeset_launch_description


def generate_launch_description():  # launch's entry point
    return generate_nodeset_launch_description("replay")
