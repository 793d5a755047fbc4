# IQV gains for the example catamaran by the procedure of docs/tuning.md ("Procedure", steps 2-6),
# without a search: tau_loop = T + tau + dt/2 = 0.2 + 0.1 + 0.025 = 0.325 s;
# T_n = 40 tau_loop = 13 s in both axes: beta_1 = (T_n / 2 pi)^2 / N1 (N1 = 89.9 kg),
# beta_2 = (T_n / 2 pi)^2 / N3 (N3 = 42.5 kg m^2); zeta = 0.7: Gamma gamma = 2 zeta sqrt(N / beta)
# = 60.8 N s/m and 28.8 N m s/rad, split with Gamma at most half the box (160 N, 40 N m) and one
# gamma = 1.5; lambda = 0.75; k_x half the bound (k_x + lambda_1) tau_loop <= 1; k_psi 0.7 rad/s.
k_x: 1.2
k_psi: 0.7
lambda_1: 0.75
lambda_2: 0.75
Gamma_1: 40.0
Gamma_2: 19.0
beta_1: 0.0476
beta_2: 0.101
gamma: 1.5
