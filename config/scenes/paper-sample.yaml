# paper-sample: a handful of the paper scene's own runs at the paper's size, strain capped, so that
# every rule of the paper path runs at N = 1000 on one machine. Numbers are not physics:
# no 3D run is sheared far enough to jam. Cost, measured 2026-12-18 at b2b665d on the 2-core VM:
# 31 jobs, 6 min 50 s wall, 366 CPU s on one core (docs/performance.md).
# Engine: exact, as the paper scene it samples.
description: >-
  3D N = 1000 at phi = 0.644 (2 shear-jam runs to strain 0.01), 2D N = 1000 at phi = 0.84 (1 run
  to strain 0.05, for Fig. 1), 3D N = 1000 flow at phi 0.60 and 0.62 (1 run each, 3 snapshots).
shear_jam:
  ensembles:
    - {dim: 3, n: 1000, phi: 0.644, seeds: {first: 1, count: 2}}
    - {dim: 2, n: 1000, phi: 0.84, seeds: {first: 1, count: 1}}
  min_strain: 0.0
  max_strain: 0.01
  target_jammed: 3
snapshot: {dim: 2}
prune: {m_dense: 20, n_log: 25, delta_z_max: 1.0}
spectra:
  delta_z: [0.01, 0.02, 0.05, 0.1, 0.2, 0.4]
  p_bins: 6
  omega_grid: {lo: 1.0e-4, hi: 3.0, n_bins: 60}
  delta: 0.35
flow:
  ensembles:
    - {dim: 3, n: 1000, phi: [0.60, 0.62], seeds: {first: 1, count: 1}}
  transient: 0.01
  strain: 0.02
  sample_every: 0.01
fits:
  theta_window: [0.01, 0.3]
  omega_p_window: [null, null]
  p_dz_window: [null, null]
  n_boot: 2000
