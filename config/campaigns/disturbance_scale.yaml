# Disturbance amplitude: the paper's variable disturbance (65)-(67) with bias and
# amplitudes times a scale U(0, 3) and every sinusoid given a random phase.
name: disturbance_scale
description: >
  IQV with the paper's gains and W = 0.2 on the cycloid; the variable disturbance of
  eqs. (65)-(67) scaled by 0 to 3 (bias and amplitudes), random phase per sinusoid.
seed: 20261217
runs: 120
grid:
  scenario: [sirene_cycloid_var.yaml, kambara_cycloid_var.yaml]
random:
  disturbance: {scale: {dist: uniform, low: 0.0, high: 3.0}, random_phases: true}
