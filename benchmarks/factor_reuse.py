"""Solver strategy: a fresh factorisation for every linear solve versus the factor
cache (CG preconditioned by a reused factor with low-rank corrections).

Same seed, same strain window; prints time per event for both, the speed-up, and
the largest position difference at the end (the two agree to the CG tolerance
until the chaotic dynamics amplifies it).

Usage: python benchmarks/factor_reuse.py [--dim 3 --n 256 --phi 0.62 --strain 0.005]
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from jamflow.engine import EngineConfig, Simulation
from jamflow.packing import isotropic_packing


def run(x, radii, box, reuse: bool, warmup: float, strain: float):
    sim = Simulation(x, radii, box, EngineConfig(reuse_factor=reuse))
    while sim.strain < warmup:
        sim.step(warmup)
    events0 = sim.events
    t0 = time.perf_counter()
    while sim.strain < warmup + strain:
        sim.step(warmup + strain)
    return sim, (time.perf_counter() - t0) / max(sim.events - events0, 1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dim", type=int, default=3)
    parser.add_argument("--n", type=int, default=256)
    parser.add_argument("--phi", type=float, default=0.62)
    parser.add_argument("--warmup", type=float, default=0.01)
    parser.add_argument("--strain", type=float, default=0.005)
    args = parser.parse_args()
    x, radii, box, _ = isotropic_packing(args.dim, args.n, args.phi, 1)
    fresh, t_fresh = run(x, radii, box, False, args.warmup, args.strain)
    reuse, t_reuse = run(x, radii, box, True, args.warmup, args.strain)
    diff = float(np.abs(fresh.x - reuse.x).max())
    print("D | N | phi | ms/event fresh | ms/event reuse | speed-up | events fresh/reuse | max |dx| at end [d]")
    print(f"{args.dim} | {args.n} | {args.phi} | {1e3 * t_fresh:.2f} | {1e3 * t_reuse:.2f} | {t_fresh / t_reuse:.2f} | "
          f"{fresh.events}/{reuse.events} | {diff:.2e}")


if __name__ == "__main__":
    main()
