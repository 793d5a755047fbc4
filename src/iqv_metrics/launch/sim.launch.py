"""The simulated node set: vessel_sim_node, trajectory_node, controller_node (and recorder_node).

    ros2 launch iqv_metrics sim.launch.py [scenario:=kambara_cycloid_var.yaml] [vessel:=FILE]
        [pacing:=lockstep|realtime] [real_time_factor:=1.0] [record:=true recording:=run.mcap]
        [frames:=enu|ned] [world_frame:=ID] [body_frame:=ID] [namespace:=NS] [use_sim_time:=true]
        [sim_params_file:=F] [trajectory_params_file:=F] [controller_params_file:=F] [set:='controller.W=0.1']

The same nodes with the same parameters as ``iqv-experiment SCENARIO`` (both
start iqv_metrics.nodeset.description's node set); ``ros2 launch iqv_metrics
sim.launch.py --show-args`` lists every argument (docs/launch.md).
"""

from iqv_metrics.nodeset.launching import generate_nodeset_launch_description


def generate_launch_description():  # launch's entry point
    return generate_nodeset_launch_description("sim")
