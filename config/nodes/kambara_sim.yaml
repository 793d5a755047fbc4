# vessel_sim_node parameters: Kambara, the paper's cycloid start pose, variable
# disturbances (65)-(67). Numerics in the paper's NED/FRD convention; the topics
# follow frame_convention (enu: odom/base_link, REP-105; ned: odom_ned/base_link_frd).
#   ros2 run iqv_vessel_sim vessel_sim_node --ros-args --params-file config/nodes/kambara_sim.yaml
vessel_sim:
  ros__parameters:
    vessel_file: kambara.yaml          # config/vessels/kambara.yaml (or an absolute path)
    vessel_overrides: ''               # YAML mapping string, e.g. '{m11: 180.0}'
    damping_model: full                # full | linear
    dt: 0.03                           # s
    duration: 0.0                      # s; 0 runs until stopped
    start_pose: [-5.0, 12.0, 0.0]      # x (m), y (m), psi (rad), NED
    start_velocity: [0.0, 0.0, 0.0]    # u, v (m/s), r (rad/s), FRD
    # f_E as a YAML string (the scenario's disturbance block)
    disturbance: >-
      {type: sinusoids,
       f_u: {bias: 2.0, terms: [{amplitude: 1.5, omega: 0.3, function: sin}, {amplitude: 0.5, omega: 0.2, function: cos}]},
       f_v: {bias: 1.0, terms: [{amplitude: 0.5, omega: 0.1, function: sin}, {amplitude: 0.3, omega: 0.3, function: cos}]},
       f_r: {bias: 1.0, terms: [{amplitude: 1.0, omega: 0.2, function: sin}, {amplitude: 0.2, omega: 0.4, function: cos}]}}
    current: [0.0, 0.0]                # V_x, V_y (m/s), NED
    integrator: rk3                    # rk3 (Bogacki-Shampine) | rk4 | euler
    plant_saturation: false            # clip to the thrust limits of the vessel file
    pacing: lockstep                   # lockstep | realtime
    real_time_factor: 1.0              # realtime pacing only
    command_timeout: 1.0               # s (wall in lockstep)
    wait_for_controller: true          # re-publish t_0 until the first command
    frame_convention: enu              # enu | ned
