# iqv-tune sirene_iqv: IQV gains for sirene.yaml (W = 0.2), trial 41 of 48
# held-out objective 0.780289 (paper's gains 0.953521); mean over runs of 1 RMS||e|| + 0.1 (MIAC_tu/tau_u_max + MIAC_tr/tau_r_max) + 0.01/s above a thrust limit; a diverged run costs 10
# As the controller node's parameters:
#   controller_node --ros-args --params-file gains.yaml
# As a scenario's controller.gains (the path of this file, or the gains line below), e.g.
#   iqv-offline SCENARIO.yaml --set controller.type=iqv --set controller.gains=gains.yaml
iqv_controller:
  ros__parameters:
    vessel_file: sirene.yaml
    controller_type: iqv
    W: 0.2
    sample_period: 0.03
    gains: {k_x: 2.772671905156452, k_psi: 4.15289987435905, lambda_1: 0.2419152065323487, lambda_2: 1.5042863062880474, beta_1: 0.015581727454547495, beta_2: 1.3975295090502646, gamma: 10.0, Gamma_1: 1.0016826322870713, Gamma_2: 0.05498614080781581}
