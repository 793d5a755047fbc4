# The paper's IQV gains for Kambara, eq. (70) (Gamma constant, the smooth sgn by tanh(gamma S)).
# Named by the Kambara scenarios (controller.gains: kambara_iqv_eq70.yaml), by the controller
# node's gains_file parameter (config/nodes/kambara_controller.yaml) and by tuning baselines.
k_x: 25.0
k_psi: 1.2
lambda_1: 0.1
lambda_2: 0.1
Gamma_1: 0.1
Gamma_2: 0.1
beta_1: 0.2
beta_2: 0.01
gamma: 10.0
