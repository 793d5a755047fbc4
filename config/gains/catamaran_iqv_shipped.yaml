# The example catamaran's shipped IQV gains (docs/tuning.md, "The catamaran's gains: how they were
# found": a grid through the lagged, delayed, noisy loop): config/scenarios/catamaran_circle.yaml
# and config/real_vessel/catamaran_controller.yaml carry the same values.
k_x: 0.5
k_psi: 0.8
lambda_1: 1.0
lambda_2: 1.0
Gamma_1: 20.0
Gamma_2: 5.0
beta_1: 0.2
beta_2: 0.5
gamma: 2.0
