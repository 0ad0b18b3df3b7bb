"""Solver strategy: a fresh factorisation for every linear solve versus the factor
cache (CG preconditioned by the CHOLMOD factor kept current by row changes).

Same seed, same strain window; prints time per event for both, the speed-up, and
the largest position difference at the end (the two agree to the CG tolerance
until the chaotic dynamics amplifies it). The measurement is
``jamflow.bench.measure.solver_comparison`` (also run by `snakemake benchmarks`).

Usage: python benchmarks/factor_reuse.py [--dim 3 --n 256 --phi 0.62 --strain 0.005]
"""
from __future__ import annotations

import argparse

from jamflow.bench.measure import solver_comparison


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dim", type=int, default=3)
    parser.add_argument("--n", type=int, default=256)
    parser.add_argument("--phi", type=float, default=0.62)
    parser.add_argument("--warmup", type=float, default=0.01)
    parser.add_argument("--strain", type=float, default=0.005)
    parser.add_argument("--repeats", type=int, default=1, help="CPU time = min over repeats")
    args = parser.parse_args()
    r = solver_comparison(args.dim, args.n, args.phi, 1, args.warmup, args.strain, args.repeats)
    print("D | N | phi | CPU ms/event fresh | CPU ms/event reuse | speed-up | events fresh/reuse | max |dx| at end [d]")
    print(f"{r['dim']} | {r['n']} | {r['phi']} | {r['ms_per_event_fresh']:.2f} | {r['ms_per_event_reuse']:.2f} | "
          f"{r['speedup']:.2f} | {r['events_fresh']}/{r['events_reuse']} | {r['max_dx']:.2e}")


if __name__ == "__main__":
    main()
