# Measured cost of the engine and the analyses, read by `jamflow plan` (jamflow.pipeline.plan).
# Each run point: events per unit strain and CPU ms per event at (dim, n, phi), with where it was
# measured (the commit named; CHANGELOG.md says what changed since). The VM's speed varies by up to 2x between hours:
# the ms per event are those of the hour named.
runs:
  - {dim: 2, n: 32, phi: 0.80, events_per_strain: 191, ms_per_event: 8.5,
     source: "default scene, 160 shear-jam runs, wall s / events, both cores busy (2026-12-16, 3ec45e0)"}
  - {dim: 3, n: 32, phi: 0.61, events_per_strain: 633, ms_per_event: 5.0,
     source: "default scene, 48 shear-jam runs, both cores busy (2026-12-16, 3ec45e0)"}
  - {dim: 2, n: 256, phi: 0.80, events_per_strain: 1450, ms_per_event: 1.71,
     source: "benchmarks/engine.py, quiet hour (2026-12-16, f5c9532)"}
  - {dim: 2, n: 256, phi: 0.828, events_per_strain: 6700, ms_per_event: 4.3,
     source: "default scene, 9 flow runs at phi 0.825-0.831, both cores busy (2026-12-16, 3ec45e0)"}
  - {dim: 2, n: 1000, phi: 0.80, events_per_strain: 9850, ms_per_event: 2.25,
     source: "benchmarks/engine.py, quiet hour (2026-12-16, f5c9532)"}
  - {dim: 3, n: 256, phi: 0.62, events_per_strain: 9100, ms_per_event: 1.93,
     source: "benchmarks/engine.py, quiet hour (2026-12-16, f5c9532)"}
  - {dim: 3, n: 256, phi: 0.56, events_per_strain: 2040, ms_per_event: 2.7,
     source: "large scene, 13 flow runs of strain 1.5 (transient included): 39,693 events in 107.5 run s, both cores busy (2026-12-21, 547fa73)"}
  - {dim: 3, n: 256, phi: 0.59, events_per_strain: 3680, ms_per_event: 2.7,
     source: "large scene, 13 flow runs of strain 1.5: 71,810 events in 195.4 run s, both cores busy (2026-12-21, 547fa73)"}
  - {dim: 3, n: 256, phi: 0.575, events_per_strain: 2690, ms_per_event: 2.2,
     source: "large scene, 16 flow runs of strain 1.5: 64,644 events in 144.4 run s, both cores busy (2026-12-22, a2d9222)"}
  - {dim: 3, n: 256, phi: 0.6025, events_per_strain: 5310, ms_per_event: 2.1,
     source: "large scene, 16 flow runs of strain 1.5: 127,478 events in 266.4 run s, both cores busy (2026-12-22, a2d9222)"}
  - {dim: 3, n: 256, phi: 0.615, events_per_strain: 8650, ms_per_event: 2.9,
     source: "large scene, 13 flow runs of strain 1.5: 168,695 events in 488.4 run s, both cores busy (2026-12-21, 547fa73)"}
  - {dim: 3, n: 256, phi: 0.625, events_per_strain: 15600, ms_per_event: 0.67,
     source: "jamflow flow, 4 runs of strain 1.5 (transient included), none jammed: 93,529 events in 62.4 user CPU s, one other job on the machine (2026-12-24, 295c5df)"}
  - {dim: 3, n: 256, phi: 0.63, events_per_strain: 21400, ms_per_event: 0.71,
     source: "jamflow flow, 4 runs of strain 1.5, none jammed: 128,141 events in 91.2 user CPU s, one other job on the machine (2026-12-24, 295c5df)"}
  - {dim: 3, n: 512, phi: 0.635, events_per_strain: 89000, ms_per_event: 1.45,
     source: "jamflow flow, 2 runs of strain 1.5, none jammed: 267,027 events in 387.8 user CPU s, the other core busy (2026-12-24, 491a65a)"}
  - {dim: 3, n: 1000, phi: 0.62, events_per_strain: 50700, ms_per_event: 7.2,
     source: "whole flow from the isotropic start to strain 0.8: 40,564 events, 292 CPU s (2026-12-16, f5c9532)"}
  - {dim: 3, n: 64, phi: 0.615, events_per_strain: 1700, ms_per_event: 1.1,
     source: "jamflow scan --jobs 2, phi 0.612-0.618, 72 runs (46 unjammed by strain 4: 1,697 events per unit strain), 452 CPU s over 412,000 events, the compiled step (2026-12-21, b627ed8)"}
  - {dim: 3, n: 64, phi: 0.62, events_per_strain: 2250, ms_per_event: 1.2,
     source: "jamflow scan --jobs 2, max strain 8, 40 runs (17 jammed after strain 2, 1 unjammed): 251.9 CPU s over 2.1e5 events (2026-12-21, 5c9cc5f)"}
  - {dim: 3, n: 128, phi: 0.62, events_per_strain: 4990, ms_per_event: 1.7,
     source: "jamflow scan, 8 runs unjammed by strain 4 (18,900-21,300 events, 30-37 CPU s each), other core busy (2026-12-21, 45b5b17)"}
  - {dim: 3, n: 128, phi: 0.625, events_per_strain: 6940, ms_per_event: 1.71,
     source: "large scene, 160 shear-jam runs to max strain 8 (66 jammed after 2, 60 unjammed): 5.55e6 events in 9,473 run seconds, both cores busy (2026-12-21, aa43fc0)"}
  - {dim: 3, n: 1000, phi: 0.644, events_per_strain: 581000, ms_per_event: 8.5,
     source: "600 events of a state at strain 0.03 from the isotropic start, 7.6 / 9.4 CPU ms per event in two runs, other core busy (2026-12-21, 45b5b17)"}
