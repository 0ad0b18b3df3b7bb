"""Fill-reducing orderings of the contact operator N for its sparse factorisations.

AMD (CHOLMOD's, the default of jamflow.linalg.factor) is good for 2D networks and small 3D
ones, but at 3D N = 1000 (about 2300 active contacts) METIS nested dissection of the
contact graph leaves ~30 % less fill (161k against 223k entries of L on the saved
flow state), and CHOLMOD then factorises it in 7.5 ms instead of 25 ms
(bf1677f, 2026-12-16). A nested dissection costs about 16 ms at that size, so an
ordering is reused across factorisations: contacts keep their rank, and a new
contact is placed just after the highest-ranked contact it shares a particle with
(eliminated after all its neighbours, it adds little fill). The fill of a reused
ordering grows by about 2 % after 20 events and 12 % after 40, so a fresh
dissection is made once the contacts placed by insertion exceed
``REORDER_FRACTION`` of the set.

The ordering is compiled (``ranked_order``, METIS_NodeND called through its address in
pymetis' extension, as jamflow.linalg.cholmod_kernels calls CHOLMOD), so that the compiled
refactorisation (jamflow.linalg.factor_kernels.refactorise) orders a set as
``ContactOrdering.order`` does, with the state ``ContactOrdering.compiled`` hands it.
"""
from __future__ import annotations

import ctypes
from functools import lru_cache

import numba as nb
import numpy as np
import pymetis._internal
import scipy.sparse as sp

from jamflow.core.contact_operator import ContactOperator, subset_column, subset_lower, subset_positions
from jamflow.core.keys import positions_in
from jamflow.linalg.cholmod_kernels import _call

ND_MIN_CONTACTS = 1500
"""Sets at least this large are ordered by nested dissection: below it (2D up to
N = 1000, 3D N = 256) AMD fills no more."""

ND_GAIN = 0.9
"""Nested dissection is used for a run only if, on its first set of at least
ND_MIN_CONTACTS, it leaves less than this fraction of AMD's fill (the two are
compared once, by FactorCache.factorise; with SuperLU's MMD, 2D N = 1000 gave
16.5k against 16.2k nonzeros of L, 3D N = 1000 160k against 211k)."""

REORDER_FRACTION = 0.02
"""Fresh dissection once this fraction of the set was placed by insertion (0.01,
0.02 and 0.05 were measured: 0.02 was fastest, by less than the noise)."""

METIS_NOPTIONS = 40
"""Length of METIS 5.1's options array; every entry -1 is METIS_SetDefaultOptions' default
(pymetis' too)."""

NEVER = np.iinfo(np.int64).max
"""ContactOrdering.compiled's smallest set for nested dissection when it is not to be used."""


@lru_cache(maxsize=None)
def metis_address() -> int:
    """Address of METIS_NodeND (int64 idx_t) in the METIS that pymetis' extension carries."""
    return ctypes.cast(ctypes.CDLL(pymetis._internal.__file__).METIS_NodeND, ctypes.c_void_p).value


@nb.njit(cache=True)
def _graph(m, indptr, indices):
    """(xadj, adjncy) int64 of the graph whose edges are the off-diagonal entries of the lower
    triangle (CSC pattern indptr (m + 1,), indices, rows sorted): each vertex's neighbours
    ascending, as in the CSR of the symmetric matrix."""
    xadj = np.zeros(m + 1, dtype=np.int64)
    for t in range(m):
        for q in range(indptr[t], indptr[t + 1]):
            if indices[q] != t:
                xadj[t + 1] += 1
                xadj[indices[q] + 1] += 1
    for t in range(m):
        xadj[t + 1] += xadj[t]
    adjncy = np.empty(xadj[m], dtype=np.int64)
    fill = xadj[:m].copy()
    for t in range(m):  # the neighbours below a vertex, ascending
        for q in range(indptr[t], indptr[t + 1]):
            r = indices[q]
            if r != t:
                adjncy[fill[r]] = t
                fill[r] += 1
    for t in range(m):  # then those above it, ascending
        for q in range(indptr[t], indptr[t + 1]):
            r = indices[q]
            if r != t:
                adjncy[fill[t]] = r
                fill[t] += 1
    return xadj, adjncy


@nb.njit(cache=True)
def dissection(metis, m, indptr, indices):
    """METIS nested-dissection order (m,) of the symmetric matrix whose lower triangle has the
    CSC pattern (indptr int32 (m + 1,), indices int32, rows sorted): position -> row, the
    permutation pymetis.nested_dissection returns. metis: metis_address(). Empty if METIS
    failed."""
    xadj, adjncy = _graph(m, indptr, indices)
    nvtxs = np.full(1, m, dtype=np.int64)
    options = np.full(METIS_NOPTIONS, -1, dtype=np.int64)
    perm = np.zeros(m, dtype=np.int64)
    iperm = np.zeros(m, dtype=np.int64)
    if m == 0:
        return perm
    if _call(metis, nvtxs.ctypes.data, xadj.ctypes.data, adjncy.ctypes.data, 0, options.ctypes.data,
             perm.ctypes.data, iperm.ctypes.data) != 1:  # METIS_OK
        return np.zeros(0, dtype=np.int64)
    return perm


