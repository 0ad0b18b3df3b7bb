"""Contact forces of hard frictionless particles: the linear complementarity problem

    f >= 0,   w = N f + g >= 0,   f_a w_a = 0   for every closed contact a,

with N = T^t T on the closed contacts and g the affine gap rate |gamma> (units
xi0 = gammadot = 1; w is then the gap opening rate dh/dt). Equivalently
f = argmin_{f >= 0} 1/2 |T f|^2 + g.f; the velocities V = T f are unique even when
N is singular (redundant contacts), the forces need not be.

Method: primal active set, warm-started. On the active set A (contacts held
closed with f > 0) solve N_AA f_A = -g_A with a sparse LU in symmetric mode,
used as L D L^t (the pivots of an SPD matrix are bounded below by its smallest
eigenvalue, so a tiny pivot flags an exactly singular N_AA). Then drop the most
negative force, or admit the most violated gap rate, until the KKT conditions hold.

A singular N_AA has a self-stress s (T_A s = 0):
* <s|g> = 0 (a redundant, finite cluster): V does not depend on it, one contact of
  its support leaves A (its gap is then held closed by the others);
* <s|g> < 0 and s >= 0: the self-stress resists shear with a diverging
  amplitude: the system is shear-jammed, s is returned as the jammed force f0;
* otherwise the most negative component of s would be driven to -infinity: that
  contact leaves A.
"""
from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np
from scipy.linalg.lapack import dpotrf, dpotrs
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from . import sparse_ldl
from .ldl import LDLFactor, LowRank, corrections, ldl_solve, new_contact_rows, pcg, supernodes
from .ordering import ND_GAIN, ContactOrdering
from .pair_sets import positions_in


class LCPError(RuntimeError):
    """The active-set iteration did not converge or the KKT check failed."""


@dataclass(frozen=True)
class LCPTolerances:
    """Relative tolerances of the contact-force solve.

    force: f_a >= -force * max(f) counts as non-negative.
    rate: w_a >= -rate * max|g| counts as non-negative.
    pivot: an LU pivot below pivot * max pivot flags a singular N_AA.
    null: |T s| / |s| below null confirms a self-stress s.
    redundant: |<s|g>| <= redundant * |g_A| makes a self-stress redundant (no work).
    max_iter: active-set changes allowed in one solve beyond 2 Nc (a warm start
    may have to shed or admit every contact once).
    cg_rtol: relative residual of a CG solve with a reused factor.
    cg_atol: absolute 2-norm residual (units of g) at which a CG solve also
    stops; 0 for none (a gap projection sets it: its residual is the gap left).
    backward: largest normwise backward error of the rates on the contacts
    carrying force (see backward_residual); a solution beyond it raises
    LCPError (inf: unchecked; a gap projection checks its gaps instead).
    """

    force: float = 1e-10
    rate: float = 1e-10
    pivot: float = 1e-12
    null: float = 1e-9
    redundant: float = 1e-8
    max_iter: int = 500
    cg_rtol: float = 1e-11
    cg_atol: float = 0.0
    backward: float = 1e-8


@dataclass
class LCPResult:
    """Solution on the closed set (Nc contacts).

    forces (Nc,), active (Nc,) bool, rates w (Nc,) = N f + g (the velocities
    V = T f follow with ``jamflow.network.apply_T``).
    jammed: a feasible self-stress resisting shear was found; then null_vector
    (Nc,) is it, unit norm and non-negative (forces are then undefined: zeros).
    kkt: min_f, min_w (relative), max_fw (relative), iterations, n_redundant,
    n_excluded (contacts left out by the anti-cycling rule, CYCLE_TOGGLES),
    backward (backward_residual of the forces; NaN where not checked).
    """

    forces: np.ndarray
    active: np.ndarray
    rates: np.ndarray
    jammed: bool
    null_vector: np.ndarray | None
    kkt: dict


DENSE_LIMIT = 200
"""Active sets up to this size are factorised densely (LAPACK Cholesky); larger
ones with a sparse LU (SuperLU, symmetric mode), solved as L D L^t in supernodes
(jamflow.ldl). At 2D N = 256 (377 active contacts) the sparse path cost 5.4 CPU
ms per event against 14.3 dense."""


