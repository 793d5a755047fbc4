# Tune the IQV controller's gains for SIRENE over randomised conditions.
#   iqv-tune config/tuning/sirene_iqv.yaml --out docs/tuning/sirene_iqv
# 12 runs of 150 s per trial (about 3 s of CPU), 48 trials: a few minutes on 2 cores.
name: sirene_iqv
description: IQV gains for SIRENE, W = 0.2, robust to plant error, disturbances, currents and start poses.
controller: {type: iqv, W: 0.2}
gains:                              # searched: ranges around the paper's (69), log scale across decades
  k_x: {low: 2.0, high: 100.0, log: true}
  k_psi: {low: 0.1, high: 10.0, log: true}
  lambda_1: {low: 0.01, high: 2.0, log: true}
  lambda_2: {low: 0.01, high: 2.0, log: true}
  Gamma_1: {low: 0.01, high: 10.0, log: true}
  Gamma_2: {low: 0.01, high: 10.0, log: true}
  beta_1: {low: 0.01, high: 10.0, log: true}
  beta_2: {low: 0.01, high: 10.0, log: true}
fixed: [&w {k0: 0, k1: 1, k2: 2, k3: 3, k4: 4, k5: 5, k6: 6, k7: 7, k8: 8, k9: 9, k10: 10, k11: 11, k12: 12, k13: 13, k14: 14, k15: 15, k16: 16, k17: 17, k18: 18, k19: 19, k20: 20, k21: 21, k22: 22, k23: 23, k24: 24, k25: 25, k26: 26, k27: 27, k28: 28, k29: 29, k30: 30, k31: 31, k32: 32, k33: 33, k34: 34, k35: 35, k36: 36, k37: 37, k38: 38, k39: 39, k40: 40, k41: 41, k42: 42, k43: 43, k44: 44, k45: 45, k46: 46, k47: 47, k48: 48, k49: 49, k50: 50, k51: 51, k52: 52, k53: 53, k54: 54, k55: 55, k56: 56, k57: 57, k58: 58, k59: 59, k60: 60, k61: 61, k62: 62, k63: 63, k64: 64, k65: 65, k66: 66, k67: 67, k68: 68, k69: 69, k70: 70, k71: 71, k72: 72, k73: 73, k74: 74, k75: 75, k76: 76, k77: 77, k78: 78, k79: 79, k80: 80, k81: 81, k82: 82, k83: 83, k84: 84, k85: 85, k86: 86, k87: 87, k88: 88, k89: 89, k90: 90, k91: 91, k92: 92, k93: 93, k94: 94, k95: 95, k96: 96, k97: 97, k98: 98, k99: 99}, {<<: [*w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w]}]
baseline: {k_x: 20.0, k_psi: 2.0, lambda_1: 0.1, lambda_2: 0.1, Gamma_1: 0.1, Gamma_2: 0.1,
           beta_1: 0.1, beta_2: 0.1, gamma: 10.0}   # eq. (69)
train: sirene_conditions.yaml
heldout: {campaign: sirene_conditions.yaml, seed: 777002, runs: 10}   # 20 runs never seen by the search
objective:
  statistic: mean
  rms_weight: 1.0                   # per m of RMS ||e||
  miac_weight: 0.1                  # per unit of MIAC_tu/tau_u_max + MIAC_tr/tau_r_max
  above_limit_weight: 0.01          # per s with |tau_u| > 500 N or |tau_r| > 500 N m
  diverged_penalty: 10.0
search: {sampler: tpe, seed: 1, trials: 48, batch: 4}
