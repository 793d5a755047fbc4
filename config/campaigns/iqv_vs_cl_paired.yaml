# IQV against the comparison controller CL under identical random conditions: each
# replicate's draws (plant perturbation, start pose, disturbance scale and phases)
# are shared by the two controllers (paired), without and with the paper's current.
# Both controllers get the same nominal-model error W = 0.2 and their papers' gains,
# (70) and (79); CL measures its velocity through the water, as its design assumes.
name: iqv_vs_cl_paired
description: >
  Kambara on the cycloid, IQV (gains (70)) vs CL (gains (79)), both with W = 0.2,
  paired over the controller under shared random plant perturbation (+-10 %), start
  pose (2 m disk, +-0.3 rad), disturbance scale (0-2x, random phases), without and
  with the current V = (0.1, -0.1) m/s of Table 4.
base: kambara_cycloid_var.yaml
seed: 20261219
runs: 60
paired: [controller]
grid:
  current:
    none: {V_x: 0.0, V_y: 0.0}
    table4: {V_x: 0.1, V_y: -0.1}
  controller:
    iqv: {type: iqv, W: 0.2, gains: {k_x: 25.0, k_psi: 1.2, lambda_1: 0.1, lambda_2: 0.1, Gamma_1: 0.1, Gamma_2: 0.1, beta_1: 0.2, beta_2: 0.01, gamma: 10.0}}
    cl: {type: cl, W: 0.2, measured_velocity: water, gains: {k_vx: 20.0, k_vy: 20.0, k_px: 2.5, k_py: 2.5, k_Ix: 0.1, k_Iy: 0.1, hand_offset: 1.2}}
random:
  plant_scale: {params: all, dist: uniform, low: -0.1, high: 0.1}
  start_pose: {disk: {radius: 2.0, psi: [-0.3, 0.3]}}
  disturbance: {scale: {dist: uniform, low: 0.0, high: 2.0}, random_phases: true}
