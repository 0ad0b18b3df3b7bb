"""N = T^t T of a closed contact set as the compiled solvers take it: one tuple ``op`` for
two representations, and the three things they need of it (a product on a subset of the
contacts, one column of that subset, |N| |x|).

``op = (indptr, indices, data, pairs, normals, start, contact, sign, work)`` is either
* assembled: the symmetric CSC arrays of N (int32 indices, rows sorted in each column), the
  other entries empty; or
* through T: pairs (Nc, 2) int64, unit normals (Nc, D), the particles' contact lists
  (start (N+1,), contact (2 Nc,), sign (2 Nc,) of jamflow.core.network._incidence) and a
  work array (N D,); the CSC arrays empty. Products then cost O(Nc D) and nothing is
  assembled: N_aa = 2, N_ab = (+-n_a).(+-n_b) for contacts sharing one particle, computed
  with the floating-point operations of the assembly (network._operator_csc).
A subset S of the contacts is ``idx`` (m,) ascending and ``loc`` (Nc,): the position of each
contact in idx, -1 outside.
"""
from __future__ import annotations

import numba as nb
import numpy as np
import scipy.sparse as sp

from jamflow.core.network import _incidence, contact_operator, operator_entry


@nb.njit(cache=True)
def subset_positions(idx, nc):
    """loc (nc,) of the subset idx: the position of each contact in idx, -1 outside."""
    loc = np.full(nc, -1, dtype=np.int64)
    for t in range(idx.size):
        loc[idx[t]] = t
    return loc


@nb.njit(cache=True)
def subset_product(op, idx, loc, p, out):
    """out (m,) = N_SS p for p (m,)."""
    indptr, indices, data, pairs, normals, start, contact, sign, v = op
    out[:] = 0.0
    if indptr.size:
        for t in range(idx.size):
            pt = p[t]
            if pt != 0.0:
                for q in range(indptr[idx[t]], indptr[idx[t] + 1]):
                    r = loc[indices[q]]
                    if r >= 0:
                        out[r] += data[q] * pt
        return
    if normals.shape[1] == 3:  # a literal flag: one compiled product per dimension
        _product_through_T(pairs, normals, idx, p, out, v, True)
    else:
        _product_through_T(pairs, normals, idx, p, out, v, False)


@nb.njit(cache=True)
def _product_through_T(pairs, normals, idx, p, out, v, three):
    """out = N_SS p through T: v (N D,) = T p, then out = T^t v on the subset, with the
    components of the normals written out (D = 3 if ``three`` else 2) so that their loops
    unroll, in the floating-point operations of one loop over D."""
    three = nb.literally(three)
    dim = 3 if three else 2
    v[:] = 0.0
    for t in range(idx.size):
        pt = p[t]
        a = idx[t]
        i, j = dim * pairs[a, 0], dim * pairs[a, 1]
        n0, n1 = normals[a, 0] * pt, normals[a, 1] * pt
        v[i] -= n0
        v[i + 1] -= n1
        v[j] += n0
        v[j + 1] += n1
        if three:
            n2 = normals[a, 2] * pt
            v[i + 2] -= n2
            v[j + 2] += n2
    for t in range(idx.size):
        a = idx[t]
        i, j = dim * pairs[a, 0], dim * pairs[a, 1]
        acc = 0.0
        acc += normals[a, 0] * (v[j] - v[i])
        acc += normals[a, 1] * (v[j + 1] - v[i + 1])
        if three:
            acc += normals[a, 2] * (v[j + 2] - v[i + 2])
        out[t] = acc


