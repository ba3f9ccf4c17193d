# Benchmark controller for benchmarks/configs/modal20_4x4.yaml: K_h = 273.2 I gives k_h G(0) <= 0.5
# (largest eigenvalue of G(0) is 0.00183); the fastest mode is 3.25e+03 rad/s, sampled at 50 kHz.
name: modal20_4x4_multi
description: Benchmark multi-HIGS for modal20_4x4
controller:
  type: multi_higs
  k_h: [273.2, 273.2, 273.2, 273.2]
  omega_h: [200.0, 200.0, 200.0, 200.0]
implementation:
  sample_rate_hz: 50000
  delay_samples: 0
  output_limit: null
