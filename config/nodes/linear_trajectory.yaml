# trajectory_node parameters: the paper's straight line (62).
trajectory:
  ros__parameters:
    use_sim_time: true
    trajectory: '{type: linear, start: [0.0, 0.0], velocity: [0.4, 0.2]}'
    sample_period: 0.03
