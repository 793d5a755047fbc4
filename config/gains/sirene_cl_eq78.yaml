# The comparison controller's (CL) gains for SIRENE, eq. (78): hand point l = 1.5 m
# (docs/cl_controller.md). Named by the SIRENE CL scenarios and tuning baselines.
k_vx: 5.5
k_vy: 5.5
k_px: 1.0
k_py: 1.4
k_Ix: 0.02
k_Iy: 0.02
hand_offset: 1.5
