iqv_controller:
  ros__parameters:
    controller_type: cl
    gains: {k_x: 20.0, k_psi: 2.0, lambda_1: 0.1, lambda_2: 0.1, Gamma_1: 0.1, Gamma_2: 0.1, beta_1: 0.1, beta_2: 0.1, gamma: 10.0}
