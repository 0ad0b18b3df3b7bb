"""Engine cost: events per unit strain, time per event (CPU and wall), CPU time per
unit strain, and the share of wall time in the linear solves (LCP + projection)
versus the collision search.

Flow at phi = 0.80 (2D) and 0.62 (3D), after a warm-up from the isotropic start;
the measurement is ``jamflow.bench.measure.scaling_point`` (also run by
`snakemake benchmarks`). Time per event is the smallest over ``--windows``
consecutive windows: this machine's timings vary up to 2x with its load.

Usage: python benchmarks/engine.py [--strain 0.01] [--warmup 0.02] [--sizes 256 1000] [--dims 2 3]
Prints a table; nothing is asserted.
"""
from __future__ import annotations

import argparse

from jamflow.bench.measure import scaling_point, warm_engine

PHI = {2: 0.80, 3: 0.62}
COLUMNS = ["dim", "n", "phi", "strain", "events_per_strain", "ms_per_event_cpu", "ms_per_event_wall",
           "s_per_strain", "solve_share", "search_share"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--strain", type=float, default=0.01, help="strain of each timed window")
    parser.add_argument("--warmup", type=float, default=0.02)
    parser.add_argument("--windows", type=int, default=2)
    parser.add_argument("--sizes", type=int, nargs="+", default=[256, 1000])
    parser.add_argument("--dims", type=int, nargs="+", default=[2, 3])
    args = parser.parse_args()
    warm_engine()
    print(" | ".join(COLUMNS) + "   (s_per_strain: CPU s per unit strain)")
    for dim in args.dims:
        for n in args.sizes:
            row = scaling_point(dim, n, PHI[dim], 1, args.warmup, args.strain, 0, args.windows)
            print(" | ".join(f"{row[c]:.4g}" if isinstance(row[c], float) else str(row[c]) for c in COLUMNS),
                  flush=True)


if __name__ == "__main__":
    main()
