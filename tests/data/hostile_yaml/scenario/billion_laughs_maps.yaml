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
  start: [&m0 {k0: 0, k1: 1, k2: 2, k3: 3, k4: 4, k5: 5, k6: 6, k7: 7, k8: 8, k9: 9}, &m1 {k0: *m0, k1: *m0, k2: *m0, k3: *m0, k4: *m0, k5: *m0, k6: *m0, k7: *m0, k8: *m0, k9: *m0}, &m2 {k0: *m1, k1: *m1, k2: *m1, k3: *m1, k4: *m1, k5: *m1, k6: *m1, k7: *m1, k8: *m1, k9: *m1}, &m3 {k0: *m2, k1: *m2, k2: *m2, k3: *m2, k4: *m2, k5: *m2, k6: *m2, k7: *m2, k8: *m2, k9: *m2}, &m4 {k0: *m3, k1: *m3, k2: *m3, k3: *m3, k4: *m3, k5: *m3, k6: *m3, k7: *m3, k8: *m3, k9: *m3}, &m5 {k0: *m4, k1: *m4, k2: *m4, k3: *m4, k4: *m4, k5: *m4, k6: *m4, k7: *m4, k8: *m4, k9: *m4}, &m6 {k0: *m5, k1: *m5, k2: *m5, k3: *m5, k4: *m5, k5: *m5, k6: *m5, k7: *m5, k8: *m5, k9: *m5}, &m7 {k0: *m6, k1: *m6, k2: *m6, k3: *m6, k4: *m6, k5: *m6, k6: *m6, k7: *m6, k8: *m6, k9: *m6}, &m8 {k0: *m7, k1: *m7, k2: *m7, k3: *m7, k4: *m7, k5: *m7, k6: *m7, k7: *m7, k8: *m7, k9: *m7}]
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
