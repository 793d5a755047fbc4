# iqv-tune sirene_cl: CL gains for sirene.yaml (W = 0.2), trial 44 of 48
# held-out objective 0.554639 (paper's gains 0.62648); mean over runs of 1 RMS||e|| + 0.1 (MIAC_tu/tau_u_max + MIAC_tr/tau_r_max) + 0.01/s above a thrust limit; a diverged run costs 10
# As the controller node's parameters:
#   controller_node --ros-args --params-file gains.yaml
# As a scenario's controller.gains (the path of this file, or the gains line below), e.g.
#   iqv-offline SCENARIO.yaml --set controller.type=cl --set controller.gains=gains.yaml
iqv_controller:
  ros__parameters:
    vessel_file: sirene.yaml
    controller_type: cl
    W: 0.2
    sample_period: 0.03
    gains: {k_vx: 8.43219835958362, k_vy: 6.896116268638722, k_px: 3.1129899036554898, k_py: 17.05005149433099, k_Ix: 0.0022448413218752045, k_Iy: 0.03641514590030206, hand_offset: 2.7017660913651667}
