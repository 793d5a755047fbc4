# IQV gains for the example catamaran from iqv-tune on the ideal loop (config/tuning/catamaran_iqv_ideal.yaml:
# the same conditions without the sensor model and the thrusters, the box-clipped plant): what a search that
# ignores the boat's loop picks. A test case for docs/tuning/catamaran_wall_clock/report.md, not for the water.
k_x: 0.2807528998470162
k_psi: 0.4335053587976481
lambda_1: 2.2364169752586576
lambda_2: 0.3191650086059673
Gamma_1: 28.829028959524447
Gamma_2: 14.545718592511143
beta_1: 0.1347386610458278
beta_2: 0.005980316090053047
gamma: 2.0
