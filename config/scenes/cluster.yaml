# cluster: 3D N = 512, the size between the large scene and the paper's N = 1000, for SLURM
# (`snakemake --profile profiles/slurm --config scene=cluster`); price it with
# `jamflow plan --scene cluster` (config/costs.yaml extrapolates N = 512 from N = 256 and 1000).
# The flow ladder follows the default scene's rule (five phi in steps of 0.005 ending where half of
# the runs shear-jam within strain 1.5): N = 512 probes, 0.635 2 of 2 flowed (p ~ 70-200, mu
# 0.18-0.20), 0.64 2 of 2 jammed. Not measured: the fraction jammed after strain >= 2 at
# phi = 0.636; run `jamflow scan --dim 3 --n 512 --phi 0.632,0.636,0.64 --seeds 1,2,3,4 --max-strain 8`
# first and move phi to where about a third of the runs jam after strain 2.
# Engine: exact. The stepped engine (strain step 1e-3) would cost ~3.5x less at N = 512, but its
# statistics are measured at N <= 256 only (docs/benchmarks.md, 2026-12-24).
description: >-
  3D N = 512 states jammed after strain >= 2 at phi = 0.636 and 3D N = 512 flows on a ladder of
  five packing fractions up to the (extrapolated) jamming edge, beside the default scene's N = 64
  states, for the finite-size trend towards the paper's N = 1000; a cluster.
shear_jam:
  ensembles:
    - {dim: 3, n: 64, phi: 0.62, seeds: {first: 1, count: 300}}
    - {dim: 3, n: 512, phi: 0.636, seeds: {first: 1, count: 450}}
    - {dim: 2, n: 32, phi: 0.80, seeds: {first: 1, count: 60}}
  min_strain: 2.0
  max_strain: 8.0
  runs_per_job: 5
  target_jammed: 150
snapshot: {dim: 2}
prune: {m_dense: 20, n_log: 10, delta_z_max: 1.0, dims: [3]}
spectra:
  delta_z: [0.05, 0.1, 0.2, 0.4, 0.8]
  p_bins: 5
  omega_grid: {lo: 1.0e-3, hi: 3.0, n_bins: 40}
  delta: 0.35
flow:
  ensembles:
    - {dim: 3, n: 512, phi: [0.62, 0.625, 0.63, 0.635, 0.64], seeds: {first: 1, count: 16}}
  transient: 0.3
  strain: 1.2
  sample_every: 0.05
fits:
  theta_window: [0.01, 0.5]
  omega_p_window: [null, null]
  p_dz_window: [null, null]
  n_boot: 1000
