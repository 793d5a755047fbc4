# controller_node parameters: the IQV controller with the SIRENE gains (69).
iqv_controller:
  ros__parameters:
    use_sim_time: true
    vessel_file: sirene.yaml
    W: [&g0 {k0: 0, k1: 1, k2: 2, k3: 3, k4: 4, k5: 5, k6: 6, k7: 7, k8: 8, k9: 9}, &g1 {<<: [*g0, *g0, *g0, *g0, *g0, *g0, *g0, *g0, *g0, *g0], level1: 1}, &g2 {<<: [*g1, *g1, *g1, *g1, *g1, *g1, *g1, *g1, *g1, *g1], level2: 2}, &g3 {<<: [*g2, *g2, *g2, *g2, *g2, *g2, *g2, *g2, *g2, *g2], level3: 3}, &g4 {<<: [*g3, *g3, *g3, *g3, *g3, *g3, *g3, *g3, *g3, *g3], level4: 4}, &g5 {<<: [*g4, *g4, *g4, *g4, *g4, *g4, *g4, *g4, *g4, *g4], level5: 5}, &g6 {<<: [*g5, *g5, *g5, *g5, *g5, *g5, *g5, *g5, *g5, *g5], level6: 6}, &g7 {<<: [*g6, *g6, *g6, *g6, *g6, *g6, *g6, *g6, *g6, *g6], level7: 7}]
    sample_period: 0.03
    gains: {k_x: 20.0, k_psi: 2.0, lambda_1: 0.1, lambda_2: 0.1, Gamma_1: 0.1, Gamma_2: 0.1,
            beta_1: 0.1, beta_2: 0.1, gamma: 10.0}
