"""Step-size convergence of the engine: error of observables against the finest
``max_displacement``, and the cost of each setting.

(a) shear jamming, 2D N = 32, phi = 0.82, seeds 1-4: jamming strain and mu*;
(b) flow, 2D N = 32, phi = 0.78, seed 1: mean p over the strain window
    [transient, transient + window] (short, so that trajectories at different
    steps stay correlated: the dynamics is chaotic and a long window would measure
    sampling noise, not discretisation error).

Usage: python benchmarks/convergence.py [--steps 1e-2 3e-3 1e-3 3e-4]
Prints tables; nothing is asserted.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from jamflow.engine import EngineConfig, Simulation
from jamflow.packing import isotropic_packing
from jamflow.protocols import sample_flow, shear_to_jam


def jam_row(md: float, seed: int) -> dict:
    x, radii, box, _ = isotropic_packing(2, 32, 0.82, seed)
    t0 = time.process_time()
    _, attrs, _ = shear_to_jam(Simulation(x, radii, box, EngineConfig(max_displacement=md)), 0.0, 3.0)
    return {"jam_strain": attrs["jam_strain"], "mu_star": attrs.get("mu_star", np.nan),
            "cpu": time.process_time() - t0, "steps": attrs["steps"]}


def flow_mean_p(md: float, transient: float, window: float) -> tuple[float, float]:
    x, radii, box, _ = isotropic_packing(2, 32, 0.78, 1)
    t0 = time.process_time()
    samples, _, _ = sample_flow(Simulation(x, radii, box, EngineConfig(max_displacement=md)),
                                strain=window, transient=transient, sample_every=window / 20)
    return float(np.mean([s.attrs["p"] for s in samples])), time.process_time() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=float, nargs="+", default=[1e-2, 3e-3, 1e-3, 3e-4])
    parser.add_argument("--transient", type=float, default=0.1)
    parser.add_argument("--window", type=float, default=0.2)
    args = parser.parse_args()
    steps = sorted(args.steps, reverse=True)
    finest = steps[-1]

    print("(a) shear jamming, 2D N=32 phi=0.82, seeds 1-4; errors against max_displacement =", finest)
    rows = {md: [jam_row(md, s) for s in range(1, 5)] for md in steps}
    print("max_displacement | max |d jam_strain| / jam_strain | max |d mu*| / mu* | CPU s (4 runs) | steps")
    for md in steps:
        dg = max(abs(r["jam_strain"] - f["jam_strain"]) / f["jam_strain"] for r, f in zip(rows[md], rows[finest]))
        dm = max(abs(r["mu_star"] - f["mu_star"]) / f["mu_star"] for r, f in zip(rows[md], rows[finest]))
        cpu = sum(r["cpu"] for r in rows[md])
        print(f"{md:g} | {dg:.2e} | {dm:.2e} | {cpu:.1f} | {sum(r['steps'] for r in rows[md])}", flush=True)

    print(f"\n(b) flow, 2D N=32 phi=0.78 seed 1, mean p over strain [{args.transient}, {args.transient + args.window}]")
    flows = {md: flow_mean_p(md, args.transient, args.window) for md in steps}
    ref = flows[finest][0]
    print("max_displacement | mean p | relative error | CPU s")
    for md in steps:
        p, cpu = flows[md]
        print(f"{md:g} | {p:.6g} | {abs(p - ref) / ref:.2e} | {cpu:.1f}", flush=True)


if __name__ == "__main__":
    main()
