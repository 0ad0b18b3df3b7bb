"""The linear-algebra floor of an event: how many factor solves, matrix products
and factorisations the engine spends per event on a saved flow state, what each
of those kernels costs alone, with the pair selections and collision searches of
each step, and their sum against the measured CPU time per event. The
difference is everything else (operators, submatrices, moves, Python). The measurement is
``jamflow.bench.measure.event_cost_floor``.

Usage: python benchmarks/event_floor.py [state.npz ...] [--window 0.006] [--repeats 20]
(default: the saved 3D N = 1000 flow state in tests/data, phi = 0.62)
Prints a table; nothing is asserted.
"""
from __future__ import annotations

import argparse
from pathlib import Path

from jamflow.bench.measure import event_cost_floor

DATA = Path(__file__).resolve().parent.parent / "tests" / "data"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("states", nargs="*", default=[str(DATA / "flow_3d_n1000.npz")])
    parser.add_argument("--window", type=float, default=0.006, help="strain of the timed flow window")
    parser.add_argument("--repeats", type=int, default=20, help="kernel CPU time = min over repeats")
    args = parser.parse_args()
    for path in args.states:
        r = event_cost_floor(path, args.window, args.repeats)
        print(f"{Path(path).name}: {r['events']} events, {r['rows']} rows, fill {r['fill']} ({r['method']}), "
              f"{r['projection_passes_per_event']:.2f} projection passes per event")
        print("work | per event | kernel CPU ms | CPU ms per event")
        print(f"CG iterations (factor solve + product) | {r['pcg_iterations_per_event']:.2f} "
              f"({r['n_pcg_per_event']:.2f} CG starts) | {r['ms_solve']:.3f} + {r['ms_matvec']:.3f} | "
              f"{r['ms_cg_per_event']:.2f}")
        print(f"row additions + deletions | {r['n_rowadd_per_event']:.2f} + {r['n_rowdel_per_event']:.2f} | "
              f"{r['ms_row_change']:.3f} | {r['ms_row_changes_per_event']:.2f}")
        print(f"factorisations (with spare slots, without ordering) | {r['n_factor_per_event']:.3f} | "
              f"{r['ms_factor']:.2f} | "
              f"{r['ms_factorisations_per_event']:.2f}")
        checks = r["steps_per_event"] + r["projection_passes_per_event"]
        print(f"separations and norms of all pairs | {checks:.2f} | {r['ms_separations']:.3f} | "
              f"{r['ms_separations_per_event']:.2f}")
        print(f"pair selections | {checks:.2f} | {r['ms_selection']:.3f} | {r['ms_selections_per_event']:.2f}")
        print(f"collision searches | {r['steps_per_event']:.2f} | {r['ms_collision_search']:.3f} | "
              f"{r['ms_collision_search_per_event']:.2f}")
        print(f"floor (sum) | | | {r['floor_ms']:.2f}")
        print(f"measured | | | {r['ms_per_event']:.2f}")


if __name__ == "__main__":
    main()
