# Paper scenario: SIRENE, linear trajectory, constant disturbances (64) (Tables 2/3).
name: sirene_linear_const
vessel:
  file: sirene.yaml
controller:
  type: iqv
  W: 0.2                # nominal model = (1 - W) x true parameters
  gains: {k_x: 20.0, k_psi: 2.0, lambda_1: 0.1, lambda_2: 0.1, Gamma_1: 0.1, Gamma_2: 0.1,
          beta_1: 0.1, beta_2: 0.1, gamma: 10.0}   # eq. (69)
trajectory:
  type: linear          # eq. (62): p_d = [0.4 t, 0.2 t]
  start: [&g0 {k0: 0, k1: 1, k2: 2, k3: 3, k4: 4, k5: 5, k6: 6, k7: 7, k8: 8, k9: 9}, &g1 {<<: [*g0, *g0, *g0, *g0, *g0, *g0, *g0, *g0, *g0, *g0], level1: 1}, &g2 {<<: [*g1, *g1, *g1, *g1, *g1, *g1, *g1, *g1, *g1, *g1], level2: 2}, &g3 {<<: [*g2, *g2, *g2, *g2, *g2, *g2, *g2, *g2, *g2, *g2], level3: 3}, &g4 {<<: [*g3, *g3, *g3, *g3, *g3, *g3, *g3, *g3, *g3, *g3], level4: 4}, &g5 {<<: [*g4, *g4, *g4, *g4, *g4, *g4, *g4, *g4, *g4, *g4], level5: 5}, &g6 {<<: [*g5, *g5, *g5, *g5, *g5, *g5, *g5, *g5, *g5, *g5], level6: 6}, &g7 {<<: [*g6, *g6, *g6, *g6, *g6, *g6, *g6, *g6, *g6, *g6], level7: 7}]
  velocity: [0.4, 0.2]  # m/s
start_pose: [-5.0, 2.0, 0.0]   # x (m), y (m), psi (rad), NED
disturbance:
  type: constant        # eq. (64)
  f_u: 12.0             # N
  f_v: -1.5             # N
  f_r: 2.0              # N m
dt: 0.03                # s
duration: 200.0          # s
coupling: sampled       # or continuous (the paper's Simulink semantics)
