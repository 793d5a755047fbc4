# Deliberately aggressive IQV gains for the example catamaran (a test case for rankings, not for the
# water): fast position and heading gains, (k_x + lambda_1) tau_loop = 1.95 with tau_loop = 0.325 s,
# twice the well-damped bound of docs/tuning.md, and a fast yaw adaptation (T_n = 2 pi sqrt(N3 beta_2)
# = 9.2 s = 28 tau_loop, below the 40 tau_loop the procedure asks for).
k_x: 4.0
k_psi: 2.0
lambda_1: 2.0
lambda_2: 2.0
Gamma_1: 20.0
Gamma_2: 5.0
beta_1: 0.1
beta_2: 0.05
gamma: 2.0
