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


@nb.njit(cache=True)
def insert_key(keys, key):
    """keys (P,) with ``key`` added: at its place when keys are ascending (so that member
    finds them sorted and sorts nothing), else last; keys itself is not changed."""
    at = np.searchsorted(keys, key) if _ascending(keys) else keys.size
    out = np.empty(keys.size + 1, dtype=np.int64)
    out[:at] = keys[:at]
    out[at] = key
    out[at + 1:] = keys[at:]
    return out


@nb.njit(cache=True)
def _ascending(a) -> bool:
    for t in range(1, a.size):
        if a[t] < a[t - 1]:
            return False
    return True


@nb.njit(cache=True)
def member(keys, subset):
    """keys (P,) in subset (S,), as a bool mask (subset need not be sorted)."""
    ref = subset if _ascending(subset) else np.sort(subset)
    return positions_in(keys, ref) >= 0


@nb.njit(cache=True)
def lookup(keys, ref_keys, ref_values):
    """values (P,) of keys (P,) in the table ref_keys (R,) -> ref_values (R,); 0 where absent
    (ref_keys unique; they need not be sorted)."""
    out = np.zeros(keys.size)
    if ref_keys.size == 0:
        return out
    if _ascending(ref_keys):
        pos = positions_in(keys, ref_keys)
        for t in range(keys.size):
            if pos[t] >= 0:
                out[t] = ref_values[pos[t]]
        return out
    order = np.argsort(ref_keys, kind="mergesort")
    pos = positions_in(keys, ref_keys[order])
    for t in range(keys.size):
        if pos[t] >= 0:
            out[t] = ref_values[order[pos[t]]]
    return out
