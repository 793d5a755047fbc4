iqv_controller:
  W: 0.2
