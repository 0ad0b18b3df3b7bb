# Benchmarks of the `benchmarks` target (snakemake --cores 2 benchmarks; not part of `all`).
# Validated against workflow/schemas/benchmarks.schema.yaml. Another file can be used with
# JAMFLOW_BENCHMARKS_CONFIG=path. Lengths in d, strains dimensionless, times in seconds.
# Measured cost on the 2-core project machine: see README "Benchmarks".
description: >-
  Engine accuracy against CPU time, factor reuse, CI width against the number of states,
  cost per event and per unit strain against N.
accuracy:
  repeats: 2                  # CPU time = min over repeats (timings on the shared VM vary up to 2x)
  flow:                       # flow observables: means over strain [transient, transient + window]
    {dim: 2, n: 32, phi: 0.78, seeds: [1, 2, 3], transient: 0.1, window: 0.2, samples: 20}
  jam:                        # jamming strain and mu*
    {dim: 2, n: 32, phi: 0.82, seeds: [1, 2, 3, 4], max_strain: 3.0}
  sweeps:                     # one EngineConfig setting at a time; the smallest value is the reference
    max_displacement: [1.0e-2, 3.0e-3, 1.0e-3, 3.0e-4]
    gap_tol: [1.0e-7, 1.0e-8, 1.0e-9, 1.0e-10]
solver:                       # EngineConfig(reuse_factor=False) against True, same seed and window
  repeats: 2
  cases:
    - {dim: 2, n: 32, phi: 0.78, seeds: [1, 2, 3], warmup: 0.1, strain: 0.2}
    - {dim: 3, n: 256, phi: 0.62, seeds: [1], warmup: 0.01, strain: 0.005}
    - {dim: 3, n: 1000, phi: 0.62, seeds: [1], warmup: 0.005, strain: 0.002}
statistics:                   # subsamples of the scene's jammed states / flow runs
  n_min: 3
  n_sizes: 6
  subsets: 20
  n_boot: null                # null: the scene's fits/n_boot
  targets: [0.1, 0.05]        # CI widths to reach
  n_ref: 300                  # the paper's number of jammed states
scaling:                      # flow cost against N, one job per (D, N), each alone on the machine
  ensembles:
    - {dim: 2, phi: 0.80, sizes: [128, 256, 512, 1000, 2000]}
    - {dim: 3, phi: 0.62, sizes: [128, 256, 512, 1000, 2000]}
  seed: 1
  warmup: 0.02                # strain before timing (the start transient costs ~2-3 N events)
  strain: 0.005               # each timed window: at least this strain ...
  min_events: 200             # ... and at least this many collisions
  windows: 2                  # consecutive windows: ms/event = min over windows
  max_seconds: 60             # wall-time cap of the timed windows of one point
  warmup_max_seconds: 180     # wall-time cap of its warm-up (a cut warm-up is flagged: still in the start transient)
