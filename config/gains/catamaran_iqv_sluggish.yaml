# Deliberately sluggish IQV gains for the example catamaran (a test case for rankings): slow position,
# heading and sliding-surface gains, weak robust terms and slow adaptation (T_n = 2 pi sqrt(N beta)
# = 84 s in surge, 58 s in yaw).
k_x: 0.1
k_psi: 0.3
lambda_1: 0.2
lambda_2: 0.2
Gamma_1: 5.0
Gamma_2: 2.0
beta_1: 2.0
beta_2: 2.0
gamma: 2.0
