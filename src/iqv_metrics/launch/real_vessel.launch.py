"""The node set on a real vessel: trajectory_node, controller_node and thrust_allocator_node, no simulator.

    ros2 launch iqv_metrics real_vessel.launch.py [scenario:=catamaran_circle.yaml] [vessel:=FILE]
        [controller_params_file:=F] [trajectory_params_file:=F] [allocator_params_file:=F]
        [record:=true recording:=run.mcap] [frames:=enu|ned] [namespace:=NS] [use_sim_time:=false]

On the wall clock against the vessel's driver, which publishes ``odom`` (and,
for a vessel file with thrusters, reads ``thrusters/<name>/cmd`` from the
allocator): the parameters of ``iqv-experiment SCENARIO --no-sim``
(docs/real-vessel.md, docs/launch.md).
"""

from iqv_metrics.nodeset.launching import generate_nodeset_launch_description


def generate_launch_description():  # launch's entry point
    return generate_nodeset_launch_description("driver")
