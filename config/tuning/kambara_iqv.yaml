# Tune the IQV controller's gains for Kambara over randomised conditions.
#   iqv-tune config/tuning/kambara_iqv.yaml --out docs/tuning/kambara_iqv
# 12 runs of 150 s per trial (about 2 s of CPU), 48 trials: a few minutes on 2 cores.
name: kambara_iqv
description: IQV gains for Kambara, W = 0.2, robust to plant error, disturbances, currents and start poses.
controller: {type: iqv, W: 0.2}
gains:                              # searched: ranges around the paper's (70), log scale across decades
  k_x: {low: 2.0, high: 100.0, log: true}
  k_psi: {low: 0.1, high: 10.0, log: true}
  lambda_1: {low: 0.01, high: 2.0, log: true}
  lambda_2: {low: 0.01, high: 2.0, log: true}
  Gamma_1: {low: 0.01, high: 10.0, log: true}
  Gamma_2: {low: 0.01, high: 10.0, log: true}
  beta_1: {low: 0.01, high: 10.0, log: true}
  beta_2: {low: 0.001, high: 1.0, log: true}
fixed: {gamma: 10.0}                # tanh slope, kept at the paper's value
baseline: kambara_iqv_eq70.yaml   # the paper's gains, eq. (70) (config/gains)
train: kambara_conditions.yaml
heldout: {campaign: kambara_conditions.yaml, seed: 777001, runs: 10}   # 20 runs never seen by the search
objective:
  statistic: mean
  rms_weight: 1.0                   # per m of RMS ||e||
  miac_weight: 0.1                  # per unit of MIAC_tu/tau_u_max + MIAC_tr/tau_r_max
  above_limit_weight: 0.01          # per s with |tau_u| > 140 N or |tau_r| > 8 N m
  diverged_penalty: 10.0
search: {sampler: tpe, seed: 1, trials: 48, batch: 4}
