# Start pose: uniform over a 5 m disk around the paper's start pose, heading offset
# uniform in [-pi, pi] (the paper starts every run at psi = 0).
name: start_pose_spread
description: >
  IQV with the paper's gains and W = 0.2 on the cycloid with variable disturbances,
  started anywhere within 5 m of the paper's start pose with any heading.
seed: 20261218
runs: [&g0 {k0: 0, k1: 1, k2: 2, k3: 3, k4: 4, k5: 5, k6: 6, k7: 7, k8: 8, k9: 9}, &g1 {<<: [*g0, *g0, *g0, *g0, *g0, *g0, *g0, *g0, *g0, *g0], level1: 1}, &g2 {<<: [*g1, *g1, *g1, *g1, *g1, *g1, *g1, *g1, *g1, *g1], level2: 2}, &g3 {<<: [*g2, *g2, *g2, *g2, *g2, *g2, *g2, *g2, *g2, *g2], level3: 3}, &g4 {<<: [*g3, *g3, *g3, *g3, *g3, *g3, *g3, *g3, *g3, *g3], level4: 4}, &g5 {<<: [*g4, *g4, *g4, *g4, *g4, *g4, *g4, *g4, *g4, *g4], level5: 5}, &g6 {<<: [*g5, *g5, *g5, *g5, *g5, *g5, *g5, *g5, *g5, *g5], level6: 6}, &g7 {<<: [*g6, *g6, *g6, *g6, *g6, *g6, *g6, *g6, *g6, *g6], level7: 7}]
grid:
  scenario: [sirene_cycloid_var.yaml, kambara_cycloid_var.yaml]
random:
  start_pose: {disk: {radius: 5.0, psi: [-3.14159, 3.14159]}}
