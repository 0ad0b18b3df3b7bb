# default: what `make reproduce` runs (<= 30 min on 2 cores).
# Sizes were chosen by measurement (2D N = 32 at phi = 0.82: 6-12 s per shear-jam run including
# start-up; flow 2D N = 32 at phi = 0.78: ~12 s per unit strain). Fidelity cost against the paper:
# 2D N = 32 and 3D N = 32 instead of 3D N = 1000, jamming after strain >= 0.2 instead of >= 2,
# tens instead of 300 configurations per pressure bin; exponents carry large finite-size errors.
description: >-
  Small systems (2D N = 32, 3D N = 32), ~100 shear-jam runs and short flow runs; finishes in about
  half an hour on 2 cores.
shear_jam:
  ensembles:
    - {dim: 2, n: 32, phi: 0.82, seeds: {first: 1, count: 80}}
    - {dim: 3, n: 32, phi: 0.64, seeds: {first: 1, count: 40}}
  min_strain: 0.2
  max_strain: 2.0
  target_jammed: 60
snapshot: {dim: 2}
prune: {m_dense: 20, n_log: 10, delta_z_max: 1.0}
spectra:
  delta_z: [0.05, 0.1, 0.2, 0.4, 0.8]
  p_bins: 5
  omega_grid: {lo: 1.0e-3, hi: 3.0, n_bins: 40}
  delta: 0.35
flow:
  ensembles:
    - {dim: 2, n: 32, phi: [0.74, 0.76, 0.78, 0.80], seeds: {first: 1, count: 4}}
  transient: 0.5
  strain: 2.0
  sample_every: 0.05
fits:
  theta_window: [0.01, 0.5]
  omega_p_window: [null, null]
  p_dz_window: [null, null]
  n_boot: 1000
