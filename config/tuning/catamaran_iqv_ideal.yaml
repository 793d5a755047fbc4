# The catamaran tuning of catamaran_iqv.yaml on the ideal loop (no sensor model, no propellers
# in the plant, the box-clipped plant instead): what a search that ignores the boat's loop picks.
# docs/tuning/catamaran_wall_clock.md runs its winner on the wall-clock loop.
#   iqv-tune config/tuning/catamaran_iqv_ideal.yaml --out out/tuning/catamaran_iqv_ideal
name: catamaran_iqv_ideal
description: IQV gains for the catamaran USV, W = 0, searched on the ideal loop (no sensor model, no propellers in the plant) for comparison.
controller: {type: iqv, W: 0.0, anti_windup: true}
gains:
  k_x: {low: 0.1, high: 8.0, log: true}
  k_psi: {low: 0.2, high: 3.0, log: true}
  lambda_1: {low: 0.1, high: 3.0, log: true}
  lambda_2: {low: 0.1, high: 3.0, log: true}
  Gamma_1: {low: 1.0, high: 80.0, log: true}
  Gamma_2: {low: 0.5, high: 20.0, log: true}
  beta_1: {low: 0.01, high: 2.0, log: true}
  beta_2: {low: 0.005, high: 2.0, log: true}
fixed: {gamma: 2.0}
baseline: catamaran_iqv_shipped.yaml
train: {campaign: catamaran_conditions.yaml, seed: 20261220}   # the file's own seed
heldout: {campaign: catamaran_conditions.yaml, seed: 20261221, runs: 2}   # 6 runs never seen by the search
objective:
  statistic: mean
  rms_weight: 1.0                   # per m of RMS ||e||
  miac_weight: 0.1                  # per unit of MIAC_tu/tau_u_max + MIAC_tr/tau_r_max
  above_limit_weight: 0.01          # per s with |tau_u| > 160 N or |tau_r| > 40 N m
  after: 15.0                       # s: scored after the start from 1.4 m off, at rest
  diverged_penalty: 10.0
conditions:                         # the ideal loop: the controller at 20 Hz, the true state at once, the box-clipped plant
  control_period: 0.05
  plant_saturation: true
search: {sampler: tpe, seed: 1, trials: 32, batch: 4}
scenarios: [catamaran_circle.yaml]
