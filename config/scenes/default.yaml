# default: what `make reproduce` runs (target <= 30 min on 2 cores).
# Why these values: docs/benchmarks.md (How the scenes' values were chosen).
description: >-
  Small systems (2D N = 32, 3D N = 32), 208 shear-jam runs, and 9 flow runs of 2D N = 256 near
  jamming; targets about half an hour on 2 cores.
shear_jam:
  ensembles:
    - {dim: 2, n: 32, phi: 0.80, seeds: {first: 1, count: 160}}
    - {dim: 3, n: 32, phi: 0.61, seeds: {first: 1, count: 48}}
  min_strain: 1.0
  max_strain: 4.0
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
    - {dim: 2, n: 256, phi: [0.825, 0.828, 0.831], seeds: {first: 1, count: 3}}
  transient: 0.3
  strain: 1.2
  sample_every: 0.05
fits:
  theta_window: [0.01, 0.5]
  omega_p_window: [null, null]
  p_dz_window: [null, null]
  n_boot: 1000
