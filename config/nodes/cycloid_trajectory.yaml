# trajectory_node parameters: the paper's cycloid (63), sampled every 0.03 s.
#   ros2 run iqv_trajectory trajectory_node --ros-args --params-file config/nodes/cycloid_trajectory.yaml
trajectory:
  ros__parameters:
    use_sim_time: true
    trajectory: '{type: cycloid, speed: 0.6, radius: 3.0, omega: 0.02, center: [0.0, 10.0]}'   # NED, SI
    sample_period: 0.03                # s, = the simulator's dt
    preview_samples: 200               # samples per window (6 s)
    publish_every: 150                 # samples between windows
    initial_heading: 0.0               # rad, held while the desired speed is zero
    frame_convention: enu
