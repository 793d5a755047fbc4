# Paper scenario: Kambara, cycloid trajectory, variable disturbances (65)-(67) (Tables 2/3).
name: kambara_cycloid_var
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
  type: sinusoids       # eqs. (65)-(67)
  f_u:                  # 2 + 1.5 sin(0.3 t) + 0.5 cos(0.2 t) N
    bias: 2.0
    terms: [{amplitude: 1.5, omega: 0.3, function: sin}, {amplitude: 0.5, omega: 0.2, function: cos}]
  f_v:                  # 1 + 0.5 sin(0.1 t) + 0.3 cos(0.3 t) N
    bias: 1.0
    terms: [{amplitude: 0.5, omega: 0.1, function: sin}, {amplitude: 0.3, omega: 0.3, function: cos}]
  f_r:                  # 1 + sin(0.2 t) + 0.2 cos(0.4 t) N m
    bias: 1.0
    terms: [{amplitude: 1.0, omega: 0.2, function: sin}, {amplitude: 0.2, omega: 0.4, function: cos}]
dt: 0.03                # s
duration: 500.0          # s
coupling: sampled       # or continuous (the paper's Simulink semantics)
