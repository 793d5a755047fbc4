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
  start: *nowhere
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
