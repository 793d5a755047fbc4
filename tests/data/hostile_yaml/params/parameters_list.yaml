iqv_controller:
  ros__parameters: [1, 2]
