# CL comparison controller (docs/cl_controller.md), sirene, cycloid trajectory,
# constant ocean current V = (0.1, -0.1) m/s: Table 4. The paper reports that CL failed on this case.
# The settings that reproduced Table 4: exact model (W = 0), linear damping only,
# velocity measured through the water, vessel at rest in the water at t = 0.
name: cl_sirene_cycloid_current
vessel:
  file: sirene.yaml
  damping_model: linear   # quadratic and cross terms zero, as in ref. [42]'s model class
controller:
  type: cl
  W: 0.0
  measured_velocity: water
  gains: sirene_cl_eq78.yaml          # eq. (78), l = 1.5 m, config/gains
trajectory:
  type: cycloid         # eq. (63)
start_pose: [-5.0, 12.0, 0.0]   # x (m), y (m), psi (rad), NED
start_velocity: water   # nu_r(0) = 0
current: {V_x: 0.1, V_y: -0.1}   # m/s, earth frame (NED)
disturbance: {type: none}
dt: 0.03                # s
duration: 500.0          # s
coupling: continuous