COST_NS = {
    "call": 2.0e4,  # one factorisation or solve call: Python and SciPy overhead
    "sparse_factor_fill": 0.36,  # per (column count of L)^2, summed over columns
    "sparse_factor_nnz": 260.0,  # per nonzero of the matrix: ordering and symbolic analysis
    "sparse_solve_nnz": 0.55,  # per nonzero of L + U
    "sparse_solve_row": 39.0,  # per row
    "dense_factor": 0.014,  # per n^3
    "dense_solve": 0.6,  # per n^2
    "matvec_nnz": 1.4,  # per stored entry of the matrix
    "cg_iteration": 5.0e4,  # vector updates and the low-rank corrections of one PCG iteration
}
"""Modelled cost, in nanoseconds, of the linear-algebra steps: fitted to SuperLU
(MMD ordering, symmetric mode) and LAPACK timings of N on the active sets of 2D
and 3D flow states with N = 256 and 1000 on the 2-core development machine
(single-threaded BLAS). CG versus refactorising is decided from this model,
never from timings, so that a seed gives the same trajectory on every run. The
model was fitted before the solves ran as compiled supernodal L D L^t
(jamflow.ldl) and before nested-dissection sets were factorised by
jamflow.sparse_ldl: at 3D N = 1000 (165k entries of L) a solve now takes 0.18 ms
and a factorisation ~10 ms, where the model gives 0.29 and 15 ms. It is kept as
fitted, so the decisions (CG or refactor) are those of the SuperLU-based engine
(the two factors have the same structure; their pivots differ by rounding); the
shorter factorisations are a pure speed-up. What the model decides there is
``FactorCache.refresh_after``, half the ratio of factorisation to CG-iteration
cost: 20-23 from the model, 15-18 from the kernels timed alone (eighth session).
Over the saved 3D N = 1000 window (~240 events) no solve comes near either count
(at most 5 CG iterations; all 29 refactorisations are forced by ``max_changes``),
so a refit would not change those trajectories."""


SINGULAR_SHIFT = 1e-10
"""An exactly singular sparse matrix (a zero pivot stops SuperLU) is factorised
with this multiple of its largest diagonal entry added to the diagonal; inverse
iteration with that factor still converges to its null vector."""


def _superlu(csc: sp.csc_matrix, own_ordering: bool):
    """SuperLU in symmetric mode: MMD on A^t + A, or the given (pre-permuted) order."""
    return spla.splu(csc, permc_spec="MMD_AT_PLUS_A" if own_ordering else "NATURAL",
                     diag_pivot_thresh=0.0, options={"SymmetricMode": True})


def _ldl_arrays(lu, order: np.ndarray | None, pivots: np.ndarray) -> LDLFactor:
    """The LDL^t form of SuperLU's factor of a symmetric matrix (symmetric mode,
    diagonal pivots, perm_r = perm_c: Pc^t A Pc = L U with U = D L^t), in the
    indices of the matrix before ``order`` (n,) (None: no pre-permutation) was applied;
    pivots (n,): the diagonal of U (= D)."""
    L = lu.L
    perm = np.argsort(lu.perm_c)  # position k of the factor holds row perm[k]
    return LDLFactor(*supernodes(L.indptr, L.indices, L.data), 1.0 / pivots,
                     perm if order is None else order[perm])


