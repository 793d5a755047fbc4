# CL comparison controller (docs/cl_controller.md), kambara, linear trajectory,
# constant ocean current V = (0.4, -0.5) m/s: the extra test of Section 5.1.3.
# The settings that reproduced Table 4: exact model (W = 0), linear damping only,
# velocity measured through the water, vessel at rest in the water at t = 0.
name: cl_kambara_linear_strong_current
vessel:
  file: kambara.yaml
  damping_model: linear   # quadratic and cross terms zero, as in ref. [42]'s model class
controller:
  type: cl
  W: 0.0
  measured_velocity: water
  gains: kambara_cl_eq79.yaml         # eq. (79), l = 1.2 m, config/gains
trajectory:
  type: linear          # eq. (62)
start_pose: [-5.0, 2.0, 0.0]   # x (m), y (m), psi (rad), NED
start_velocity: water   # nu_r(0) = 0
current: {V_x: 0.4, V_y: -0.5}   # m/s, earth frame (NED)
disturbance: {type: none}
dt: 0.03                # s
duration: 200.0          # s
coupling: continuous
