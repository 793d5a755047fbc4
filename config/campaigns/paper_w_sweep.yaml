# Robustness to the nominal-model error W on the paper's eight scenarios (Tables 2/3):
# the controller's model is (1 - W) x the true parameters, W = 0 .. 0.5. Deterministic
# runs (no random factor), so one run per cell.
name: paper_w_sweep
description: >
  IQV on the eight paper scenarios (SIRENE and Kambara, linear and cycloid trajectory,
  constant and variable disturbance) with the nominal-model error W from 0 to 0.5.
grid:
  scenario:
    - sirene_linear_const.yaml
    - sirene_linear_var.yaml
    - sirene_cycloid_const.yaml
    - sirene_cycloid_var.yaml
    - kambara_linear_const.yaml
    - kambara_linear_var.yaml
    - kambara_cycloid_const.yaml
    - kambara_cycloid_var.yaml
  controller.W: [0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5]