class SPDFactor:
    """Factorisation of a symmetric positive (semi-)definite matrix (dense ndarray
    or sparse), with ``pivot_ratio`` = smallest / largest pivot (0 when the
    factorisation broke down): the pivots of an SPD matrix are bounded below by
    its smallest eigenvalue, so a tiny ratio flags an (exactly) singular matrix;
    ``solve`` is then meaningless, ``null_vector`` is not. ``fill``: entries of
    the sparse factor L (of the nonzero pattern of the matrix). ``ldl``: the
    sparse factor as an LDLFactor (None when dense, or when SuperLU exchanged rows
    at an exactly zero pivot: then its own LU solves). ``method``: "lapack",
    "sparse_ldl" or "superlu", which factorised it.
    ``factor_cost`` and ``solve_cost`` are the modelled costs in ns (COST_NS).
    order (n,): a fill-reducing elimination order of a sparse matrix (see
    jamflow.ordering); None lets SuperLU order it (MMD). A sparse matrix with an
    order is factorised by jamflow.sparse_ldl (2-3x faster than SuperLU there),
    by SuperLU when that meets a pivot that is not positive or when ``superlu``."""

    def __init__(self, matrix, order: np.ndarray | None = None, superlu: bool = False):
        self.matrix = matrix
        self.dense = isinstance(matrix, np.ndarray)
        self.order = None if self.dense else order
        self.ldl = None
        if self.dense:
            n = matrix.shape[0]
            self.factor_cost = COST_NS["dense_factor"] * n**3 + COST_NS["call"]
            self.solve_cost = COST_NS["dense_solve"] * n * n + COST_NS["call"]
            # LAPACK directly: the scipy.linalg wrappers cost more than the factorisation at small n
            self.method = "lapack"
            self._chol, info = dpotrf(matrix, lower=1, clean=0)
            if info == 0:
                piv = np.diag(self._chol) ** 2
                self.pivot_ratio = float(piv.min() / piv.max()) if piv.size else 1.0
            else:  # not positive definite: the factorisation broke down
                self._chol = None
                self.pivot_ratio = 0.0
        else:
            csc = sp.csc_matrix(matrix)
            own = self._factorise_own(csc) if self.order is not None and not superlu else None
            col_counts = self._own_factor(*own) if own is not None else self._superlu_factor(csc)
            n = matrix.shape[0]
            self.factor_cost = (COST_NS["sparse_factor_fill"] * float(col_counts @ col_counts)
                                + COST_NS["sparse_factor_nnz"] * matrix.nnz + COST_NS["call"])
            # modelled on SuperLU's solve with L and U = D L^t (the same number of entries)
            self.solve_cost = (COST_NS["sparse_solve_nnz"] * 2 * self.fill
                               + COST_NS["sparse_solve_row"] * n + COST_NS["call"])

    def _factorise_own(self, csc: sp.csc_matrix):
        """jamflow.sparse_ldl's factor of csc in self.order, or None (a pivot that is not
        positive). Stored zeros (N_ab = 0 for exactly orthogonal normals, as on a lattice)
        are dropped first, on a copy: the factor's structure, its fill and the modelled
        costs are then those of the nonzero pattern, as SuperLU counts them."""
        if csc.nnz and not csc.data.all():
            csc = csc.copy()
            csc.eliminate_zeros()
        return sparse_ldl.factorise(csc.indptr, csc.indices, csc.data, self.order)

    def _own_factor(self, ldl: LDLFactor, col_counts: np.ndarray) -> np.ndarray:
        """Keep a factor of jamflow.sparse_ldl (positive pivots); returns the column counts of L."""
        self.method = "sparse_ldl"
        self._lu = None
        self.ldl = ldl
        pivots = 1.0 / ldl.dinv
        self.pivot_ratio = float(pivots.min() / pivots.max()) if pivots.size else 1.0
        self.fill = int(col_counts.sum())
        return col_counts.astype(np.float64)

    def _superlu_factor(self, csc: sp.csc_matrix) -> np.ndarray:
        """Factorise with SuperLU (in self.order, or its own MMD order); returns the column counts of L."""
        self.method = "superlu"
        if self.order is not None:
            csc = csc[self.order][:, self.order]
        try:
            lu = _superlu(csc, self.order is None)
            self.pivot_ratio = None
        except RuntimeError:  # an exactly zero pivot: keep a factor of M + shift for null_vector
            shift = SINGULAR_SHIFT * float(np.abs(csc.diagonal()).max())
            lu = _superlu((csc + shift * sp.identity(csc.shape[0], format="csc")).tocsc(), self.order is None)
            self.pivot_ratio = 0.0
        # SuperLU leaves the diagonal only where it meets an exactly zero pivot (a singular
        # or numerically singular set): that factor is a general LU, solved by SuperLU itself
        self._lu = None if np.array_equal(lu.perm_r, lu.perm_c) else lu
        pivots = lu.U.diagonal()
        self.ldl = _ldl_arrays(lu, self.order, pivots) if self._lu is None else None
        piv = np.abs(pivots)
        if self.pivot_ratio is None:
            self.pivot_ratio = float(piv.min() / piv.max()) if piv.size else 1.0
        self.fill = int(lu.L.nnz)
        return np.diff(lu.L.indptr).astype(np.float64)

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        if self.dense:
            return dpotrs(self._chol, rhs, lower=1)[0]
        if self.ldl is not None:
            return ldl_solve(*self.ldl, np.ascontiguousarray(rhs, dtype=np.float64))
        if self.order is None:
            return self._lu.solve(rhs)
        out = np.empty_like(rhs)
        out[self.order] = self._lu.solve(rhs[self.order])
        return out

    def null_vector(self) -> tuple[np.ndarray, float]:
        """Lowest eigenvector s of the matrix and sqrt(s^t M s) = |T s| for |s| = 1
        (dense: eigh; sparse: three steps of inverse iteration with the factor)."""
        if self.dense:
            vals, vecs = np.linalg.eigh(self.matrix)
            s = vecs[:, 0]
        else:
            n = self.matrix.shape[0]
            s = 1.0 + 0.5 * np.cos(np.arange(n) * 1.2345)  # fixed start: runs are reproducible
            for _ in range(3):
                s = self.solve(s)
                s /= np.linalg.norm(s)
        return s, float(np.sqrt(max(s @ (self.matrix @ s), 0.0)))


