"""Step-size convergence of the engine: error of observables against the finest
``max_displacement``, and the CPU cost of each setting.

(a) shear jamming, 2D N = 32, phi = 0.82, seeds 1-4: jamming strain and mu*;
(b) flow, 2D N = 32, phi = 0.78, seed 1: means of p, mu, z over the strain window
    [transient, transient + window] (short, so that trajectories at different
    steps stay correlated: the dynamics is chaotic and a long window would measure
    sampling noise, not discretisation error).
The measurement is ``jamflow.bench.measure.accuracy_runs`` (also run, with gap_tol
sweeps and more seeds, by `snakemake benchmarks`).

Usage: python benchmarks/convergence.py [--steps 1e-2 3e-3 1e-3 3e-4]
Prints tables; nothing is asserted.
"""
from __future__ import annotations

import argparse

from jamflow.bench.measure import accuracy_runs, accuracy_summary, warm_engine


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=float, nargs="+", default=[1e-2, 3e-3, 1e-3, 3e-4])
    parser.add_argument("--transient", type=float, default=0.1)
    parser.add_argument("--window", type=float, default=0.2)
    args = parser.parse_args()
    warm_engine()
    sweeps = {"max_displacement": args.steps}
    jam = {"dim": 2, "n": 32, "phi": 0.82, "seeds": [1, 2, 3, 4], "max_strain": 3.0}
    flow = {"dim": 2, "n": 32, "phi": 0.78, "seeds": [1], "transient": args.transient, "window": args.window,
            "samples": 20}
    quiet = lambda msg: None  # noqa: E731
    for title, case, kind in (("(a) shear jamming, 2D N=32 phi=0.82, seeds 1-4", jam, "jam"),
                              (f"(b) flow, 2D N=32 phi=0.78 seed 1, strain [{args.transient:g}, "
                               f"{args.transient + args.window:g}]", flow, "flow")):
        summary = accuracy_summary(accuracy_runs(case, sweeps, kind, log=quiet))
        cols = ["value"] + [c for c in summary.columns if c.startswith("max_err_")] + ["cpu_s", "events"]
        print(f"{title}; relative errors against max_displacement = {min(args.steps):g}")
        print(summary[cols].to_string(index=False), end="\n\n", flush=True)


if __name__ == "__main__":
    main()
