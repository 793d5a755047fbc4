# controller_node parameters: the IQV controller with the SIRENE gains (69).
iqv_controller:
  ros__parameters:
    use_sim_time: true
    vessel_file: sirene.yaml
    W: 0.2
    sample_period: 0.03
    gains_file: sirene_iqv_eq69.yaml    # eq. (69), config/gains; a gains.* parameter overrides one gain
