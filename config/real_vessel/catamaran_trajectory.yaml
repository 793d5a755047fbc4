# trajectory_node on the wall clock: a 10 m circle at 1 m/s, sampled at the
# controller's 20 Hz. start_time 0 starts the trajectory when the node starts;
# give an absolute time (s since the epoch) to start it at a known moment.
#   ros2 run iqv_trajectory trajectory_node --ros-args --params-file config/real_vessel/catamaran_trajectory.yaml
trajectory:
  ros__parameters:
    use_sim_time: false
    trajectory: '{type: circle, radius: 10.0, omega: 0.1, center: [0.0, 0.0]}'   # NED, SI
    sample_period: 0.05                # s, = the controller's sample_period
    preview_samples: 200               # samples per window (10 s)
    publish_every: 100                 # samples between windows (5 s)
    initial_heading: 1.5708            # rad, NED
    start_time: 0.0                    # s; 0: when the node starts
    frame_convention: enu
