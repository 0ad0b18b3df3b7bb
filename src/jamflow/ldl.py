"""Compiled kernels of the sparse contact-force solves: LDL^t triangular solves
and the preconditioned conjugate gradient of ``jamflow.lcp.FactorCache``.

An SPD matrix A (n, n) factorised as P A P^t = L D L^t is held as
``LDLFactor`` arrays: the unit triangle L in dense supernodal blocks (columns
sharing their rows below the diagonal), 1/D (n,), and the permutation.
jamflow.sparse_ldl factorises into this layout directly; SuperLU's factor of a
symmetric matrix in symmetric mode with diagonal pivots (no row exchanges) is of
this form too, U = D L^t, and ``supernodes`` converts its L.
The blocked solve (0.18 ms for 165k entries of L, 3D N = 1000, ND order) is
faster than SuperLU's own, and being compiled it runs inside the CG loop.

The preconditioner of the PCG is the exact inverse of a reference matrix M0
(factored, |R| rows) with some of its contacts removed (Q) and new ones added
(W), see FactorCache: ``LowRank`` holds the dense corrections.
"""
from __future__ import annotations

from typing import NamedTuple

import numba as nb
import numpy as np


FAST = {"reassoc", "contract"}
"""Floating-point freedoms of the solve kernels: reordered sums (SIMD dot
products) and fused multiply-adds; no assumptions about NaN or infinity."""


class LDLFactor(NamedTuple):
    """P A P^t = L D L^t with L unit lower triangular in supernodes: the columns
    first[s]..first[s+1]-1 of supernode s share their rows below the diagonal
    block, rows[row_ptr[s]:row_ptr[s+1]] (in any order), and its entries are one
    dense row-major block vals[val_ptr[s]:val_ptr[s+1]] of shape
    (width + below, width): the diagonal block (strictly lower part used), then
    one row per shared row. dinv (n,) = 1/D; perm (n,): position k of the
    factor holds row perm[k] of A."""

    first: np.ndarray
    row_ptr: np.ndarray
    rows: np.ndarray
    val_ptr: np.ndarray
    vals: np.ndarray
    dinv: np.ndarray
    perm: np.ndarray


class LowRank(NamedTuple):
    """The corrections that turn M0^-1 into the preconditioner of the current set.

    known (k,): positions in the current set of the contacts kept from R;
    kept_ref (k,): their rows in M0. removed (q,): rows of M0 of the contacts
    gone; Gt (q, |R|) = (M0^-1 E_Q)^t, GQ (q, q) the lower Cholesky factor of
    its columns Q. new (w,): positions of the new contacts; Ct (w, |R|) their
    coupling to R, Zt (w, |R|) = (M0_KK^-1 C)^t, S (w, w) the lower Cholesky
    factor of the Schur complement M_WW - C^t Z. Empty corrections have q = 0
    or w = 0. (Stored transposed: every correction is a contiguous row.)
    """

    known: np.ndarray
    kept_ref: np.ndarray
    removed: np.ndarray
    Gt: np.ndarray
    GQ: np.ndarray
    new: np.ndarray
    Ct: np.ndarray
    Zt: np.ndarray
    S: np.ndarray


@nb.njit(cache=True)
def block_layout(starts, count):
    """LDLFactor fields first, row_ptr, val_ptr (ns+1,) of the supernodes that
    start at the columns starts (ns,), given the rows below the diagonal of each
    column, count (n,): a supernode shares the rows of its last column."""
    ns, n = starts.size, count.size
    first = np.empty(ns + 1, dtype=np.int64)
    first[:ns] = starts
    first[ns] = n
    row_ptr = np.zeros(ns + 1, dtype=np.int64)
    val_ptr = np.zeros(ns + 1, dtype=np.int64)
    for s in range(ns):
        width, below = first[s + 1] - first[s], count[first[s + 1] - 1]
        row_ptr[s + 1] = row_ptr[s] + below
        val_ptr[s + 1] = val_ptr[s] + (width + below) * width
    return first, row_ptr, val_ptr


