# Tune the CL comparison controller's gains for SIRENE on the same conditions, held-out
# runs and objective as sirene_iqv.yaml, so that the two tuned controllers compare run by run:
#   iqv-tune config/tuning/sirene_cl.yaml --out docs/tuning/sirene_cl
#   iqv-tune --compare docs/tuning/sirene_iqv docs/tuning/sirene_cl
# 12 runs of 150 s per trial, 48 trials: a few minutes on 2 cores.
name: sirene_cl
description: CL gains for SIRENE, W = 0.2 (the same nominal-model error as the IQV tuning), velocity over ground.
controller: {type: cl, W: 0.2}
gains:                              # searched around the paper's (78); k_v k_p > k_I is required (else the penalty)
  k_vx: {low: 1.0, high: 60.0, log: true}
  k_vy: {low: 1.0, high: 60.0, log: true}
  k_px: {low: 0.1, high: 20.0, log: true}
  k_py: {low: 0.1, high: 20.0, log: true}
  k_Ix: {low: 0.001, high: 2.0, log: true}
  k_Iy: {low: 0.001, high: 2.0, log: true}
  hand_offset: {low: 0.3, high: 3.0}   # m
baseline: sirene_cl_eq78.yaml   # the paper's gains, eq. (78) (config/gains)
train: sirene_conditions.yaml
heldout: {campaign: sirene_conditions.yaml, seed: 777002, runs: 10}   # the IQV tuning's held-out runs
objective:
  statistic: mean
  rms_weight: 1.0
  miac_weight: 0.1
  above_limit_weight: 0.01
  diverged_penalty: 10.0
search: {sampler: tpe, seed: 1, trials: 48, batch: 4}
