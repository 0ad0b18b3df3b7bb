# smoke: every rule exercised, tiny systems, <= 3 min on 2 cores (used by tests/test_workflow.py).
# Engine: exact (the default; the stepped engine is tested on its own in tests/test_stepped.py).
description: >-
  Tiny 2D systems (N = 32) so that every rule runs in a couple of minutes; numbers are not physics.
shear_jam:
  ensembles:
    - {dim: 2, n: 32, phi: 0.82, seeds: {first: 1, count: 4}}
  min_strain: 0.2        # seed 1 jams at 0.16: exercises the 'jammed_early' branch
  max_strain: 1.0
  target_jammed: 3
snapshot: {dim: 2}       # Fig. 1a: first jammed 2D state
prune: {m_dense: 10, n_log: 5, delta_z_max: 1.0}
spectra:
  delta_z: [0.1, 0.3, 0.6]   # constructed configurations whose full spectrum is kept (Fig. 2a/b)
  p_bins: 3
  omega_grid: {lo: 1.0e-3, hi: 3.0, n_bins: 30}
  delta: 0.35
flow:
  ensembles:
    - {dim: 2, n: 32, phi: [0.76, 0.78], seeds: {first: 1, count: 1}}
  transient: 0.2
  strain: 0.4
  sample_every: 0.05
fits:
  theta_window: [0.02, 0.6]
  omega_p_window: [null, null]
  p_dz_window: [null, null]
  n_boot: 200