@nb.njit(cache=True)
def supernodes(indptr, indices, data):
    """Supernodal blocks (LDLFactor fields first, row_ptr, rows, val_ptr, vals)
    of a unit lower-triangular CSC matrix (rows in any order within a column,
    the diagonal stored or not). Columns j and j+1 share a supernode when the
    rows of j below its diagonal are j+1 and the rows of j+1 below its own."""
    n = indptr.size - 1
    count = np.zeros(n, dtype=np.int64)  # rows below the diagonal
    for j in range(n):
        for t in range(indptr[j], indptr[j + 1]):
            count[j] += indices[t] > j
    stamp = np.full(n, -1, dtype=np.int64)
    starts = np.zeros(n + 1, dtype=np.int64)
    ns = 0
    for j in range(n):
        joins = False
        if j > 0 and count[j - 1] == count[j] + 1:
            for t in range(indptr[j], indptr[j + 1]):
                stamp[indices[t]] = j
            stamp[j] = j
            joins = True
            for t in range(indptr[j - 1], indptr[j]):
                i = indices[t]
                if i > j - 1 and stamp[i] != j:
                    joins = False
                    break
        if not joins:
            starts[ns] = j
            ns += 1
    first, row_ptr, val_ptr = block_layout(starts[:ns], count)
    rows = np.empty(row_ptr[-1], dtype=np.int64)
    vals = np.zeros(val_ptr[ns])
    slot = np.empty(n, dtype=np.int64)  # block row of each matrix row, within the current supernode
    for s in range(ns):
        c0, c1 = first[s], first[s + 1]
        width = c1 - c0
        last = c1 - 1
        u = row_ptr[s]
        for t in range(indptr[last], indptr[last + 1]):
            if indices[t] > last:
                rows[u] = indices[t]
                u += 1
        for i in range(width):
            slot[c0 + i] = i
        for r in range(row_ptr[s], u):
            slot[rows[r]] = width + r - row_ptr[s]
        for j in range(c0, c1):
            for t in range(indptr[j], indptr[j + 1]):
                i = indices[t]
                if i > j:
                    vals[val_ptr[s] + slot[i] * width + (j - c0)] = data[t]
    return first, row_ptr, rows, val_ptr, vals


WIDE_SUPERNODE = 4
"""Supernodes at least this wide are solved through 2D views of their block,
which LLVM vectorises (the flat-index loops it does not); narrower ones, where
making the views costs more than it saves, by flat indices. Per solve, against
flat indices throughout: 3D N = 1000 (91 % of the entries of L in supernodes of
width >= 4) 0.18 against 0.32 ms; 2D N = 1000 (mean width 1.5) 57 against 63 us;
thresholds 2-8 are within 5 % of each other. Bitwise the same result either way."""


@nb.njit(cache=True, fastmath=FAST, inline="always")
def _forward_wide(y, block, shared, c0, width, below):
    """L y' = y on one supernode through its block view (width + below, width)."""
    ys = y[c0:c0 + width]
    for i in range(1, width):
        acc = ys[i]
        for j in range(i):
            acc -= block[i, j] * ys[j]
        ys[i] = acc
    for r in range(below):
        acc = 0.0
        for j in range(width):
            acc += block[width + r, j] * ys[j]
        y[shared[r]] -= acc


@nb.njit(cache=True, fastmath=FAST, inline="always")
def _backward_wide(y, t, block, shared, c0, width, below):
    """L^t x = y on one supernode through its block view; t (width,) scratch."""
    for j in range(width):
        t[j] = y[c0 + j]
    for r in range(below):
        xr = y[shared[r]]
        for j in range(width):
            t[j] -= block[width + r, j] * xr
    for i in range(width - 1, -1, -1):
        xi = t[i]
        y[c0 + i] = xi
        for j in range(i):
            t[j] -= block[i, j] * xi


@nb.njit(cache=True, fastmath=FAST)
def _ldl_solve_into(first, row_ptr, rows, val_ptr, vals, dinv, perm, b, out):
    """out (n,) = A^-1 b (n,) for P A P^t = L D L^t (LDLFactor arrays); b is not modified."""
    n = b.size
    y = np.empty(n)
    for k in range(n):
        y[k] = b[perm[k]]
    ns = first.size - 1
    for s in range(ns):  # L y' = y
        c0, width, v0 = first[s], first[s + 1] - first[s], val_ptr[s]
        below = row_ptr[s + 1] - row_ptr[s]
        if width >= WIDE_SUPERNODE:
            _forward_wide(y, vals[v0:val_ptr[s + 1]].reshape(width + below, width),
                          rows[row_ptr[s]:row_ptr[s + 1]], c0, width, below)
            continue
        for i in range(1, width):
            acc = y[c0 + i]
            for j in range(i):
                acc -= vals[v0 + i * width + j] * y[c0 + j]
            y[c0 + i] = acc
        for r in range(below):
            acc = 0.0
            base = v0 + (width + r) * width
            for j in range(width):
                acc += vals[base + j] * y[c0 + j]
            y[rows[row_ptr[s] + r]] -= acc
    for j in range(n):
        y[j] *= dinv[j]
    tmp = np.empty(n)
    for s in range(ns - 1, -1, -1):  # L^t x = y
        c0, width, v0 = first[s], first[s + 1] - first[s], val_ptr[s]
        below = row_ptr[s + 1] - row_ptr[s]
        if width >= WIDE_SUPERNODE:
            _backward_wide(y, tmp[:width], vals[v0:val_ptr[s + 1]].reshape(width + below, width),
                           rows[row_ptr[s]:row_ptr[s + 1]], c0, width, below)
            continue
        for j in range(width):
            tmp[j] = y[c0 + j]
        for r in range(below):
            xr = y[rows[row_ptr[s] + r]]
            base = v0 + (width + r) * width
            for j in range(width):
                tmp[j] -= vals[base + j] * xr
        for i in range(width - 1, -1, -1):
            xi = tmp[i]
            y[c0 + i] = xi
            base = v0 + i * width
            for j in range(i):
                tmp[j] -= vals[base + j] * xi
    for k in range(n):
        out[perm[k]] = y[k]


