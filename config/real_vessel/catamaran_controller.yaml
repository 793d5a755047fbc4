# controller_node on the wall clock against a real vessel driver (docs/real-vessel.md):
# no sim time, W = 0 (the vessel file is the estimate), the catamaran USV's gains
# (docs/tuning.md), 20 Hz odometry.
#   ros2 run iqv_controller controller_node --ros-args --params-file config/real_vessel/catamaran_controller.yaml
iqv_controller:
  ros__parameters:
    use_sim_time: false                # the wall clock: odometry stamps are the driver's measurement times
    vessel_file: catamaran_usv.yaml
    controller_type: iqv
    W: 0.0                             # the vessel file is already the estimate: no further scaling
    sample_period: 0.05                # s, the driver's odometry period (20 Hz)
    anti_windup: true                  # freeze the integrals while the limits box saturates
    gains:
      k_x: 0.5
      k_psi: 0.8
      lambda_1: 1.0
      lambda_2: 1.0
      Gamma_1: 20.0
      Gamma_2: 5.0
      beta_1: 0.2
      beta_2: 0.5
      gamma: 2.0
    odom_timeout: 0.5                  # s: odometry older than this (wall clock) -> zero wrench
    reference_timeout: 1.0             # s
    odom_reliability: reliable         # best_effort for a driver that publishes odometry best effort
    autostart: true                    # false: configure and activate through the lifecycle services (docs/controller.md)
    frame_convention: enu
