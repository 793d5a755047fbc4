# Randomised operating conditions for tuning the example catamaran's controller (a campaign
# file, schema in docs/campaigns.md): the 10 m circle at 1 m/s of catamaran_circle.yaml, 40 s,
# the plant on a 40 Hz step (the controller at 20 Hz, catamaran_iqv.yaml's conditions), plant
# parameters +-10 % around the vessel file (the controller keeps the file: W = 0), start
# poses within 0.5 m and 0.3 rad of the scenario's (1.4 m off the path, at rest), the
# constant disturbance scaled 0-2x, and three noise seeds. The held-out runs are this file
# with another seed (catamaran_iqv.yaml).
name: catamaran_conditions
base: catamaran_circle.yaml
set: {duration: 40.0, dt: 0.025, plant_saturation: false}
seed: 20261220
runs: 2                 # per noise seed: 6 runs per trial
grid:
  sensors.seed: [1, 2, 3]
random:
  plant_scale: {params: all, dist: uniform, low: -0.1, high: 0.1}
  start_pose: {box: {x: [-0.5, 0.5], y: [-0.5, 0.5], psi: [-0.3, 0.3]}}
  disturbance: {scale: {dist: uniform, low: 0.0, high: 2.0}}
