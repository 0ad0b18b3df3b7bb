# paper: the parameters of Lerner, During & Wyart (EPL 2012).
# Why these values: docs/benchmarks.md (How the scenes' values were chosen).
# Cost (`jamflow plan --scene paper`, config/costs.yaml of 2026-12-21): 2340 jobs, <= 16,700 CPU h with
# every shear-jam run to strain 20 (27.4 CPU h each: 5.8e5 events per unit strain at 8.5 CPU ms, i.e.
# 1.37 CPU h per unit strain, measured at 3D N = 1000 phi 0.644); ~4,300 CPU h if they jam by strain
# ~5 (the N = 1000 jamming strains are not measured); flow 178 CPU h; analyses 16 CPU h.
# Engine: exact. The stepped engine's statistics are measured at N <= 256 only and its cost at phi
# 0.644 in docs/benchmarks.md (2026-12-24); `engine: {engine: stepped}` prices it by `jamflow plan`.
description: >-
  3D N = 1000 at phi = 0.644, 300 states jammed after strain >= 2, 2D states for Fig. 1,
  flow ensembles with >= 300 configurations per pressure bin.
shear_jam:
  ensembles:
    - {dim: 3, n: 1000, phi: 0.644, seeds: {first: 1, count: 600}}
    - {dim: 2, n: 1000, phi: 0.84, seeds: {first: 1, count: 100}}
  min_strain: 2.0
  max_strain: 20.0
  target_jammed: 300
snapshot: {dim: 2}
prune: {m_dense: 20, n_log: 25, delta_z_max: 1.0, dims: [3]}
spectra:
  delta_z: [0.01, 0.02, 0.05, 0.1, 0.2, 0.4]
  p_bins: 6
  omega_grid: {lo: 1.0e-4, hi: 3.0, n_bins: 60}
  delta: 0.35
flow:
  ensembles:
    - {dim: 3, n: 1000, phi: [0.60, 0.61, 0.62, 0.63], seeds: {first: 1, count: 20}}
  transient: 2.0
  strain: 20.0
  sample_every: 1.0
fits:
  theta_window: [0.01, 0.3]
  omega_p_window: [null, null]
  p_dz_window: [null, null]
  n_boot: 2000
