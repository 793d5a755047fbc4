# The paper's IQV gains for SIRENE, eq. (69) (Gamma constant, the smooth sgn by tanh(gamma S)).
# Named by the SIRENE scenarios (controller.gains: sirene_iqv_eq69.yaml), by the controller
# node's gains_file parameter (config/nodes/sirene_controller.yaml) and by tuning baselines.
k_x: 20.0
k_psi: 2.0
lambda_1: 0.1
lambda_2: 0.1
Gamma_1: 0.1
Gamma_2: 0.1
beta_1: 0.1
beta_2: 0.1
gamma: 10.0
