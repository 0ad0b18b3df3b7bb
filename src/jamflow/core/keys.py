"""Sets of integer contact keys (key = i N + j for the pair i < j of N particles):
positions of keys in a sorted array, membership masks and value lookups, in the
engine's hot path and the factor's slot bookkeeping."""
from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True)
def positions_in(keys, ref):
    """Index in the ascending array ref (R,) of each of keys (P,), -1 where absent:
    a merge walk when keys are ascending too (neighbour keys are), else binary search."""
    out = np.full(keys.size, -1, dtype=np.int64)
    if ref.size == 0:
        return out
    ascending = True
    for t in range(1, keys.size):
        if keys[t] < keys[t - 1]:
            ascending = False
            break
    if ascending:
        u = 0
        for t in range(keys.size):
            while u < ref.size and ref[u] < keys[t]:
                u += 1
            if u < ref.size and ref[u] == keys[t]:
                out[t] = u
    else:
        pos = np.searchsorted(ref, keys)
        for t in range(keys.size):
            if pos[t] < ref.size and ref[pos[t]] == keys[t]:
                out[t] = pos[t]
    return out


def member(keys: np.ndarray, subset: np.ndarray) -> np.ndarray:
    """keys (P,) in subset (S,), as a bool mask (subset need not be sorted)."""
    return positions_in(keys, np.sort(subset)) >= 0


def lookup(keys: np.ndarray, ref_keys: np.ndarray, ref_values: np.ndarray) -> np.ndarray:
    """values (P,) of keys (P,) in the table ref_keys (R,) -> ref_values (R,); 0 where absent."""
    if ref_keys.size == 0:
        return np.zeros(keys.shape)
    order = np.argsort(ref_keys, kind="stable")
    pos = positions_in(keys, ref_keys[order])
    return np.where(pos >= 0, ref_values[order][pos], 0.0)
