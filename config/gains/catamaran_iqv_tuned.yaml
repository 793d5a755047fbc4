# IQV gains for the example catamaran from iqv-tune on the boat's loop (config/tuning/catamaran_iqv.yaml:
# its sensors' noise and 0.1 s latency, 20 Hz on a 40 Hz plant, the propellers' envelope and 0.2 s lag),
# trial 18 of 32; docs/tuning/catamaran_iqv/report.md. docs/tuning/catamaran_wall_clock/report.md runs
# them on the node set on the wall clock.
k_x: 4.121804428375113
k_psi: 0.674716250416932
lambda_1: 0.16668650635165497
lambda_2: 0.1806307219954175
Gamma_1: 69.49529702710258
Gamma_2: 16.016958250842997
beta_1: 1.511062975433308
beta_2: 0.5738793343907652
gamma: 2.0
