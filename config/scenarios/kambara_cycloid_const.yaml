# Paper scenario: Kambara, cycloid trajectory, constant disturbances (64) (Tables 2/3).
name: kambara_cycloid_const
vessel:
  file: kambara.yaml
controller:
  type: iqv
  W: 0.2                # nominal model = (1 - W) x true parameters
  gains: kambara_iqv_eq70.yaml        # eq. (70), config/gains
trajectory:
  type: cycloid         # eq. (63): p_d = [0.6 t - 3 cos(0.02 t), 10 - 3 sin(0.02 t)]
  speed: 0.6            # m/s
  radius: 3.0           # m
  omega: 0.02           # rad/s
  center: [0.0, 10.0]   # m
start_pose: [-5.0, 12.0, 0.0]   # x (m), y (m), psi (rad), NED
disturbance:
  type: constant        # eq. (64)
  f_u: 12.0             # N
  f_v: -1.5             # N
  f_r: 2.0              # N m
dt: 0.03                # s
duration: 500.0          # s
coupling: sampled       # or continuous (the paper's Simulink semantics)