@nb.njit(cache=True)
def subset_column(op, idx, loc, t):
    """(rows (k,), values (k,)) of column t of N_SS: rows are positions in idx, the
    diagonal included (in row order when assembled, first when through T)."""
    indptr, indices, data, pairs, normals, start, contact, sign, v = op
    if indptr.size:
        lo, hi = indptr[idx[t]], indptr[idx[t] + 1]
        rows = np.empty(hi - lo, dtype=np.int64)
        vals = np.empty(hi - lo)
        u = 0
        for q in range(lo, hi):
            r = loc[indices[q]]
            if r >= 0:
                rows[u] = r
                vals[u] = data[q]
                u += 1
        return rows[:u], vals[:u]
    c = idx[t]
    bound = 1
    for side in range(2):
        p = pairs[c, side]
        bound += start[p + 1] - start[p]
    rows = np.empty(bound, dtype=np.int64)
    vals = np.empty(bound)
    rows[0] = t
    vals[0] = 2.0
    u = 1
    for side in range(2):
        p = pairs[c, side]
        sign_c = -1.0 if side == 0 else 1.0
        for q in range(start[p], start[p + 1]):
            b = contact[q]
            if b != c and loc[b] >= 0:
                rows[u] = loc[b]
                vals[u] = operator_entry(normals, b, c, sign[q] * sign_c)
                u += 1
    return rows[:u], vals[:u]


@nb.njit(cache=True)
def abs_product(op, x):
    """|N| |x| (Nc,) over all contacts (N symmetric: a column's sum is its row's)."""
    indptr, indices, data, pairs, normals, start, contact, sign, v = op
    if indptr.size:
        n = indptr.size - 1
        out = np.zeros(n)
        for c in range(n):
            acc = 0.0
            for q in range(indptr[c], indptr[c + 1]):
                acc += abs(data[q]) * abs(x[indices[q]])
            out[c] = acc
        return out
    dim = normals.shape[1]
    out = 2.0 * np.abs(x)
    for p in range(start.size - 1):
        for q1 in range(start[p], start[p + 1]):
            a = contact[q1]
            for q2 in range(q1 + 1, start[p + 1]):
                b = contact[q2]
                dot = 0.0
                for k in range(dim):
                    dot += normals[a, k] * normals[b, k]
                out[a] += abs(dot) * abs(x[b])
                out[b] += abs(dot) * abs(x[a])
    return out


@nb.njit(cache=True)
def subset_lower(op, idx, spare):
    """(indptr int32 (m + spare + 1,), indices int32, data) of the lower triangle of N_SS
    (diagonal included, rows sorted in each column, stored zeros dropped) followed by
    ``spare`` identity rows and columns: the CHOLMOD input of a slot factor
    (jamflow.linalg.cholmod.SlotFactor). Entries carry the floating-point operations of
    the assembly (network._operator_csc), so the factor is the one of the assembled N."""
    indptr, indices, data, pairs, normals, start, contact, sign, v = op
    m = idx.size
    nc = pairs.shape[0] if indptr.size == 0 else indptr.size - 1
    loc = subset_positions(idx, nc)
    out_ptr = np.zeros(m + spare + 1, dtype=np.int32)
    if indptr.size:
        bound = 0
        for t in range(m):
            bound += indptr[idx[t] + 1] - indptr[idx[t]]
        out_idx = np.empty(bound + spare, dtype=np.int32)
        out_val = np.empty(bound + spare)
        u = 0
        for t in range(m):
            for q in range(indptr[idx[t]], indptr[idx[t] + 1]):
                r = loc[indices[q]]
                if r >= t and data[q] != 0.0:
                    out_idx[u] = r
                    out_val[u] = data[q]
                    u += 1
            out_ptr[t + 1] = u
    else:
        # row b (ascending) is scattered into the columns a <= b of the contacts at its two
        # particles, so each column receives its rows sorted (as in network._operator_csc)
        count = np.zeros(m + 1, dtype=np.int64)
        for t in range(m):
            b = idx[t]
            count[t + 1] = 1
            for side in range(2):
                p = pairs[b, side]
                for q in range(start[p], start[p + 1]):
                    r = loc[contact[q]]
                    count[t + 1] += 0 <= r and r > t
        for t in range(m):
            count[t + 1] += count[t]
        bound = count[m]
        rows = np.empty(bound, dtype=np.int32)
        vals = np.empty(bound)
        fill = count[:m].copy()
        for t in range(m):
            b = idx[t]
            for side in range(2):
                sign_b = -1.0 if side == 0 else 1.0
                p = pairs[b, side]
                for q in range(start[p], start[p + 1]):
                    a = contact[q]
                    r = loc[a]
                    if r < 0 or r > t or (r == t and side == 0):
                        continue
                    k = fill[r]
                    fill[r] = k + 1
                    rows[k] = t
                    vals[k] = operator_entry(normals, a, b, sign[q] * sign_b)
        out_idx = np.empty(bound + spare, dtype=np.int32)
        out_val = np.empty(bound + spare)
        u = 0
        for t in range(m):
            for k in range(count[t], fill[t]):
                if vals[k] != 0.0:
                    out_idx[u] = rows[k]
                    out_val[u] = vals[k]
                    u += 1
            out_ptr[t + 1] = u
    for s in range(spare):
        out_idx[u] = m + s
        out_val[u] = 1.0
        u += 1
        out_ptr[m + s + 1] = u
    return out_ptr, out_idx[:u], out_val[:u]


