# default: what `make reproduce` runs (target <= 30 min on 2 cores).
# Chosen by measurement (2026-12-13, this engine): 2D N = 32 at phi = 0.80 shear-jams after strains
# spread from 0.5 to 6 (of 11 seeds: 3 after >= 2, 4 before, 4 not within 6), 1-16 s per run;
# phi = 0.82 jams within 0.5 (too early), 0.79 rarely within 4. 3D N = 32: phi = 0.62 jams within
# 0.7, phi = 0.58-0.60 not within 6; 0.61 is in between. Flow 2D N = 32: ~4 s per unit strain.
# Fidelity cost against the paper: N = 32 instead of 3D N = 1000; jammed after strain >= 1 instead
# of >= 2 (at N = 32 only ~25 % of runs jam after 2); tens instead of 300 states and flow
# configurations per pressure bin; iterative rattler removal leaves no backbone in ~80 % of N = 32
# flow snapshots, so flow delta z rests on the rest. Exponents carry large finite-size errors.
description: >-
  Small systems (2D N = 32, 3D N = 32), 208 shear-jam runs and 24 short flow runs; targets about
  half an hour on 2 cores.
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
    - {dim: 2, n: 32, phi: [0.77, 0.78, 0.79, 0.80], seeds: {first: 1, count: 6}}
  transient: 0.5
  strain: 2.0
  sample_every: 0.05
fits:
  theta_window: [0.01, 0.5]
  omega_p_window: [null, null]
  p_dz_window: [null, null]
  n_boot: 1000
