# The comparison controller's (CL) gains for Kambara, eq. (79): hand point l = 1.2 m
# (docs/cl_controller.md). Named by the Kambara CL scenarios and tuning baselines.
k_vx: 20.0
k_vy: 20.0
k_px: 2.5
k_py: 2.5
k_Ix: 0.1
k_Iy: 0.1
hand_offset: 1.2