@nb.njit(cache=True)
def ldl_solve(first, row_ptr, rows, val_ptr, vals, dinv, perm, b):
    """A^-1 b for the arrays of an LDLFactor; b (n,) float64."""
    out = np.empty(b.size)
    _ldl_solve_into(first, row_ptr, rows, val_ptr, vals, dinv, perm, b, out)
    return out


@nb.njit(cache=True, inline="always")
def _cholesky_solve(Lc, b):
    """(Lc Lc^t)^-1 b for a small dense lower Cholesky factor Lc (m, m)."""
    m = b.size
    y = b.copy()
    for i in range(m):
        s = y[i]
        for k in range(i):
            s -= Lc[i, k] * y[k]
        y[i] = s / Lc[i, i]
    for i in range(m - 1, -1, -1):
        s = y[i]
        for k in range(i + 1, m):
            s -= Lc[k, i] * y[k]
        y[i] = s / Lc[i, i]
    return y


@nb.njit(cache=True)
def _small_cholesky(a):
    """Lower Cholesky factor of a small SPD matrix a (m, m) and whether it exists."""
    m = a.shape[0]
    low = np.zeros((m, m))
    for j in range(m):
        d = a[j, j]
        for k in range(j):
            d -= low[j, k] * low[j, k]
        if not d > 0.0:
            return low, False
        low[j, j] = np.sqrt(d)
        for i in range(j + 1, m):
            v = a[i, j]
            for k in range(j):
                v -= low[i, k] * low[j, k]
            low[i, j] = v / low[j, j]
    return low, True


@nb.njit(cache=True)
def new_contact_rows(indptr, indices, data, new, ref_of, nref):
    """Rows of the new contacts in a symmetric CSC matrix (n, n): their coupling
    C (w, nref) to the reference contacts (ref_of (n,): the reference row of each
    position, -1 for a new one) and their own block M_WW (w, w); new (w,) positions."""
    w = new.size
    where = np.full(indptr.size - 1, -1, dtype=np.int64)
    for t in range(w):
        where[new[t]] = t
    coupling = np.zeros((w, nref))
    block = np.zeros((w, w))
    for t in range(w):
        a = new[t]
        for u in range(indptr[a], indptr[a + 1]):
            i = indices[u]
            if ref_of[i] >= 0:
                coupling[t, ref_of[i]] = data[u]
            else:
                block[t, where[i]] = data[u]
    return coupling, block


@nb.njit(cache=True)
def corrections(Gt, removed, Ct, Zt, block):
    """The dense factors of LowRank from the solved columns: Gt (q, |R|) and
    removed (q,) rows of M0; Ct, Zt (w, |R|) the frozen couplings of the new
    contacts and M0^-1 C, block (w, w) = M_WW. Zeroes the couplings to removed
    contacts and eliminates those from Zt (both in place). Returns (GQ, S, ok):
    ok is False when GQ or the Schur complement is not positive definite."""
    q, w = removed.size, Ct.shape[0]
    gq_block = np.empty((q, q))
    for s in range(q):
        for t in range(q):
            gq_block[s, t] = Gt[t, removed[s]]
    GQ, ok = _small_cholesky(gq_block)
    if not ok:
        return GQ, np.zeros((0, 0)), False
    for t in range(w):
        for s in range(q):
            Ct[t, removed[s]] = 0.0
        if q:
            zq = np.empty(q)
            for s in range(q):
                zq[s] = Zt[t, removed[s]]
            c = _cholesky_solve(GQ, zq)
            for s in range(q):
                Zt[t] -= c[s] * Gt[s]
    schur = np.empty((w, w))
    for t in range(w):
        for u in range(w):
            schur[t, u] = block[t, u] - Ct[t] @ Zt[u]
    for t in range(w):
        for u in range(t):
            schur[t, u] = schur[u, t] = 0.5 * (schur[t, u] + schur[u, t])
    S, ok = _small_cholesky(schur)
    return GQ, S, ok


