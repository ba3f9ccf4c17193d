# The 2-DOF MEMS nanopositioner of the reference paper (Shi, Nikooienejad, Petersen, Moheimani,
# "Negative Imaginary Control Using Hybrid Integrator-Gain Systems: Application to MEMS
# Nanopositioner", section "Illustrative example"). A, B, C exactly as printed there, D = 0.
name: mems_2dof_family
description: >-
  2-DOF electrostatic MEMS nanopositioner, comb-drive force inputs (X, Y) to piezoresistive
  position sensors, identified from measured FRD up to 25 kHz. Matrices as printed in the paper
  (two decimals; A[1][2] with three).
source: Shi et al., reference paper, eq. (state_space_model)
state_space:
  A:
    - [6989.99, 22987.75, 4565.46, -1067.36]
    - [-25554.29, -7675.92, -1058.081, -4147.69]
    - [1399.21, 505.53, -7758.92, 24470.97]
    - [569.57, -1001.98, -24272.18, 7329.32]
  B:
    - [157.81, 24.58]
    - [-197.95, 12.53]
    - [33.58, -89.97]
    - [-18.69, -86.94]
  C:
    - [-98.83, -79.75, -17.51, -21.31]
    - [17.07, -27.97, -155.24, 161.47]
precision: auto
inputs: [x, y]
outputs: [x, y]
implementation:
  sample_rate_hz: 80000
family:
  modes:
    all: {frequency: [0.95, 1.05], damping: [0.5, 2.0], gain: [0.9, 1.1]}