@nb.njit(cache=True)
def through_T_op(pairs, normals, n_particles):
    """The operator tuple through T of contacts pairs (Nc, 2) int64 with unit normals (Nc, D)."""
    start, contact, sign = _incidence(pairs, n_particles)
    return (np.zeros(0, dtype=np.int32), np.zeros(0, dtype=np.int32), np.zeros(0), pairs, normals, start, contact,
            sign, np.empty(n_particles * normals.shape[1]))


_NO_CSC = (np.zeros(0, dtype=np.int32), np.zeros(0, dtype=np.int32), np.zeros(0))
_NOT_THROUGH_T = (np.zeros((0, 2), dtype=np.int64), np.zeros((0, 1)), np.zeros(0, dtype=np.int64),
                  np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0))


class ContactOperator:
    """N = T^t T (Nc, Nc) of a closed set for the compiled solvers (see the module
    docstring): ``op`` the kernels' tuple, ``shape``, ``N @ x`` (x (Nc,)), ``matrix()`` the
    sparse CSC matrix (assembled the first time it is asked for, when built through T)."""

    def __init__(self, op: tuple, shape: tuple, matrix=None, n_particles: int = 0):
        self.op, self.shape, self._matrix, self._particles = op, shape, matrix, n_particles
        self._all = np.arange(shape[0])

    @classmethod
    def through_T(cls, pairs: np.ndarray, normals: np.ndarray, n_particles: int) -> "ContactOperator":
        """Of the contacts pairs (Nc, 2) with unit normals (Nc, D) among n_particles; nothing assembled."""
        pairs = np.ascontiguousarray(pairs, dtype=np.int64)
        op = through_T_op(pairs, np.ascontiguousarray(normals, dtype=np.float64), n_particles)
        return cls(op, (pairs.shape[0], pairs.shape[0]), n_particles=n_particles)

    @classmethod
    def assembled(cls, matrix) -> "ContactOperator":
        """Of a sparse symmetric matrix (converted to CSC with sorted rows)."""
        csc = matrix if sp.isspmatrix_csc(matrix) else sp.csc_matrix(matrix)
        csc.sort_indices()
        op = (csc.indptr.astype(np.int32, copy=False), csc.indices.astype(np.int32, copy=False),
              np.ascontiguousarray(csc.data, dtype=np.float64), *_NOT_THROUGH_T)
        return cls(op, csc.shape, csc)

    def matrix(self) -> sp.csc_matrix:
        if self._matrix is None:
            pairs, normals = self.op[3], self.op[4]
            self._matrix = contact_operator(pairs, normals, self._particles)
        return self._matrix

    def __matmul__(self, x: np.ndarray) -> np.ndarray:
        out = np.empty(self.shape[0])
        subset_product(self.op, self._all, self._all, np.ascontiguousarray(x, dtype=np.float64), out)
        return out

    def abs_product(self, x: np.ndarray) -> np.ndarray:
        """|N| |x| (Nc,)."""
        return abs_product(self.op, np.ascontiguousarray(x, dtype=np.float64))
