# The example catamaran USV on a 10 m circle at 1 m/s, sampled at 20 Hz, with a
# constant body-frame disturbance (a light wind and wave drift). Gains from the
# offline search of docs/tuning.md; W = 0: the vessel file is the estimate.
name: catamaran_circle
vessel:
  file: catamaran_usv.yaml
controller:
  type: iqv
  W: 0.0
  anti_windup: true     # the box of the vessel file
  gains: {k_x: 0.5, k_psi: 0.8, lambda_1: 1.0, lambda_2: 1.0, Gamma_1: 20.0, Gamma_2: 5.0, beta_1: 0.2, beta_2: 0.5, gamma: 2.0}
trajectory:
  type: circle          # p_d = 10 [cos(0.1 t), sin(0.1 t)] m, NED: clockwise from above
  radius: 10.0          # m
  omega: 0.1            # rad/s (1 m/s)
  center: [0.0, 0.0]    # m
start_pose: [9.0, -1.0, 1.5708]   # x (m), y (m), psi (rad), NED: 1 m inside, 1 m behind, heading east
disturbance:
  type: constant
  f_u: -5.0             # N
  f_v: 3.0              # N
  f_r: 1.0              # N m
dt: 0.05                # s (20 Hz)
duration: 120.0         # s
plant_saturation: true  # clip to the box (the offline engine has no thruster model)
