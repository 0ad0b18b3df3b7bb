# large: the default scene plus 3D N = 128 and N = 256 jammed states and N = 256 flows, for a
# finite-size table with three 3D sizes of jammed states and two of flows.
# N = 128 at phi 0.625: 66 of 160 runs jammed after strain 2 (aa43fc0, 2026-12-21). N = 256 jammed at phi 0.632: three runs on a quiet
# core jammed at strain 1.35 (29 CPU s), 4.34 (98 s) and not by 6 (134 s): about a third usable,
# ~250 CPU s per state jammed after strain >= 2; 450 seeds for ~150 such states.
# Flows: the default scene's rule, a ladder of five phi in steps of 0.005 ending at the jamming
# edge (N = 256, strain 1.5: 0.63 4 of 4 flowed, 0.635 4 of 4 jammed, keeping 4-21 snapshots each).
# Engine: exact, as the default scene it contains; at N = 256 the stepped engine's flows keep p, mu, z
# at strain step 1e-3 but not its pooled P(f/<f>) (KS p = 0.007, docs/benchmarks.md, 2026-12-24).
description: >-
  The default scene's ensembles plus 3D N = 128 (phi 0.625) and N = 256 (phi 0.632) states jammed
  after strain >= 2 and 3D N = 256 flows on a ladder of five packing fractions up to the jamming
  edge, so that the finite-size table has three 3D sizes of jammed states and two of flows; hours
  on 2 cores.
shear_jam:
  ensembles:
    - {dim: 3, n: 64, phi: 0.62, seeds: {first: 1, count: 300}}
    - {dim: 3, n: 128, phi: 0.625, seeds: {first: 1, count: 160}}
    - {dim: 3, n: 256, phi: 0.632, seeds: {first: 1, count: 450}}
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
    - {dim: 3, n: 256, phi: [0.615, 0.62, 0.625, 0.63, 0.635], seeds: {first: 1, count: 16}}
  transient: 0.3
  strain: 1.2
  sample_every: 0.05
fits:
  theta_window: [0.01, 0.5]
  omega_p_window: [null, null]
  p_dz_window: [null, null]
  n_boot: 1000
