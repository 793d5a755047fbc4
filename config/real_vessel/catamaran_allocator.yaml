# thrust_allocator_node on the wall clock: wrench_cmd -> thrusters/port/cmd and
# thrusters/starboard/cmd (std_msgs/Float64, N), the achieved wrench on wrench_applied.
#   ros2 run iqv_controller thrust_allocator_node --ros-args --params-file config/real_vessel/catamaran_allocator.yaml
thrust_allocator:
  ros__parameters:
    use_sim_time: false
    vessel_file: catamaran_usv.yaml    # its thrusters block is the layout
    yaw_weight: 2.0                    # infeasible demands: keep heading before surge
    command_timeout: 0.5               # s without wrench_cmd -> 0 N on every thruster
    thruster_topic: thrusters/{name}/cmd
    frame_convention: enu
