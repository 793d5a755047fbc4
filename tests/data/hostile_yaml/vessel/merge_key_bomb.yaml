# SIRENE underwater vehicle, 3-DOF horizontal-plane model.
# Source: Herman, "A Quasi-Velocity-Based Tracking Controller for a Class of
# Underactuated Marine Vehicles", Table 1 (from refs. [59,62]) and the extra
# parameters of Section 5.1 (m23, Y_r, N_v and the six cross-drag terms).
# Damping coefficients are non-negative and multiply absolute velocities.
name: sirene
m11: 2234.5        # kg, m - X_udot (Table 1)
m22: 2234.5        # kg, m - Y_vdot (Table 1)
m23: [&g0 {k0: 0, k1: 1, k2: 2, k3: 3, k4: 4, k5: 5, k6: 6, k7: 7, k8: 8, k9: 9}, &g1 {<<: [*g0, *g0, *g0, *g0, *g0, *g0, *g0, *g0, *g0, *g0], level1: 1}, &g2 {<<: [*g1, *g1, *g1, *g1, *g1, *g1, *g1, *g1, *g1, *g1], level2: 2}, &g3 {<<: [*g2, *g2, *g2, *g2, *g2, *g2, *g2, *g2, *g2, *g2], level3: 3}, &g4 {<<: [*g3, *g3, *g3, *g3, *g3, *g3, *g3, *g3, *g3, *g3], level4: 4}, &g5 {<<: [*g4, *g4, *g4, *g4, *g4, *g4, *g4, *g4, *g4, *g4], level5: 5}, &g6 {<<: [*g5, *g5, *g5, *g5, *g5, *g5, *g5, *g5, *g5, *g5], level6: 6}, &g7 {<<: [*g6, *g6, *g6, *g6, *g6, *g6, *g6, *g6, *g6, *g6], level7: 7}]
m33: 2000.0        # kg m^2, J_z - N_rdot (Table 1)
X_u: 0.0           # kg/s (Table 1)
X_abs_u_u: 35.4090 # kg/m, X_|u|u (Table 1)
Y_v: 346.0         # kg/s (Table 1)
Y_abs_v_v: 667.5552 # kg/m, Y_|v|v (Table 1)
Y_abs_r_v: 10.0    # kg, Y_|r|v (Section 5.1)
Y_r: 10.0          # kg m/s (Section 5.1)
Y_abs_v_r: 10.0    # kg, Y_|v|r (Section 5.1)
Y_abs_r_r: 10.0    # kg m, Y_|r|r (Section 5.1)
N_v: 10.0          # kg m/s (Section 5.1)
N_abs_v_v: 10.0    # kg, N_|v|v (Section 5.1)
N_abs_r_v: 10.0    # kg m, N_|r|v (Section 5.1)
N_r: 1427.2        # kg m^2/s (Table 1)
N_abs_v_r: 10.0    # kg m, N_|v|r (Section 5.1)
N_abs_r_r: 26036.0 # kg m^2, N_|r|r (Table 1)
limits:
  tau_u_max: 500.0 # N (Section 5.1.1)
  tau_r_max: 500.0 # N m (Section 5.1.1)
  u_max: 2.0       # m/s (Section 5.1.1)
  v_max: 0.8       # m/s (Section 5.1.1)
