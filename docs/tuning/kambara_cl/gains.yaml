# iqv-tune kambara_cl: CL gains for kambara.yaml (W = 0.2), trial 44 of 48
# held-out objective 0.779538 (paper's gains 1.02977); mean over runs of 1 RMS||e|| + 0.1 (MIAC_tu/tau_u_max + MIAC_tr/tau_r_max) + 0.01/s above a thrust limit; a diverged run costs 10
# As the controller node's parameters:
#   controller_node --ros-args --params-file gains.yaml
# As a scenario's controller.gains (the path of this file, or the gains line below), e.g.
#   iqv-offline SCENARIO.yaml --set controller.type=cl --set controller.gains=gains.yaml
iqv_controller:
  ros__parameters:
    vessel_file: kambara.yaml
    controller_type: cl
    W: 0.2
    sample_period: 0.03
    gains: {k_vx: 8.499222163737997, k_vy: 25.452490212259068, k_px: 19.269848241573744, k_py: 7.815714719296797, k_Ix: 0.007109498157221219, k_Iy: 0.011463658106525445, hand_offset: 0.8102006713429509}
