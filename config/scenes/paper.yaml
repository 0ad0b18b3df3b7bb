# paper: the parameters of Lerner, During & Wyart (EPL 2012).
# Cost estimate, measured on this project's 2-core machine (2026-12-13, third session's engine):
# 3D N = 1000 flow at phi = 0.62 has 3.8e4 collision events per unit strain at ~13 CPU ms per
# event, i.e. ~8 min per unit strain per run. At phi = 0.644 two shear-jam runs from the isotropic
# start (seeds 1, 2, both cores busy) reached strain 0.096 and 0.088 in 1950 CPU s each (64151 and
# 61953 events, ~30 CPU ms per event, no jam yet): ~5.6 CPU h per unit strain. Fifth session's
# engine, the same seeds sharing one core: strain 0.077 and 0.067 in 1334 and 1344 CPU s (42556
# and 40807 events, 31-33 CPU ms per event, p ~ 2000, no jam); seed 1 alone on a core: 25-30 CPU
# ms per event up to strain 0.021, 4.2e5 events per unit strain there. Jamming strains at
# N = 1000 are not measured (3D N = 128 at phi = 0.644 jams at strain 0.002-0.06); with a mean of ~5
# a shear-jam run costs ~28 CPU h, so 600 seeds ~ 17000 CPU hours. Flow: 4 phi x 20 seeds x 22
# strain units x 8 min ~ 240 CPU hours.
# Seventh session's engine (own sparse LDL^t, vectorised solves): 1.52x fewer CPU ms per event than
# the sixth's on the saved phi = 0.644 state at strain 0.021 (20.7-21.0 against 31.4-31.9,
# alternating runs, one core, a slow hour) and 9.9 CPU ms per event in the phi = 0.62 flow scaling
# window: ~3.7 CPU h per unit strain at 0.644, ~18 CPU h per shear-jam run, 600 seeds ~ 11000 CPU
# hours; flow ~6.3 min per unit strain, ~185 CPU hours.
# Ninth session's engine (CHOLMOD factor kept current by row changes), alternating with 33b56a5 on
# a phi = 0.644 state at strain 0.03 (600 events, one core, quiet hour): 12.5-13.4 against
# 12.5-14.0 CPU ms per event, 5.97e5 events per unit strain (the same trajectory): ~2.1-2.2 CPU h per
# unit strain in that hour for both engines, so the engine did not change this estimate; at the
# slow hour's ~3.7 CPU h per unit strain and a mean of ~5 strain units per run, 600 seeds ~ 6000-11000
# CPU hours (docs/measurements.md).
# Pruning: ~0.1 s per m (factorisation + shift-invert Lanczos at Nc ~ 3000), ~5 s per state;
# full spectra (dense eigvalsh, Nc ~ 3000) ~10 s per configuration. Not runnable on 2 cores.
# Run it on SLURM: snakemake --profile profiles/slurm --config scene=paper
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
prune: {m_dense: 20, n_log: 25, delta_z_max: 1.0}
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
