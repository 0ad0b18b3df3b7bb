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
"""
from __future__ import annotations

import numpy as np
import pymetis
import scipy.sparse as sp

from jamflow.core.keys import positions_in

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


def nested_dissection(matrix: sp.spmatrix) -> np.ndarray:
    """METIS nested-dissection order (n,) of the symmetric pattern of ``matrix``:
    ``matrix[order][:, order]`` is the matrix to factorise."""
    adj = sp.csr_matrix(matrix, copy=True)
    adj.setdiag(0)
    adj.eliminate_zeros()
    perm, _ = pymetis.nested_dissection(adjacency=pymetis.CSRAdjacency(adj.indptr, adj.indices))
    return np.asarray(perm, dtype=np.int64)


class ContactOrdering:
    """Ranks of contact keys in the elimination order, kept from one sparse
    factorisation to the next (see the module docstring)."""

    def __init__(self, min_contacts: int = ND_MIN_CONTACTS, reorder_fraction: float = REORDER_FRACTION):
        self.min_contacts, self.reorder_fraction = min_contacts, reorder_fraction
        self._keys = np.zeros(0, dtype=np.int64)  # sorted keys with a rank
        self._ranks = np.zeros(0)
        self._inserted = 0  # contacts placed by insertion since the last dissection
        self.n_dissections = 0
        self.pays: bool | None = None  # decided by the first comparison with AMD (ND_GAIN)

    def order_needs_matrix(self, n: int) -> bool:
        """Whether ``order`` of a set of n contacts may use nested dissection (and so the matrix)."""
        return n >= self.min_contacts and self.pays is not False

    def order(self, matrix: sp.spmatrix, keys: np.ndarray) -> np.ndarray | None:
        """Elimination order (n,) for N on the contacts ``keys`` (n,), or None
        (AMD) for sets below ``min_contacts`` or when nested
        dissection was found not to pay."""
        n = keys.size
        if not self.order_needs_matrix(n):
            return None
        if self._keys.size == 0:
            return self._dissect(matrix, keys)
        pos = positions_in(keys, self._keys)
        known = pos >= 0
        new = np.flatnonzero(~known)
        if self._inserted + new.size > self.reorder_fraction * n:
            return self._dissect(matrix, keys)
        rank = np.full(n, np.nan)
        rank[known] = self._ranks[pos[known]]
        csc = sp.csc_matrix(matrix)
        top = float(np.nanmax(rank)) if known.any() else 0.0  # a contact with no ranked neighbour goes last
        for a in new:  # in index order: reproducible
            neighbours = rank[csc.indices[csc.indptr[a]:csc.indptr[a + 1]]]
            neighbours = neighbours[np.isfinite(neighbours)]
            rank[a] = (neighbours.max() if neighbours.size else top) + 0.5
        self._inserted += new.size
        self._add(keys[new], rank[new])
        return np.argsort(rank, kind="stable")

    def _dissect(self, matrix, keys: np.ndarray) -> np.ndarray:
        order = nested_dissection(matrix)
        self._inserted = 0
        self.n_dissections += 1
        ranks = np.empty(keys.size)
        ranks[order] = np.arange(keys.size)
        self._keys, self._ranks = np.zeros(0, dtype=np.int64), np.zeros(0)
        self._add(keys, ranks)
        return order

    def _add(self, keys: np.ndarray, ranks: np.ndarray) -> None:
        """Give ``keys`` (absent so far) their ``ranks``. Contacts that leave the
        set keep theirs until the next dissection, so a contact that reopens and
        closes again returns to its place."""
        all_keys = np.concatenate([self._keys, keys])
        by_key = np.argsort(all_keys, kind="stable")
        self._keys, self._ranks = all_keys[by_key], np.concatenate([self._ranks, ranks])[by_key]
