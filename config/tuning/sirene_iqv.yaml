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
fixed: {gamma: 10.0}                # tanh slope, kept at the paper's value
baseline: sirene_iqv_eq69.yaml   # the paper's gains, eq. (69) (config/gains)
train: sirene_conditions.yaml
heldout: {campaign: sirene_conditions.yaml, seed: 777002, runs: 10}   # 20 runs never seen by the search
objective:
  statistic: mean
  rms_weight: 1.0                   # per m of RMS ||e||
  miac_weight: 0.1                  # per unit of MIAC_tu/tau_u_max + MIAC_tr/tau_r_max
  above_limit_weight: 0.01          # per s with |tau_u| > 500 N or |tau_r| > 500 N m
  diverged_penalty: 10.0
search: {sampler: tpe, seed: 1, trials: 48, batch: 4}
