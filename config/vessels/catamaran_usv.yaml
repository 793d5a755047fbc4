# A 2 m twin-propeller catamaran USV (two slender pontoons, two fixed stern
# propellers), 3-DOF horizontal-plane model. Derivation of every number:
# docs/real-vessel.md, "The example vessel". Main data: length L = 2.0 m, beam
# 1.08 m, pontoon beam 0.25 m, block coefficient 0.4, pontoon centres at
# y = +-0.395 m, hull 55 kg with its centre of gravity 0.2 m ahead of the body
# origin (midships), 25 kg payload at the origin: m = 80 kg, draft 0.195 m.
# Damping coefficients are non-negative and multiply absolute velocities.
name: catamaran_usv
m11: 89.9          # kg, m - X_udot; X_udot = -2.7 rho nabla^(5/3) / L^2 = -9.9 kg
m22: 200.0         # kg, m - Y_vdot; Y_vdot = -1.5 m = -120 kg
m23: 11.0          # kg m, m x_g - Y_rdot; x_g = 55 * 0.2 / 80 = 0.1375 m, Y_rdot = 0 (fore-aft symmetric)
m33: 43.1          # kg m^2, I_z - N_rdot; I_z = 55 (0.25 L)^2 + 55 * 0.2^2 = 15.95, N_rdot = -1.7 I_z
X_u: 77.6          # kg/s, half the 478.8 N of both propellers at the 3.087 m/s (6 kn) top speed
X_abs_u_u: 25.1    # kg/m, the other half: (478.8 - 77.6 * 3.087) / 3.087^2
Y_v: 200.0         # kg/s, m22 / T_sway with T_sway = 1 s
Y_abs_v_v: 400.0   # kg/m, cross-flow drag 1/2 rho C_d (2 T L), C_d = 1.0
Y_abs_r_v: 0.0     # kg
Y_r: 0.0           # kg m/s (fore-aft symmetric hull)
Y_abs_v_r: 0.0     # kg
Y_abs_r_r: 0.0     # kg m
N_v: 0.0           # kg m/s
N_abs_v_v: 0.0     # kg
N_abs_r_v: 0.0     # kg m
N_r: 43.1          # kg m^2/s, m33 / T_yaw with T_yaw = 1 s
N_abs_v_r: 0.0     # kg m
N_abs_r_r: 100.0   # kg m^2, cross-flow 1/2 rho C_d (2 T) int |x|^3 dx over the length
limits:
  # The symmetric box (engine's plant_saturation, the controller's anti-windup, limit
  # reports): the largest box with surge 160 N whose every corner the propellers
  # can deliver (80 N + 40 N m / 0.79 m <= 133 N astern). The thrusters below are
  # the real envelope: 478 N ahead, 266 N astern, up to 147 N m of yaw moment.
  tau_u_max: 160.0 # N
  tau_r_max: 40.0  # N m
  u_max: 3.0       # m/s (6 kn top speed)
  v_max: 0.5       # m/s
thrusters:         # body FRD: x forward, y starboard; thrust along +x
  - {name: port, x: -0.9, y: -0.395, axis: surge, max_forward: 239.0, max_reverse: 133.0, time_constant: 0.2}
  - {name: starboard, x: -0.9, y: 0.395, axis: surge, max_forward: 239.0, max_reverse: 133.0, time_constant: 0.2}
