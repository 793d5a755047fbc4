# iqv-tune kambara_iqv: IQV gains for kambara.yaml (W = 0.2), trial 16 of 48
# held-out objective 1.32324 (paper's gains 4.26247); mean over runs of 1 RMS||e|| + 0.1 (MIAC_tu/tau_u_max + MIAC_tr/tau_r_max) + 0.01/s above a thrust limit; a diverged run costs 10
# As the controller node's parameters:
#   controller_node --ros-args --params-file gains.yaml
# As a scenario's controller.gains (the path of this file, or the gains line below), e.g.
#   iqv-offline SCENARIO.yaml --set controller.type=iqv --set controller.gains=gains.yaml
iqv_controller:
  ros__parameters:
    vessel_file: kambara.yaml
    controller_type: iqv
    W: 0.2
    sample_period: 0.03
    gains: {k_x: 21.91266324460012, k_psi: 1.1696474731684938, lambda_1: 0.07930054825924254, lambda_2: 0.061600683910310455, beta_1: 0.8769115353317165, beta_2: 0.0029612276090566917, gamma: 10.0, Gamma_1: 0.16588438209663156, Gamma_2: 2.8127147662102865}
