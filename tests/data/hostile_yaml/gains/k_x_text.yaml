# IQV gains, eq. (69)
k_x: fast
k_psi: 2.0
lambda_1: 0.1
lambda_2: 0.1
Gamma_1: 0.1
Gamma_2: 0.1
beta_1: 0.1
beta_2: 0.1
gamma: 10.0
