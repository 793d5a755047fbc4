# Tune the IQV controller's gains for the example catamaran (docs/real-vessel.md, "The example
# vessel") on the loop the boat has: 20 Hz control on a 40 Hz plant, 0.1 s odometry latency,
# RTK-grade position noise, the two propellers' envelope and 0.2 s lag in the plant.
#   iqv-tune config/tuning/catamaran_iqv.yaml --out docs/tuning/catamaran_iqv
# docs/tuning/catamaran_wall_clock.md checks its ranking of gains against the node set on the
# wall clock (iqv-tune catamaran_iqv.yaml --check-wall-clock ...).
name: catamaran_iqv
description: IQV gains for the catamaran USV, W = 0, through its propellers, with its sensors' noise and latency.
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
conditions:                         # the boat's loop, on every training and held-out run
  control_period: 0.05              # s: 20 Hz, the driver's odometry rate
  sensors: {seed: 1, position_noise: 0.05, heading_noise: 0.00873, velocity_noise: 0.05, yaw_rate_noise: 0.01, latency: 0.1}
  plant_thrusters: {yaw_weight: 2.0}
search: {sampler: tpe, seed: 1, trials: 32, batch: 4}
scenarios: [catamaran_circle.yaml]
