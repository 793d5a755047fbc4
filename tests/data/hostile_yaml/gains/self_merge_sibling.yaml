# IQV gains, eq. (69)
k_x: 20.0
k_psi: &a {b: &b {<<: *a}}
lambda_1: 0.1
lambda_2: 0.1
Gamma_1: 0.1
Gamma_2: 0.1
beta_1: 0.1
beta_2: 0.1
gamma: 10.0
