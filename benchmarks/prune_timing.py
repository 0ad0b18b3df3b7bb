"""Time per jammed state of `prune_state` on the default m grid, 3D N = 1000.

Input: a relaxed soft packing (tests/synthetic.py.soft_packing, phi = 0.655),
cached in /tmp; it is hyperstatic by a few hundred contacts, so the first rows
are singular, like m = 0 of a shear-jammed state. Prints the breakdown of one
row (build N, SuperLU factor, Lanczos, solves), warm start on/off, and
LOBPCG for comparison. Run: .venv/bin/python benchmarks/prune_timing.py
"""
import sys
import time
from pathlib import Path

import numpy as np
import scipy.sparse.linalg as spla

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from jamflow.analysis.prune import (
    default_m_grid,
    factor_spd,
    jammed_network,
    lowest_mode,
    prune_state,
)
from jamflow.core.state_file import read_state, write_states
from synthetic import soft_packing  # noqa: E402  (a test fixture, not part of the package)

phi = float(sys.argv[1]) if len(sys.argv) > 1 else 0.655
cache = Path(f"/tmp/jamflow_bench_soft3d_{phi}.h5")
if not cache.exists():
    t = time.perf_counter()
    st = soft_packing(1000, 3, phi, seed=1)
    write_states(cache, {"phi": phi, "seed": 1}, state=st)
    print(f"soft packing relaxed in {time.perf_counter() - t:.1f} s")
_, st = read_state(cache)
jn = jammed_network(st)
nc = jn.f0.size
s0 = nc - (3 * (jn.n_prime - 1) + 1)
print(f"N'={jn.n_prime} Nc~={nc} (iso {3 * (jn.n_prime - 1) + 1}, excess {s0})")
# shift the grid so that m = 0 is the first isostatic-count configuration (closest analogue of a jammed state)
grid = default_m_grid(nc - s0, jn.n_prime) + s0
for warm in (True, False):
    t = time.perf_counter()
    df = prune_state(st, grid, warm_start=warm)
    el = time.perf_counter() - t
    ok = df[~df.singular]
    print(f"warm_start={warm}: {len(df)} rows in {el:.2f} s ({el / len(df) * 1e3:.0f} ms/row), "
          f"eig operator applications mean {df.eig_iterations.mean():.1f}; singular rows {int(df.singular.sum())}")
print(df[["m", "Nc", "delta_z", "singular", "p", "p_rel_diff", "p_residual", "omega_min2", "rayleigh_bound",
          "proj_gamma", "cond", "seconds"]].iloc[::4].to_string())

m = int(df[~df.singular].m.iloc[0])  # first non-singular row: the hardest for the eigensolver
T = jn.T[:, m:]


def timed(run, repeats=1):
    """(result, wall seconds per call) of run() called ``repeats`` times."""
    t = time.perf_counter()
    for _ in range(repeats):
        out = run()
    return out, (time.perf_counter() - t) / repeats


N, t_build = timed(lambda: (T.T @ T).tocsc())
lu, t_lu = timed(lambda: factor_spd(N))
mode, t_eig = timed(lambda: lowest_mode(N, T, lu=lu))
b = jn.gamma[m:]
_, t_solve = timed(lambda: lu.solve(b), 20)
print(f"one row at m={m}: build N {t_build * 1e3:.1f} ms, splu {t_lu * 1e3:.1f} ms (nnz L+U {lu.L.nnz + lu.U.nnz}, "
      f"nnz N {N.nnz}), eigsh {t_eig * 1e3:.1f} ms ({mode.iterations} solves), one solve {t_solve * 1e3:.2f} ms")
rng = np.random.default_rng(0)
X = rng.normal(size=(N.shape[0], 1))
t = time.perf_counter()
try:
    w, V, hist = spla.lobpcg(N, X, M=spla.LinearOperator(N.shape, matvec=lu.solve), largest=False, tol=1e-12,
                             maxiter=200, retResidualNormsHistory=True)
    print(f"LOBPCG (preconditioned by the same factor): {(time.perf_counter() - t) * 1e3:.1f} ms, "
          f"lam {w[0]:.6e} vs Lanczos {mode.lam:.6e}, {len(hist)} iterations")
except Exception as exc:  # report, do not hide
    print("LOBPCG failed:", exc)
t = time.perf_counter()
w, V = spla.lobpcg(N, X, largest=False, tol=1e-8, maxiter=2000)
print(f"LOBPCG unpreconditioned: {(time.perf_counter() - t) * 1e3:.1f} ms, lam {w[0]:.6e}")
