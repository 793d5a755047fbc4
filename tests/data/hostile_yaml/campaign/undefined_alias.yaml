# Start pose: uniform over a 5 m disk around the paper's start pose, heading offset
# uniform in [-pi, pi] (the paper starts every run at psi = 0).
name: start_pose_spread
description: >
  IQV with the paper's gains and W = 0.2 on the cycloid with variable disturbances,
  started anywhere within 5 m of the paper's start pose with any heading.
seed: 20261218
runs: *nowhere
grid:
  scenario: [sirene_cycloid_var.yaml, kambara_cycloid_var.yaml]
random:
  start_pose: {disk: {radius: 5.0, psi: [-3.14159, 3.14159]}}