@nb.njit(cache=True, fastmath=FAST)
def _precondition(first, row_ptr, rows, val_ptr, vals, dinv, perm, known, kept_ref, removed, Gt, GQ, new, Ct, Zt, S,
                  r, out):
    """out (n,) = P r (n,): the exact inverse of [[M0_KK, C], [C^t, M_WW]] (see LowRank)."""
    nref = dinv.size
    b = np.zeros(nref)
    for t in range(known.size):
        b[kept_ref[t]] = r[known[t]]
    y = np.empty(nref)
    _ldl_solve_into(first, row_ptr, rows, val_ptr, vals, dinv, perm, b, y)
    q = removed.size
    if q:  # M0_KK^-1 = (M0^-1)_KK - G GQ^-1 G^t
        yq = np.empty(q)
        for t in range(q):
            yq[t] = y[removed[t]]
        c = _cholesky_solve(GQ, yq)
        for t in range(q):
            ct = c[t]
            for i in range(nref):
                y[i] -= Gt[t, i] * ct
    w = new.size
    if w:  # Schur complement of the new contacts
        v = np.empty(w)
        for t in range(w):
            acc = 0.0
            for i in range(nref):
                acc += Ct[t, i] * y[i]
            v[t] = r[new[t]] - acc
        xw = _cholesky_solve(S, v)
        for t in range(w):
            xt = xw[t]
            for i in range(nref):
                y[i] -= Zt[t, i] * xt
            out[new[t]] = xt
    for t in range(known.size):
        out[known[t]] = y[kept_ref[t]]


@nb.njit(cache=True)
def csc_matvec(indptr, indices, data, p, out):
    """out (n,) = A p (p (m,)) for a CSC matrix A (n, m) given as its arrays: the product of the CG loop."""
    out[:] = 0.0
    for j in range(p.size):
        pj = p[j]
        if pj != 0.0:
            for t in range(indptr[j], indptr[j + 1]):
                out[indices[t]] += data[t] * pj


@nb.njit(cache=True)
def _pcg(a_ptr, a_idx, a_val, x, res, target, max_iter,
         first, row_ptr, rows, val_ptr, vals, dinv, perm, known, kept_ref, removed, Gt, GQ, new, Ct, Zt, S):
    """See pcg: the matrix as CSC arrays, then the LDLFactor and LowRank fields."""
    n = x.size
    z = np.empty(n)
    q = np.empty(n)
    factor = (first, row_ptr, rows, val_ptr, vals, dinv, perm)
    low_rank = (known, kept_ref, removed, Gt, GQ, new, Ct, Zt, S)
    _precondition(*factor, *low_rank, res, z)
    p = z.copy()
    rz = res @ z
    for it in range(1, max_iter + 1):
        csc_matvec(a_ptr, a_idx, a_val, p, q)
        pq = p @ q
        if pq <= 0.0 or rz <= 0.0:
            return -1
        alpha = rz / pq
        rr = 0.0
        for i in range(n):
            x[i] += alpha * p[i]
            res[i] -= alpha * q[i]
            rr += res[i] * res[i]
        if np.sqrt(rr) <= target:
            return it
        _precondition(*factor, *low_rank, res, z)
        rz_new = res @ z
        beta = rz_new / rz
        for i in range(n):
            p[i] = z[i] + beta * p[i]
        rz = rz_new
    return -1


def pcg(matrix, x: np.ndarray, res: np.ndarray, target: float, max_iter: int,
        factor: LDLFactor, low_rank: LowRank) -> int:
    """Preconditioned CG on the sparse SPD ``matrix`` (n, n) (CSC, symmetric),
    continuing from the iterate x (n,) with residual res = rhs - matrix x (both
    updated in place), until |res| <= target. Returns the iterations taken, or
    -1 on a breakdown (a non-positive curvature: the preconditioner or the
    matrix is not SPD) or after max_iter iterations."""
    return int(_pcg(matrix.indptr, matrix.indices, matrix.data, x, res, float(target), int(max_iter),
                    *factor, *low_rank))
