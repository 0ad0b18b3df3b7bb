# default: what `make reproduce` runs (target <= 30 min on 2 cores).
# Why these values: docs/benchmarks.md (How the scenes' values were chosen).
# Flows: a ladder of five packing fractions in steps of 0.005 that ends at the jamming edge, the
# first phi at which at least half of the probe runs shear-jam within the sampled strain (3D
# N = 128, strain 1.5 from the isotropic start: 0.625 7 of 8 flowed, 0.63 6 of 6 jammed), so that
# the top pressure bins come as close to mu* as flows of this size allow; the snapshots of runs
# that jam are kept (summary.json flow_jammed).
# Engine: exact. Its 2D ensembles have no measurement of the stepped engine, and at 3D N = 64 the
# stepped engine saves 1.5-2.3x only (300 seeds: 515 CPU s exact, 342 at strain step 1e-3, 226 at
# 3e-3, shared machine, 2026-12-24), though its jamming strains, mu* and P(f0) match (docs/benchmarks.md).
description: >-
  3D N = 64 states jammed after strain >= 2 at phi = 0.62 (Table 1, Figs. 2-4), 2D N = 32 states
  for Fig. 1 (network picture, 2D P(f)), and 3D N = 128 flows at five packing fractions up to the
  jamming edge; targets under half an hour on 2 cores.
shear_jam:
  ensembles:
    - {dim: 3, n: 64, phi: 0.62, seeds: {first: 1, count: 300}}
    - {dim: 2, n: 32, phi: 0.80, seeds: {first: 1, count: 60}}
  min_strain: 2.0
  max_strain: 8.0
  runs_per_job: 10
  target_jammed: 100
snapshot: {dim: 2}
prune: {m_dense: 20, n_log: 10, delta_z_max: 1.0, dims: [3]}
spectra:
  delta_z: [0.05, 0.1, 0.2, 0.4, 0.8]
  p_bins: 5
  omega_grid: {lo: 1.0e-3, hi: 3.0, n_bins: 40}
  delta: 0.35
flow:
  ensembles:
    - {dim: 3, n: 128, phi: [0.61, 0.615, 0.62, 0.625, 0.63], seeds: {first: 1, count: 16}}
  transient: 0.3
  strain: 1.2
  sample_every: 0.05
fits:
  theta_window: [0.01, 0.5]
  omega_p_window: [null, null]
  p_dz_window: [null, null]
  n_boot: 1000