@nb.njit(cache=True)
def ranked_order(nd, op, idx, keys, indptr, indices):
    """(ok, order (m,), nd after it): the elimination order of the contacts idx (m,) ascending
    of the operator op (jamflow.core.contact_operator), keys (m,), whose lower triangle of
    N_SS has the CSC pattern (indptr, indices) (subset_lower), given the ordering state nd
    (ContactOrdering.compiled): a fresh dissection when nd ranks no contact or the contacts
    placed by insertion would exceed its fraction of m, else the ranked contacts in rank
    order with each new one (in index order) ranked 0.5 after the highest-ranked contact it
    shares a particle with (after the highest rank when it has none). ok is False, and nd
    unchanged, when METIS failed."""
    nd_min, fraction, metis, ranked_keys, ranks, inserted, dissections = nd
    m = idx.size
    pos = positions_in(keys, ranked_keys)
    n_new = 0
    for t in range(m):
        n_new += pos[t] < 0
    if ranked_keys.size == 0 or inserted + n_new > fraction * m:
        order = dissection(metis, m, indptr, indices)
        if order.size != m:
            return False, order, nd
        fresh = np.empty(m)
        for t in range(m):
            fresh[order[t]] = t
        by_key = np.argsort(keys, kind="mergesort")
        return True, order, (nd_min, fraction, metis, keys[by_key], fresh[by_key], np.int64(0), dissections + 1)
    rank = np.zeros(m)
    known = pos >= 0
    top = -np.inf
    for t in range(m):
        if known[t]:
            rank[t] = ranks[pos[t]]
            top = max(top, rank[t])
    if n_new == m:
        top = 0.0
    loc = subset_positions(idx, op[3].shape[0] if op[0].size == 0 else op[0].size - 1)
    added = np.empty(n_new, dtype=np.int64)
    u = 0
    for t in range(m):
        if known[t]:
            continue
        rows, _ = subset_column(op, idx, loc, t)
        best = -np.inf
        for r in rows:
            if known[r]:
                best = max(best, rank[r])
        rank[t] = (best if best > -np.inf else top) + 0.5
        known[t] = True
        added[u] = t
        u += 1
    all_keys = np.concatenate((ranked_keys, keys[added]))
    all_ranks = np.concatenate((ranks, rank[added]))
    by_key = np.argsort(all_keys, kind="mergesort")
    return (True, np.argsort(rank, kind="mergesort"),
            (nd_min, fraction, metis, all_keys[by_key], all_ranks[by_key], inserted + n_new, dissections))


def _assembled(matrix: sp.spmatrix) -> tuple[tuple, np.ndarray, np.ndarray]:
    """(op, indptr, indices): the operator tuple of the sparse symmetric ``matrix`` and the CSC
    pattern of its lower triangle, stored zeros dropped (as the factor's input)."""
    op = ContactOperator.assembled(matrix).op
    ptr, rows, _ = subset_lower(op, np.arange(matrix.shape[0]), 0)
    return op, ptr, rows


def nested_dissection(matrix: sp.spmatrix) -> np.ndarray:
    """METIS nested-dissection order (n,) of the symmetric pattern of ``matrix``:
    ``matrix[order][:, order]`` is the matrix to factorise."""
    n = matrix.shape[0]
    order = dissection(metis_address(), n, *_assembled(matrix)[1:])
    if order.size != n:
        raise RuntimeError(f"METIS_NodeND failed on a graph of {n} vertices")
    return order


class ContactOrdering:
    """Ranks of contact keys in the elimination order, kept from one sparse
    factorisation to the next (see the module docstring)."""

    def __init__(self, min_contacts: int = ND_MIN_CONTACTS, reorder_fraction: float = REORDER_FRACTION):
        self.min_contacts, self.reorder_fraction = min_contacts, reorder_fraction
        self._keys = np.zeros(0, dtype=np.int64)  # sorted keys with a rank (contacts that left keep theirs)
        self._ranks = np.zeros(0)
        self._inserted = 0  # contacts placed by insertion since the last dissection
        self.n_dissections = 0
        self.pays: bool | None = None  # decided by the first comparison with AMD (ND_GAIN)

    def order_needs_matrix(self, n: int) -> bool:
        """Whether ``order`` of a set of n contacts may use nested dissection (and so the matrix)."""
        return n >= self.min_contacts and self.pays is not False

    def compiled(self) -> tuple:
        """The state ranked_order takes: (smallest set ordered by nested dissection, NEVER
        unless it was found to pay; reorder fraction; metis_address(); the ranked keys
        (ascending) and their ranks; contacts inserted since the last dissection; dissections)."""
        return (self.min_contacts if self.pays else NEVER, float(self.reorder_fraction), metis_address(),
                self._keys, self._ranks, self._inserted, self.n_dissections)

    def adopt(self, nd: tuple) -> None:
        """Take the state that compiled code left (ranked_order's nd)."""
        self._keys, self._ranks, self._inserted, self.n_dissections = nd[3], nd[4], int(nd[5]), int(nd[6])

    def order(self, matrix: sp.spmatrix, keys: np.ndarray) -> np.ndarray | None:
        """Elimination order (n,) for N on the contacts ``keys`` (n,), or None
        (AMD) for sets below ``min_contacts`` or when nested
        dissection was found not to pay."""
        n = keys.size
        if not self.order_needs_matrix(n):
            return None
        op, ptr, rows = _assembled(matrix)
        ok, order, nd = ranked_order(self.compiled(), op, np.arange(n), np.ascontiguousarray(keys, dtype=np.int64),
                                     ptr, rows)
        if not ok:
            raise RuntimeError(f"METIS_NodeND failed on a graph of {n} vertices")
        self.adopt(nd)
        return order