# The stepped engine (EngineConfig.engine = stepped): CPU per unit strain of the exact engine over that of
# the stepped one at strain_step, both from the same start in one process (jamflow.bench.stepped_front.cost,
# flows of 3D phi 0.62: window strain 0.1-0.2, and N = 1000 whole from the isotropic start to strain 0.8);
# `jamflow plan` divides the exact ms per event by the point nearest in log N, then phi, then step.
stepped:
  - {dim: 3, n: 256, phi: 0.62, strain_step: 2.0e-3, cost_ratio: 4.5,
     source: "6.55 / 1.45 CPU s per strain, load 5 on 2 cores (2026-12-24, deef24f with the warm active set of f7cc4ac)"}
  - {dim: 3, n: 256, phi: 0.62, strain_step: 1.0e-3, cost_ratio: 3.0,
     source: "6.55 / 2.19 CPU s per strain, load 5 on 2 cores (2026-12-24, deef24f)"}
  - {dim: 3, n: 512, phi: 0.62, strain_step: 2.0e-3, cost_ratio: 5.8,
     source: "22.1 / 3.84 CPU s per strain, load 5 on 2 cores (2026-12-24, deef24f)"}
  - {dim: 3, n: 512, phi: 0.62, strain_step: 1.0e-3, cost_ratio: 3.5,
     source: "22.1 / 6.24 CPU s per strain, load 5 on 2 cores (2026-12-24, deef24f)"}
  - {dim: 3, n: 1000, phi: 0.62, strain_step: 2.0e-3, cost_ratio: 6.1,
     source: "whole run to strain 0.8: 101.5 / 16.6 CPU s per strain, load 3 on 2 cores (2026-12-24, 426097d)"}
  - {dim: 3, n: 1000, phi: 0.62, strain_step: 1.0e-3, cost_ratio: 4.8,
     source: "whole run to strain 0.8: 101.5 / 21.1 CPU s per strain, load 3 on 2 cores (2026-12-24, 426097d)"}
  - {dim: 3, n: 256, phi: 0.62, strain_step: 5.0e-4, cost_ratio: 1.9,
     source: "6.55 / 3.49 CPU s per strain, load 5 on 2 cores (2026-12-24, deef24f)"}
  - {dim: 3, n: 512, phi: 0.62, strain_step: 5.0e-4, cost_ratio: 2.4,
     source: "22.1 / 9.30 CPU s per strain, load 5 on 2 cores (2026-12-24, deef24f)"}
  - {dim: 3, n: 1000, phi: 0.62, strain_step: 5.0e-4, cost_ratio: 3.3,
     source: "92.7 / 28.3 CPU s per strain, window 0.1-0.2, load 5 on 2 cores (2026-12-24, deef24f)"}
  - {dim: 3, n: 2000, phi: 0.62, strain_step: 5.0e-4, cost_ratio: 5.1,
     source: "487 / 95.8 CPU s per strain, load 5 on 2 cores (2026-12-24, deef24f)"}
  - {dim: 3, n: 1000, phi: 0.644, strain_step: 2.0e-3, cost_ratio: 1.4,
     source: "strain 0.02-0.03 after an exact transient: 16.8 CPU s, 3 handovers, 3,500 exact events (1,680 s per strain), against the exact engine's 2,391 s per strain over 0-0.1 in another hour (2026-12-24, 426097d)"}
  - {dim: 3, n: 2000, phi: 0.62, strain_step: 2.0e-3, cost_ratio: 7.4,
     source: "487 / 66.2 CPU s per strain, load 5 on 2 cores (2026-12-24, deef24f)"}
  - {dim: 3, n: 2000, phi: 0.62, strain_step: 1.0e-3, cost_ratio: 5.2,
     source: "487 / 94.4 CPU s per strain, load 5 on 2 cores (2026-12-24, deef24f)"}
# Growth with N where a (dim, n) is not measured: events per strain ~ N^events_exponent,
# ms per event ~ N^ms_exponent (the benchmarks' scaling part, measured by 2026-12-14 and recorded
# in f5c9532: 1.12 / 0.21 in 2D at phi 0.80, 1.04 / 0.84 in 3D at phi 0.62).
scaling:
  2: {events_exponent: 1.12, ms_exponent: 0.21}
  3: {events_exponent: 1.04, ms_exponent: 0.84}
# Seconds of the analyses beyond the ~3 s start of a process, at the N measured: prune_s per state
# (every m of its grid), spectra_s per full spectrum of N (one per delta z of a state, one per flow
# snapshot), snapshot_s per flow snapshot (lowest mode only).
analyses:
  - {n: 32, prune_s: 0.05, spectra_s: 0.004, snapshot_s: 0.002,
     source: "default scene CSV 'seconds': 0.05 s per state over 16 m, 0.02 s per 5 spectra (3ec45e0)"}
  - {n: 1000, prune_s: 5.0, spectra_s: 10.0, snapshot_s: 0.1,
     source: "measured by 2026-12-14, recorded in f5c9532: ~0.1 s per m, ~5 s per state, ~10 s per dense spectrum at Nc ~ 3000"}
process_start_s: 3.0
