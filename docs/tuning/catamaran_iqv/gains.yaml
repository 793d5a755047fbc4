# iqv-tune catamaran_iqv: IQV gains for catamaran_usv.yaml (W = 0.0), trial 18 of 32
# held-out objective 0.163361 (paper's gains 0.196156); mean over runs of 1 RMS||e|| + 0.1 (MIAC_tu/tau_u_max + MIAC_tr/tau_r_max) + 0.01/s above a thrust limit, from t = 15 s on; a diverged run costs 10
# As the controller node's parameters:
#   controller_node --ros-args --params-file gains.yaml
# As a scenario's controller.gains (the path of this file, or the gains line below), e.g.
#   iqv-offline SCENARIO.yaml --set controller.type=iqv --set controller.gains=gains.yaml
iqv_controller:
  ros__parameters:
    vessel_file: package://iqv_vessel_sim/config/vessels/catamaran_usv.yaml
    controller_type: iqv
    W: 0.0
    anti_windup: true
    sample_period: 0.05
    gains: {k_x: 4.121804428375113, k_psi: 0.674716250416932, lambda_1: 0.16668650635165497, lambda_2: 0.1806307219954175, Gamma_1: 69.49529702710258, Gamma_2: 16.016958250842997, beta_1: 1.511062975433308, beta_2: 0.5738793343907652, gamma: 2.0}
