# Randomised operating conditions for tuning Kambara's controllers (a campaign file,
# schema in docs/campaigns.md). 150 s runs of both paper trajectories (the linear
# one moved to start near the cycloid's start pose), paired over the trajectory:
# plant parameters +-20 % around the vessel file (the controller keeps its
# nominal (1 - W) model), start pose offsets, the disturbances (65)-(67) scaled
# 0-2x with random phases, and a current of up to 0.1 m/s from any direction.
# The held-out runs are this file with another seed (see kambara_iqv.yaml).
name: kambara_conditions
base: kambara_cycloid_var.yaml
set: {duration: 150.0}
seed: 20261216
runs: 6                 # per trajectory: 12 runs per trial
paired: true
grid:
  trajectory:
    cycloid: {type: cycloid, speed: 0.6, radius: 3.0, omega: 0.02, center: [0.0, 10.0]}
    linear: {type: linear, start: [0.0, 10.0], velocity: [0.4, 0.2]}
random:
  plant_scale: {params: all, dist: uniform, low: -0.2, high: 0.2}
  start_pose: {box: {x: [-2.0, 2.0], y: [-2.0, 2.0], psi: [-0.5, 0.5]}}
  disturbance: {scale: {dist: uniform, low: 0.0, high: 2.0}, random_phases: true}
  current: {speed: {dist: uniform, low: 0.0, high: 0.1}, direction: {dist: uniform, low: -3.14159, high: 3.14159}}
