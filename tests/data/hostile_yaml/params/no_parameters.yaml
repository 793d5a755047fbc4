iqv_controller:
  parameters: {}
