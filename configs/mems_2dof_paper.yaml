# The multi-HIGS of the reference paper for the 2-DOF MEMS nanopositioner:
# K_h = diag(0.5617, 0.6003) from the LMI K_h^-1 - G(0) > 0 (YALMIP + MOSEK in the paper),
# omega_h = diag(1.1516e4, 1.1560e4) rad/s tuned by experiment; run on dSPACE at 80 kHz.
name: mems_2dof_paper
description: Paper's TITO multi-HIGS design
controller:
  type: multi_higs
  k_h: [0.5617, 0.6003]
  omega_h: [11516, 11560]
implementation:
  sample_rate_hz: 80000
  delay_samples: 0
  output_limit: null
