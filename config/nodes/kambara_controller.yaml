# controller_node parameters: the IQV controller with the Kambara gains (70),
# nominal model (1 - W) x config/vessels/kambara.yaml.
#   ros2 run iqv_controller controller_node --ros-args --params-file config/nodes/kambara_controller.yaml
iqv_controller:
  ros__parameters:
    use_sim_time: true                 # the simulator publishes /clock
    vessel_file: kambara.yaml
    controller_type: iqv               # iqv | cl
    W: 0.2                             # model uncertainty
    sample_period: 0.03                # s, = the simulator's dt
    gains_file: kambara_iqv_eq70.yaml  # eq. (70), config/gains; a gains.* parameter overrides one gain
    odom_timeout: 0.5                  # s (sim time)
    reference_timeout: 0.5             # s
    frame_convention: enu              # frame of the published wrench
