# large: the default scene plus a second 3D size for the finite-size table (issue 17).
# N = 128 at phi 0.625: docs/measurements.md (fifteenth session); N = 256 flows: sixteenth and
# seventeenth sessions (five packing fractions, 16 seeds: 400 snapshots each; the five log-spaced
# pressure bins of Fig. 4 then hold 520 / 648 / 466 / 315 / 51 of them).
# Cost: 2.6 CPU h of shear-jam runs and 0.5 CPU h of N = 256 flows beyond the default scene.
description: >-
  The default scene's ensembles plus 3D N = 128 states jammed after strain >= 2 at phi = 0.625
  and 3D N = 256 flows at the N = 128 flows' packing fractions, so that the finite-size table
  has two 3D sizes of jammed states and of flows; hours on 2 cores.
shear_jam:
  ensembles:
    - {dim: 3, n: 64, phi: 0.62, seeds: {first: 1, count: 300}}
    - {dim: 3, n: 128, phi: 0.625, seeds: {first: 1, count: 160}}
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
    - {dim: 3, n: 128, phi: [0.56, 0.59, 0.615], seeds: {first: 1, count: 4}}
    - {dim: 3, n: 256, phi: [0.56, 0.575, 0.59, 0.6025, 0.615], seeds: {first: 1, count: 16}}
  transient: 0.3
  strain: 1.2
  sample_every: 0.05
fits:
  theta_window: [0.01, 0.5]
  omega_p_window: [null, null]
  p_dz_window: [null, null]
  n_boot: 1000
