"""How fast the engine's factor of N goes stale in a flow, and the least cost per event of the
force solves that follows for each refresh interval (``jamflow.bench.staleness``).

Usage: python benchmarks/staleness.py [state.npz] [--events 40] [--rtol 1e-11]
(default: the saved 3D N = 1000 flow state in tests/data, phi = 0.62)
Prints two tables; nothing is asserted.
"""
from __future__ import annotations

import argparse
from pathlib import Path

from jamflow.bench.measure import saved_state_simulation
from jamflow.bench.staleness import kernel_costs, refresh_bound, staleness_curve

DATA = Path(__file__).resolve().parent.parent / "tests" / "data"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("state", nargs="?", default=str(DATA / "flow_3d_n1000.npz"))
    parser.add_argument("--events", type=int, default=40, help="events followed from one factor")
    parser.add_argument("--rtol", type=float, default=1e-11, help="relative residual of the force solve")
    args = parser.parse_args()
    sim = saved_state_simulation(args.state)
    for _ in range(10):
        sim.step()
    costs = kernel_costs(sim)
    curve = staleness_curve(sim, args.events, args.rtol)
    print(f"{Path(args.state).name}: {costs['contacts']} contacts; CPU ms: factorisation {costs['factor_ms']:.2f}, "
          f"solve {costs['solve_ms']:.3f}, product {costs['product_ms']:.3f}")
    print(curve.to_markdown(index=False, floatfmt=".3g"))
    print()
    print(refresh_bound(curve, costs).to_markdown(index=False, floatfmt=".3g"))


if __name__ == "__main__":
    main()
