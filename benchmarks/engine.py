"""Engine cost: events per unit strain, time per event, time per unit strain, and the
share of time in the linear solves (LCP + projection) versus the collision search.

Usage: python benchmarks/engine.py [--strain 0.05] [--sizes 256 1000] [--dims 2 3]
Flow at phi = 0.80 (2D) and 0.62 (3D), after a short warm-up from the isotropic start.
Prints a table; nothing is asserted.
"""
from __future__ import annotations

import argparse
import time

from jamflow.engine import Simulation
from jamflow.packing import isotropic_packing

PHI = {2: 0.80, 3: 0.62}


def measure(dim: int, n: int, strain: float, warmup: float, seed: int = 1) -> dict:
    x, radii, box, _ = isotropic_packing(dim, n, PHI[dim], seed)
    sim = Simulation(x, radii, box)
    while sim.strain < warmup:
        sim.step(warmup)
    events0, steps0, solve0, search0 = sim.events, sim.steps, sim.time_solve, sim.time_search
    t0 = time.perf_counter()
    while sim.strain < warmup + strain:
        if sim.step(warmup + strain).jammed:
            break
    wall = time.perf_counter() - t0
    done = sim.strain - warmup
    events = sim.events - events0
    return {
        "D": dim, "N": n, "phi": PHI[dim], "strain": done,
        "events_per_strain": events / done, "steps_per_strain": (sim.steps - steps0) / done,
        "ms_per_event": 1e3 * wall / max(events, 1), "ms_per_step": 1e3 * wall / max(sim.steps - steps0, 1),
        "s_per_strain": wall / done,
        "solve_share": (sim.time_solve - solve0) / wall, "search_share": (sim.time_search - search0) / wall,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--strain", type=float, default=0.05)
    parser.add_argument("--warmup", type=float, default=0.05)
    parser.add_argument("--sizes", type=int, nargs="+", default=[256, 1000])
    parser.add_argument("--dims", type=int, nargs="+", default=[2, 3])
    args = parser.parse_args()
    cols = ["D", "N", "phi", "strain", "events_per_strain", "steps_per_strain", "ms_per_event", "ms_per_step",
            "s_per_strain", "solve_share", "search_share"]
    print(" | ".join(cols))
    for dim in args.dims:
        for n in args.sizes:
            row = measure(dim, n, args.strain, args.warmup)
            print(" | ".join(f"{row[c]:.4g}" if isinstance(row[c], float) else str(row[c]) for c in cols), flush=True)


if __name__ == "__main__":
    main()
