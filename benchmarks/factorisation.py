"""Sparse factorisations of the contact operator N on saved flow states: METIS
nested dissection + jamflow.sparse_ldl (what the engine uses at 3D N >= 1000)
against SuperLU in the same order and SuperLU with its own MMD order (what it uses
in 2D and below 1500 contacts); CPU ms per factorisation and per L D L^t solve
(min of repeats), fills, and the agreement of the solutions. The measurement is
``jamflow.benchmarking.factorisation_comparison``.

Usage: python benchmarks/factorisation.py [state.npz ...] [--repeats 5]
(default: the saved 2D and 3D N = 1000 flow states in tests/data)
"""
from __future__ import annotations

import argparse
from pathlib import Path

from jamflow.benchmarking import factorisation_comparison, saved_state_operator

DATA = Path(__file__).resolve().parent.parent / "tests" / "data"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("states", nargs="*", default=[str(DATA / "flow_2d_n1000.npz"), str(DATA / "flow_3d_n1000.npz")])
    parser.add_argument("--repeats", type=int, default=5, help="CPU time = min over repeats")
    args = parser.parse_args()
    print("state | rows | nnz(N) | fill ND / MMD | ND order ms | factor ms: sparse_ldl ND / SuperLU ND / SuperLU MMD"
          " | solve ms: ND / MMD | max rel. difference")
    for path in args.states:
        r = factorisation_comparison(saved_state_operator(path), args.repeats)
        print(f"{Path(path).name} | {r['n']} | {r['nnz']} | {r['fill_own_nd']} / {r['fill_superlu_mmd']} | "
              f"{r['ms_nd_order']:.1f} | {r['ms_factor_own_nd']:.1f} / {r['ms_factor_superlu_nd']:.1f} / "
              f"{r['ms_factor_superlu_mmd']:.1f} | {r['ms_solve_own_nd']:.3f} / {r['ms_solve_superlu_mmd']:.3f} | "
              f"{r['max_rel_diff']:.1e}")


if __name__ == "__main__":
    main()
