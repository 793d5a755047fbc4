# Plant-parameter perturbation: every inertia and damping parameter of the simulated
# plant independently scaled by 1 + U(-0.2, 0.2); the controller keeps the paper's
# nominal model (1 - W) x the vessel file with W = 0.2 (vessel.plant_scale).
name: plant_perturbation
description: >
  IQV with the paper's gains and W = 0.2 on the cycloid with variable disturbances,
  the plant's 18 inertia and damping parameters each perturbed by up to +-20 %
  independently of the controller's nominal model.
seed: 20261216
runs: 120
grid:
  scenario: [sirene_cycloid_var.yaml, kambara_cycloid_var.yaml]
random:
  plant_scale: {params: all, dist: uniform, low: -0.2, high: 0.2}
