# SIRENE underwater vehicle, 3-DOF horizontal-plane model.
# Source: Herman, "A Quasi-Velocity-Based Tracking Controller for a Class of
# Underactuated Marine Vehicles", Table 1 (from refs. [59,62]) and the extra
# parameters of Section 5.1 (m23, Y_r, N_v and the six cross-drag terms).
# Damping coefficients are non-negative and multiply absolute velocities.
name: sirene
m11: 2234.5        # kg, m - X_udot (Table 1)
m22: 2234.5        # kg, m - Y_vdot (Table 1)
m23: [&m0 {k0: 0, k1: 1, k2: 2, k3: 3, k4: 4, k5: 5, k6: 6, k7: 7, k8: 8, k9: 9}, &m1 {k0: *m0, k1: *m0, k2: *m0, k3: *m0, k4: *m0, k5: *m0, k6: *m0, k7: *m0, k8: *m0, k9: *m0}, &m2 {k0: *m1, k1: *m1, k2: *m1, k3: *m1, k4: *m1, k5: *m1, k6: *m1, k7: *m1, k8: *m1, k9: *m1}, &m3 {k0: *m2, k1: *m2, k2: *m2, k3: *m2, k4: *m2, k5: *m2, k6: *m2, k7: *m2, k8: *m2, k9: *m2}, &m4 {k0: *m3, k1: *m3, k2: *m3, k3: *m3, k4: *m3, k5: *m3, k6: *m3, k7: *m3, k8: *m3, k9: *m3}, &m5 {k0: *m4, k1: *m4, k2: *m4, k3: *m4, k4: *m4, k5: *m4, k6: *m4, k7: *m4, k8: *m4, k9: *m4}, &m6 {k0: *m5, k1: *m5, k2: *m5, k3: *m5, k4: *m5, k5: *m5, k6: *m5, k7: *m5, k8: *m5, k9: *m5}, &m7 {k0: *m6, k1: *m6, k2: *m6, k3: *m6, k4: *m6, k5: *m6, k6: *m6, k7: *m6, k8: *m6, k9: *m6}, &m8 {k0: *m7, k1: *m7, k2: *m7, k3: *m7, k4: *m7, k5: *m7, k6: *m7, k7: *m7, k8: *m7, k9: *m7}]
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
