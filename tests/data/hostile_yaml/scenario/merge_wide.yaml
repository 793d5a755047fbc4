# Paper scenario: SIRENE, linear trajectory, constant disturbances (64) (Tables 2/3).
name: sirene_linear_const
vessel:
  file: sirene.yaml
controller:
  type: iqv
  W: 0.2                # nominal model = (1 - W) x true parameters
  gains: {k_x: 20.0, k_psi: 2.0, lambda_1: 0.1, lambda_2: 0.1, Gamma_1: 0.1, Gamma_2: 0.1,
          beta_1: 0.1, beta_2: 0.1, gamma: 10.0}   # eq. (69)
trajectory:
  type: linear          # eq. (62): p_d = [0.4 t, 0.2 t]
  start: [&w {k0: 0, k1: 1, k2: 2, k3: 3, k4: 4, k5: 5, k6: 6, k7: 7, k8: 8, k9: 9, k10: 10, k11: 11, k12: 12, k13: 13, k14: 14, k15: 15, k16: 16, k17: 17, k18: 18, k19: 19, k20: 20, k21: 21, k22: 22, k23: 23, k24: 24, k25: 25, k26: 26, k27: 27, k28: 28, k29: 29, k30: 30, k31: 31, k32: 32, k33: 33, k34: 34, k35: 35, k36: 36, k37: 37, k38: 38, k39: 39, k40: 40, k41: 41, k42: 42, k43: 43, k44: 44, k45: 45, k46: 46, k47: 47, k48: 48, k49: 49, k50: 50, k51: 51, k52: 52, k53: 53, k54: 54, k55: 55, k56: 56, k57: 57, k58: 58, k59: 59, k60: 60, k61: 61, k62: 62, k63: 63, k64: 64, k65: 65, k66: 66, k67: 67, k68: 68, k69: 69, k70: 70, k71: 71, k72: 72, k73: 73, k74: 74, k75: 75, k76: 76, k77: 77, k78: 78, k79: 79, k80: 80, k81: 81, k82: 82, k83: 83, k84: 84, k85: 85, k86: 86, k87: 87, k88: 88, k89: 89, k90: 90, k91: 91, k92: 92, k93: 93, k94: 94, k95: 95, k96: 96, k97: 97, k98: 98, k99: 99}, {<<: [*w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w]}]
  velocity: [0.4, 0.2]  # m/s
start_pose: [-5.0, 2.0, 0.0]   # x (m), y (m), psi (rad), NED
disturbance:
  type: constant        # eq. (64)
  f_u: 12.0             # N
  f_v: -1.5             # N
  f_r: 2.0              # N m
dt: 0.03                # s
duration: 200.0          # s
coupling: sampled       # or continuous (the paper's Simulink semantics)
