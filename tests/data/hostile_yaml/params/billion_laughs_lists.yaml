# controller_node parameters: the IQV controller with the SIRENE gains (69).
iqv_controller:
  ros__parameters:
    use_sim_time: true
    vessel_file: sirene.yaml
    W: [&l0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1], &l1 [*l0, *l0, *l0, *l0, *l0, *l0, *l0, *l0, *l0, *l0], &l2 [*l1, *l1, *l1, *l1, *l1, *l1, *l1, *l1, *l1, *l1], &l3 [*l2, *l2, *l2, *l2, *l2, *l2, *l2, *l2, *l2, *l2], &l4 [*l3, *l3, *l3, *l3, *l3, *l3, *l3, *l3, *l3, *l3], &l5 [*l4, *l4, *l4, *l4, *l4, *l4, *l4, *l4, *l4, *l4], &l6 [*l5, *l5, *l5, *l5, *l5, *l5, *l5, *l5, *l5, *l5], &l7 [*l6, *l6, *l6, *l6, *l6, *l6, *l6, *l6, *l6, *l6], &l8 [*l7, *l7, *l7, *l7, *l7, *l7, *l7, *l7, *l7, *l7]]
    sample_period: 0.03
    gains: {k_x: 20.0, k_psi: 2.0, lambda_1: 0.1, lambda_2: 0.1, Gamma_1: 0.1, Gamma_2: 0.1,
            beta_1: 0.1, beta_2: 0.1, gamma: 10.0}