class FactorCache:
    """A factorisation of N on a reference contact set, reused across steps.

    Contacts carry integer keys, stable from step to step. For the operator M
    of a nearby set A (contacts at slightly moved positions, some contacts of
    the reference set R removed, some new ones added) the preconditioner is the
    exact inverse of [[M0_KK, C], [C^t, M_WW]]: M0 the factored reference
    matrix, K = A & R kept, W = A - R new, C the coupling K-W (frozen when a new
    contact is first seen, which keeps the preconditioner symmetric). Removed contacts Q = R - A are eliminated with
    M0_KK^-1 = (M0^-1)_KK - G (G_Q)^-1 G^t, G = M0^-1 E_Q, and new ones by a
    Schur complement; both need one factor solve per changed contact, cached
    for the life of the factor. CG then only has to absorb the positional
    drift of the entries. A solve needing more iterations than a refactor
    costs marks the factor stale; the caller then refactors.
    """

    def __init__(self, max_changes: int = 12, min_refresh: int = 6):
        self.max_changes, self.min_refresh = max_changes, min_refresh
        self.stale = False
        self.keys = None
        self.factor = None
        self.iteration_cost = 0.0
        self.n_factor = 0
        self.ordering = ContactOrdering()
        self.n_pcg = 0
        self.pcg_iterations = 0  # = preconditioner applications (factor solves) and matrix products in CG
        self.n_column_solves = 0  # factor solves for the columns of removed and added contacts

    @property
    def refresh_after(self) -> int:
        """CG iterations of one solve beyond which the factor is marked stale:
        half the cost of a factorisation in units of one CG iteration (so that a
        solve or two at that count pays for the refactor), between
        ``min_refresh`` and 60."""
        ratio = self.factor.factor_cost / (2.0 * self.iteration_cost) if self.factor is not None else 0.0
        return int(max(self.min_refresh, min(ratio, 60)))

    def store(self, keys: np.ndarray, factor: SPDFactor) -> None:
        """Make ``factor`` (of N on contacts ``keys``, in that order) the reference."""
        order = np.argsort(keys)
        self.keys, self._order, self.factor = keys[order], order, factor
        nnz = factor.matrix.size if factor.dense else factor.matrix.nnz
        self.iteration_cost = factor.solve_cost + COST_NS["matvec_nnz"] * nnz + COST_NS["cg_iteration"]
        self.stale = False
        self._removed = {}  # key -> M0^-1 e_key, (|R|,)
        self._added = {}  # key -> (its coupling C to R, M0^-1 C), both (|R|,)
        self._last_low_rank = (None, None)  # (keys, LowRank) of the last corrections built
        self.n_factor += 1

    def factorise(self, matrix, keys: np.ndarray) -> SPDFactor:
        """Factor of ``matrix`` (N on the contacts ``keys``): sparse ones in the
        nested-dissection order of ``self.ordering`` when that pays. On the first
        set large enough for it both orders are factorised, and nested dissection
        is kept for the run only if it leaves less than ND_GAIN of MMD's fill (it
        does in 3D, not in 2D)."""
        order = None if isinstance(matrix, np.ndarray) else self.ordering.order(matrix, keys)
        if order is None:
            return SPDFactor(matrix)
        fac = SPDFactor(matrix, order)
        if self.ordering.pays is None:
            mmd = SPDFactor(matrix)
            self.ordering.pays = fac.fill < ND_GAIN * mmd.fill
            return fac if self.ordering.pays else mmd
        return fac

    def _removed_column(self, ref_pos: int, key: int) -> np.ndarray:
        col = self._removed.get(key)
        if col is None:
            e = np.zeros(self.keys.size)
            e[ref_pos] = 1.0
            col = self._removed[key] = self.factor.solve(e)
            self.n_column_solves += 1
        return col

    def _added_column(self, key: int, coupling: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(C, M0^-1 C) of a new contact: its coupling C (|R|,) to the reference
        set, frozen at first sight so that the preconditioner stays symmetric."""
        entry = self._added.get(key)
        if entry is None:
            entry = self._added[key] = (coupling.copy(), self.factor.solve(coupling))
            self.n_column_solves += 1
        return entry

    def _low_rank(self, matrix, keys: np.ndarray) -> LowRank | None:
        """The corrections of M0^-1 on the current set (sparse matrix, its
        contacts' keys), or None when they cannot be built (too many changes,
        or a correction that is not positive definite)."""
        nref = self.keys.size
        pos = positions_in(keys, self.keys)
        known = pos >= 0
        kept_ref = self._order[pos[known]]  # factor index of each kept contact
        present = np.zeros(nref, dtype=bool)
        present[kept_ref] = True
        removed_ref = np.flatnonzero(~present)
        new = np.flatnonzero(~known)
        if removed_ref.size + new.size > self.max_changes:
            return None
        sorted_keys_of_ref = np.empty(nref, dtype=np.int64)
        sorted_keys_of_ref[self._order] = self.keys
        Gt = np.empty((removed_ref.size, nref))
        for t, q in enumerate(removed_ref):
            Gt[t] = self._removed_column(q, int(sorted_keys_of_ref[q]))
        ref_of = np.full(keys.size, -1, dtype=np.int64)
        ref_of[known] = kept_ref
        coupling, block = new_contact_rows(matrix.indptr, matrix.indices, matrix.data, new, ref_of, nref)
        Ct, Zt = np.empty_like(coupling), np.empty_like(coupling)
        for t, a in enumerate(new):
            Ct[t], Zt[t] = self._added_column(int(keys[a]), coupling[t])
        GQ, S, ok = corrections(Gt, removed_ref, Ct, Zt, block)
        if not ok:
            return None
        return LowRank(np.flatnonzero(known), kept_ref, removed_ref, Gt, GQ, new, Ct, Zt, S)

    def solve(self, matrix, rhs: np.ndarray, keys: np.ndarray, rtol: float,
              x0: np.ndarray | None = None, atol: float = 0.0) -> np.ndarray | None:
        """PCG solution of matrix x = rhs to relative residual rtol (or absolute
        2-norm residual atol, whichever is larger), started from x0 (default
        0), or None when the cache does not fit (the caller then factorises).
        Only sparse sets are solved by CG: a dense one (at most DENSE_LIMIT
        contacts) is always cheaper to refactorise."""
        if self.factor is None or self.stale or self.factor.ldl is None or isinstance(matrix, np.ndarray):
            return None
        if self.factor.factor_cost < 4.0 * self.iteration_cost:
            return None  # refactorising is cheaper than the few CG iterations a solve needs
        target = max(rtol * np.linalg.norm(rhs), atol)
        if not rhs.any():
            return np.zeros_like(rhs)
        x, res = np.zeros_like(rhs), rhs.copy()
        if x0 is not None and x0.any():
            # the multiple of x0 closest to the solution in the energy norm (never worse than 0 or x0)
            m0 = matrix @ x0
            scale = float(x0 @ rhs) / float(x0 @ m0) if x0 @ m0 > 0 else 0.0
            x, res = scale * x0, rhs - scale * m0
        if np.linalg.norm(res) <= target:
            return x
        last_keys, low_rank = self._last_low_rank
        if last_keys is None or not np.array_equal(last_keys, keys):
            # the corrections depend on the matrix only through the new contacts' rows, which
            # move little between solves on the same set (a projection, then the next force solve)
            low_rank = self._low_rank(matrix, keys)
            self._last_low_rank = (keys.copy(), low_rank)
        if low_rank is None:
            return None
        iterations = pcg(matrix, x, res, target, 2 * self.refresh_after + 10, self.factor.ldl, low_rank)
        if iterations < 0:
            return None
        self.n_pcg += 1
        self.pcg_iterations += iterations
        self.stale = iterations > self.refresh_after
        return x


@nb.njit(cache=True)
def _principal_csc(indptr, indices, data, idx, n):
    """CSC arrays of the principal submatrix on the sorted indices idx (rows
    stay sorted: the renumbering is monotone), in one branch-free pass; int32
    indices, which scipy.sparse keeps without a copy (59 against 93 us for two
    passes and int64 at Nc = 2289)."""
    new = np.full(n, -1, dtype=np.int64)
    for k in range(idx.size):
        new[idx[k]] = k
    bound = 0
    for k in range(idx.size):
        bound += indptr[idx[k] + 1] - indptr[idx[k]]
    out_ptr = np.empty(idx.size + 1, dtype=np.int32)
    out_idx = np.empty(bound, dtype=np.int32)
    out_val = np.empty(bound)
    u = 0
    out_ptr[0] = 0
    for k in range(idx.size):
        for t in range(indptr[idx[k]], indptr[idx[k] + 1]):
            row = new[indices[t]]
            out_idx[u] = row  # overwritten by the next entry when row < 0 (not in idx)
            out_val[u] = data[t]
            u += row >= 0
        out_ptr[k + 1] = u
    return out_ptr, out_idx[:u], out_val[:u]


CYCLE_TOGGLES = 3
"""Anti-cycling. Once a contact has been released this many times in one solve
(re-admitted in between) the active set is cycling: with CG solutions the sign
decisions are only as good as cg_rtol, and in a degenerate (singular) set the
most-violated rule itself can cycle. The rest of the solve then uses exact
factorisations and least-index choices (Bland's rule). In a problem with
equalities (a gap projection) a contact released twice as often is left out of
the rest of the solve: admitting it creates a self-stress with the held contacts
that only its own release removes. Its w < 0 stays in the result (kkt min_w,
n_excluded); the force solve never excludes and raises LCPError instead."""


class _ActiveSetChoices:
    """Which contact enters or leaves the active set, with the anti-cycling rule."""

    def __init__(self, nc: int, may_exclude: bool):
        self.releases = np.zeros(nc, dtype=np.int64)
        self.may_exclude = may_exclude
        self.cycling = False
        self.n_excluded = 0

    def pick(self, candidates: np.ndarray, score: np.ndarray) -> int:
        """Among sorted contact indices, the one of lowest score (lowest index once cycling)."""
        return int(candidates[0] if self.cycling else candidates[np.argmin(score)])

    def release(self, a: int, active: np.ndarray, excluded: np.ndarray) -> None:
        active[a] = False
        self.releases[a] += 1
        self.cycling |= bool(self.releases[a] >= CYCLE_TOGGLES)
        if self.may_exclude and self.releases[a] >= 2 * CYCLE_TOGGLES:
            excluded[a] = True
            self.n_excluded += 1


def _covers_all(idx: np.ndarray, n: int) -> bool:
    """Whether idx (unique indices) is 0..n-1 in order."""
    return idx.size == n and (n == 0 or (idx[0] == 0 and idx[-1] == n - 1 and bool((np.diff(idx) == 1).all())))


def restrict(matrix, idx: np.ndarray):
    """Principal submatrix matrix[idx][:, idx] for unique idx (sorted idx keep the
    rows of a sparse result sorted); dense below DENSE_LIMIT. Sorted idx covering
    every row (most active sets: every closed contact) return the matrix itself,
    not a copy (a sparse one as CSC with sorted rows)."""
    if isinstance(matrix, np.ndarray):
        if _covers_all(idx, matrix.shape[0]):
            return matrix
        return matrix.take(idx, axis=0).take(idx, axis=1)
    csc = matrix if sp.isspmatrix_csc(matrix) else sp.csc_matrix(matrix)
    csc.sort_indices()
    if _covers_all(idx, csc.shape[0]) and idx.size > DENSE_LIMIT:
        return csc
    ptr, rows, vals = _principal_csc(csc.indptr, csc.indices, csc.data, np.asarray(idx, dtype=np.int64), csc.shape[0])
    sub = sp.csc_matrix((vals, rows, ptr), shape=(idx.size, idx.size))
    return sub.toarray() if idx.size <= DENSE_LIMIT else sub


def solve_contact_forces(N, g: np.ndarray, warm: np.ndarray | None = None,
                         tol: LCPTolerances = LCPTolerances(), fixed: np.ndarray | None = None,
                         apply_T=None, keys: np.ndarray | None = None, cache: FactorCache | None = None,
                         guess: np.ndarray | None = None) -> LCPResult:
    """Solve the LCP on the closed contacts.

    N: (Nc, Nc) operator T^t T of the closed contacts, dense or sparse. g: (Nc,)
    affine gap rates (or gaps, for a position projection). warm: (Nc,) bool
    initial active set. fixed: (Nc,) bool contacts held as equalities (w_a = 0,
    f_a of any sign); they stay active unless they are redundant. apply_T:
    optional callable f (Nc,) -> T f, used to confirm a self-stress by |T s|
    directly (sqrt(s.N s) loses half the digits). keys (Nc,) and cache: reuse
    a factorisation from earlier solves (see FactorCache); a fresh one, with
    the exact singularity analysis, is made whenever the cached one fails.
    guess: (Nc,) forces of the last step: the first feasible iterate (clipped
    to f >= 0 on the warm set) and the start of the first CG solve.

    The iterate f stays feasible (f >= 0 on the free contacts, zero off the
    active set) and the energy 1/2 |T f|^2 + g.f never increases: a contact
    leaves the active set only where the step towards the solution on the set
    (or along a self-stress) first drives its force to zero (ratio test).
    """
    nc = N.shape[0]
    fixed = np.zeros(nc, dtype=bool) if fixed is None else np.asarray(fixed, dtype=bool).copy()
    active = np.zeros(nc, dtype=bool) if warm is None else np.asarray(warm, dtype=bool).copy()
    active |= fixed
    excluded = np.zeros(nc, dtype=bool)
    gscale = float(np.abs(g).max()) if nc and np.abs(g).max() > 0 else 1.0
    f = np.zeros(nc)
    if guess is not None:
        guess = np.asarray(guess, dtype=np.float64)
        f[active] = np.where(fixed, guess, np.clip(guess, 0.0, None))[active]
    start = f.copy()  # CG start: the last solution on a nearby set
    n_redundant = 0
    choices = _ActiveSetChoices(nc, may_exclude=bool(fixed.any()))
    limit = tol.max_iter + 2 * nc
    for iteration in range(limit):
        idx = np.flatnonzero(active)
        free = ~fixed[idx]
        if choices.cycling:
            cache = None  # exact solves from now on
        if idx.size:
            sub = restrict(N, idx)
            z = (cache.solve(sub, -g[idx], keys[idx], tol.cg_rtol, start[idx], tol.cg_atol)
                 if cache is not None else None)
            if z is None:
                fac = cache.factorise(sub, keys[idx]) if cache is not None else SPDFactor(sub)
                if cache is not None and fac.pivot_ratio >= tol.pivot:
                    cache.store(keys[idx], fac)
            if z is None and fac.pivot_ratio < tol.pivot:
                s, resid = fac.null_vector()
                if apply_T is not None:
                    full = np.zeros(nc)
                    full[idx] = s
                    resid = float(np.linalg.norm(apply_T(full)))
                # a tiny pivot makes the solve meaningless (the sign of the lowest eigenvalue is
                # rounding), so s decides what leaves; only a jammed verdict needs |T s| < null
                confirmed = resid < tol.null or fac.pivot_ratio == 0.0  # a broken-down Cholesky is singular
                work = float(s @ g[idx])
                if work > 0:
                    s, work = -s, -work
                if abs(work) <= tol.redundant * np.linalg.norm(g[idx]):
                    # no work along s: T f and the energy do not change on it, one contact goes
                    if not (free & (s < 0)).any():
                        s = -s
                    _leave_along(f, idx, s, free & (s < 0), fixed, active, excluded, choices, redundant=True)
                    n_redundant += 1
                    continue
                loose = free & (s < -tol.force * np.abs(s).max())
                if loose.any():
                    # the energy falls without bound along s until a free force reaches zero
                    _leave_along(f, idx, s, loose, fixed, active, excluded, choices, redundant=False)
                    continue
                if confirmed:
                    f0 = np.zeros(nc)
                    f0[idx] = np.clip(s, 0.0, None)
                    norm = np.linalg.norm(f0)
                    f0 = f0 / norm if norm > 0 else f0  # zero only for an inconsistent set of equalities
                    return _result(N, g, np.zeros(nc), active, True, f0, iteration, n_redundant, fixed,
                                   choices.n_excluded)
            if z is None:
                z = fac.solve(-g[idx])
            start[idx] = z
            pulling = free & (z < -tol.force * np.abs(z).max())
            if pulling.any():
                _step_to_first_release(f, idx, z, pulling, active, excluded, choices)
                continue
            f[:] = 0.0
            f[idx] = z
        w = N @ f + g
        cand = np.flatnonzero(~active & ~excluded & (w < -tol.rate * gscale))
        if cand.size == 0:
            res = _result(N, g, f, active, False, None, iteration, n_redundant, fixed, choices.n_excluded, w)
            _check_backward(res, N, g, fixed, tol)
            return res
        active[choices.pick(cand, w[cand])] = True
    raise LCPError(f"contact-force active set did not converge in {limit} changes (Nc = {nc})")


def _check_backward(res: LCPResult, N, g: np.ndarray, fixed: np.ndarray, tol: LCPTolerances) -> None:
    """Store the backward error of the forces in res.kkt (unless tol.backward is
    infinite) and raise LCPError beyond tol.backward: fail loudly, never return
    wrong forces."""
    if not np.isfinite(tol.backward):
        return
    on = (res.forces > 0) | fixed
    res.kkt["backward"] = backward_residual(N, g, res.forces, res.rates, on)
    if not res.kkt["backward"] <= tol.backward:
        raise LCPError(f"contact forces leave a backward error {res.kkt['backward']:.2e} above the tolerance "
                       f"{tol.backward:.0e} ({g.size} closed contacts, {int(on.sum())} carrying force)")


def _step_to_first_release(f, idx, z, pulling, active, excluded, choices) -> None:
    """Ratio test towards the solution z (|idx|,) on the active set: move the
    feasible iterate f (Nc,) to f + t (z - f) with the largest t in [0, 1) that
    keeps the free forces non-negative, and release the contact that blocks it
    (the lowest-index blocking one once cycling). At t = 0 (pulling contacts
    whose force is already zero, as in a warm start) all of those go at once."""
    fa = f[idx]
    ratio = np.full(idx.size, np.inf)
    ratio[pulling] = fa[pulling] / (fa[pulling] - z[pulling])
    t = float(ratio.min())
    f[idx] = fa + t * (z - fa)
    blocking = np.flatnonzero(ratio <= t)  # ascending: the first is the lowest index
    if choices.cycling or t > 0:
        blocking = blocking[:1]
    for k in blocking:
        f[idx[k]] = 0.0
        choices.release(idx[k], active, excluded)


def _leave_along(f, idx, s, loose, fixed, active, excluded, choices, redundant: bool) -> None:
    """Move the iterate f (Nc,) along the self-stress s (|idx|,), which changes
    neither T f nor, when redundant, the energy, until the first loose (free,
    negative) component reaches zero force, and release that contact. A
    redundant contact leaves for good (its gap is held by the others); with no
    loose component, the contact of largest |s| (an equality) is dropped."""
    if loose.any():
        ratio = np.where(loose, f[idx] / np.where(loose, -s, 1.0), np.inf)
        blocking = np.flatnonzero(ratio <= ratio.min())
        k = int(blocking[0] if choices.cycling else blocking[np.argmin(s[blocking])])
    else:
        k = int(np.argmax(np.abs(s)))
    f[idx] -= (f[idx[k]] / s[k]) * s
    drop = idx[k]
    f[drop] = 0.0
    if redundant:
        active[drop] = fixed[drop] = False
        excluded[drop] = True
    else:
        choices.release(drop, active, excluded)


@nb.njit(cache=True)
def _abs_product_csc(indptr, indices, data, x):
    """|M| |x| (n,) for a symmetric matrix M in CSC arrays (a column's sum is its row's)."""
    n = indptr.size - 1
    out = np.zeros(n)
    for c in range(n):
        acc = 0.0
        for t in range(indptr[c], indptr[c + 1]):
            acc += abs(data[t]) * abs(x[indices[t]])
        out[c] = acc
    return out


def backward_residual(N, g: np.ndarray, f: np.ndarray, w: np.ndarray, on: np.ndarray) -> float:
    """Normwise backward error max_a |w_a| / (max_b (|N| |f|)_b + max_b |g_b|) of
    w = N f + g over the contacts ``on`` (bool (Nc,)): the relative change of N
    and g that would make the residual exact. Independent of the conditioning of
    N: a backward-stable solve in double precision leaves ~1e-16 however close
    to jamming, where max |f_a w_a| / (max f max |g|) grows as eps cond(N) (the
    representation floor of f); a CG solve to relative 2-norm residual rtol
    leaves at most rtol sqrt(Nc)."""
    if not on.any():
        return 0.0
    if isinstance(N, np.ndarray):
        scale = np.abs(N) @ np.abs(f)
    else:
        csc = N if N.format in ("csc", "csr") else sp.csc_matrix(N)  # symmetric: CSR arrays are CSC ones
        scale = _abs_product_csc(csc.indptr, csc.indices, csc.data, f)
    resid = float(np.abs(w[on]).max())
    denom = float(scale.max() + np.abs(g).max())
    return resid / denom if denom > 0 else (np.inf if resid > 0 else 0.0)


def _result(N, g, f, active, jammed, f0, iterations, n_redundant, fixed, n_excluded,
            w: np.ndarray | None = None) -> LCPResult:
    """The LCPResult of forces f (Nc,), with the tolerated small negative free
    forces zeroed; w: N f + g when already computed (reused if nothing was zeroed)."""
    min_f_raw = float(f[~fixed].min()) if (~fixed).any() else 0.0  # before the tolerated negatives are zeroed
    keep = (f > 0) | fixed
    changed = bool(f[~keep].any())
    f = np.where(keep, f, 0.0)
    if w is None or changed:
        w = N @ f + g
    gmax = float(np.abs(g).max()) if g.size else 0.0
    fmax = float(f.max()) if f.size else 0.0
    gscale = gmax if gmax > 0 else 1.0
    fscale = fmax if fmax > 0 else 1.0
    free = ~fixed
    f_free = f[free]
    kkt = {
        "min_f": min_f_raw / fscale,
        "min_w": float(w.min()) / gscale if w.size else 0.0,
        "max_fw": float(np.abs(f_free * w[free]).max()) / (fscale * gscale) if f_free.size else 0.0,
        "iterations": iterations,
        "n_redundant": n_redundant,
        "n_excluded": n_excluded,
        "backward": float("nan"),  # set where the solve is checked (LCPTolerances.backward finite)
    }
    return LCPResult(forces=f, active=active & ((f > 0) | fixed) if not jammed else active,
                     rates=w, jammed=jammed, null_vector=f0, kkt=kkt)
