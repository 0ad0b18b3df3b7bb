# default: what `make reproduce` runs (target <= 30 min on 2 cores).
# Chosen by measurement (2026-12-13, this engine): 2D N = 32 at phi = 0.80 shear-jams after strains
# spread from 0.5 to 6 (of 11 seeds: 3 after >= 2, 4 before, 4 not within 6), 1-16 s per run;
# phi = 0.82 jams within 0.5 (too early), 0.79 rarely within 4. 3D N = 32: phi = 0.62 jams within
# 0.7, phi = 0.58-0.60 not within 6; 0.61 is in between.
# Flow is 2D N = 256 close to jamming (second session): at N = 32 iterative rattler removal left no
# backbone in ~80 % of snapshots. 2D N = 256 seed 1, strain 0.3-1.3: phi = 0.82 undefined delta z in
# 46 % of snapshots, 0.825 in 43 % (delta z 0.23-0.51), 0.83 in 10 % (delta z 0.08-0.55, p 8-480,
# ~50 s per run); 0.835 shear-jammed at strain 0.2.
# Fidelity cost against the paper: N = 32 instead of 3D N = 1000 for the jammed states; jammed after
# strain >= 1 instead of >= 2 (at N = 32 only ~25 % of runs jam after 2); tens instead of 300 states
# and flow configurations per pressure bin. Exponents carry large finite-size errors.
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
