# SIRENE underwater vehicle, 3-DOF horizontal-plane model.
# Source: Herman, "A Quasi-Velocity-Based Tracking Controller for a Class of
# Underactuated Marine Vehicles", Table 1 (from refs. [59,62]) and the extra
# parameters of Section 5.1 (m23, Y_r, N_v and the six cross-drag terms).
# Damping coefficients are non-negative and multiply absolute velocities.
name: sirene
m11: 2234.5        # kg, m - X_udot (Table 1)
m22: 2234.5        # kg, m - Y_vdot (Table 1)
m23: [&w {k0: 0, k1: 1, k2: 2, k3: 3, k4: 4, k5: 5, k6: 6, k7: 7, k8: 8, k9: 9, k10: 10, k11: 11, k12: 12, k13: 13, k14: 14, k15: 15, k16: 16, k17: 17, k18: 18, k19: 19, k20: 20, k21: 21, k22: 22, k23: 23, k24: 24, k25: 25, k26: 26, k27: 27, k28: 28, k29: 29, k30: 30, k31: 31, k32: 32, k33: 33, k34: 34, k35: 35, k36: 36, k37: 37, k38: 38, k39: 39, k40: 40, k41: 41, k42: 42, k43: 43, k44: 44, k45: 45, k46: 46, k47: 47, k48: 48, k49: 49, k50: 50, k51: 51, k52: 52, k53: 53, k54: 54, k55: 55, k56: 56, k57: 57, k58: 58, k59: 59, k60: 60, k61: 61, k62: 62, k63: 63, k64: 64, k65: 65, k66: 66, k67: 67, k68: 68, k69: 69, k70: 70, k71: 71, k72: 72, k73: 73, k74: 74, k75: 75, k76: 76, k77: 77, k78: 78, k79: 79, k80: 80, k81: 81, k82: 82, k83: 83, k84: 84, k85: 85, k86: 86, k87: 87, k88: 88, k89: 89, k90: 90, k91: 91, k92: 92, k93: 93, k94: 94, k95: 95, k96: 96, k97: 97, k98: 98, k99: 99}, {<<: [*w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w, *w]}]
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
