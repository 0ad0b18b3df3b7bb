"""Selection of the neighbour pairs that enter a force solve or a gap projection,
with their geometry, in one compiled pass.

Lengths in d (the small diameter); rates in units of gammadot = 1.
"""
from __future__ import annotations

from typing import NamedTuple

import numba as nb
import numpy as np


class PairSelection(NamedTuple):
    """The selected neighbour pairs (S of P) and their geometry.

    mask (P,) bool and idx (S,): which pairs; pairs (S, 2); r (S, D)
    separations; dist (S,) |r|; normals (S, D) r / |r|; gamma (S,) affine gap
    opening rates rate r_x r_y / |r|; keys (S,); h (S,) gaps; held (S,) bool:
    the held flag of each. Over all P pairs: h_min, the smallest gap (+inf for
    none), and held_gap_max, the largest |gap| of a held pair (0 for none).
    """

    mask: np.ndarray
    idx: np.ndarray
    pairs: np.ndarray
    r: np.ndarray
    dist: np.ndarray
    normals: np.ndarray
    gamma: np.ndarray
    keys: np.ndarray
    h: np.ndarray
    held: np.ndarray
    h_min: float
    held_gap_max: float


@nb.njit(cache=True)
def gap_extremes(dist_all, sigma, held):
    """(h_min, held_gap_max) of _select without the selection: over all P pairs the smallest
    gap dist_all - sigma (+inf for none), and the largest |gap| of a held pair (0 for none)."""
    h_min = np.inf
    held_gap_max = 0.0
    for a in range(dist_all.size):
        h = dist_all[a] - sigma[a]
        h_min = min(h_min, h)
        if held[a]:
            held_gap_max = max(held_gap_max, abs(h))
    return h_min, held_gap_max


@nb.njit(cache=True)
def _select(r_all, dist_all, sigma, nbr, nbr_keys, held, held_tol, always_key, gap_tol, rate):
    n_pairs, dim = r_all.shape
    mask = np.zeros(n_pairs, dtype=np.bool_)
    h_min, held_gap_max = gap_extremes(dist_all, sigma, held)
    count = 0
    for a in range(n_pairs):
        h = dist_all[a] - sigma[a]
        if h < gap_tol or (held[a] and h < held_tol) or nbr_keys[a] == always_key:
            mask[a] = True
            count += 1
    idx = np.empty(count, dtype=np.int64)
    pairs = np.empty((count, 2), dtype=np.int64)
    r = np.empty((count, dim))
    dist = np.empty(count)
    normals = np.empty((count, dim))
    gamma = np.empty(count)
    keys = np.empty(count, dtype=np.int64)
    gaps = np.empty(count)
    held_sel = np.empty(count, dtype=np.bool_)
    s = 0
    for a in range(n_pairs):
        if not mask[a]:
            continue
        idx[s] = a
        pairs[s, 0], pairs[s, 1] = nbr[a, 0], nbr[a, 1]
        d = dist_all[a]
        for k in range(dim):
            r[s, k] = r_all[a, k]
            normals[s, k] = r_all[a, k] / d
        dist[s] = d
        gamma[s] = rate * r_all[a, 0] * r_all[a, 1] / d
        keys[s] = nbr_keys[a]
        gaps[s] = d - sigma[a]
        held_sel[s] = held[a]
        s += 1
    return mask, idx, pairs, r, dist, normals, gamma, keys, gaps, held_sel, h_min, held_gap_max


def select_pairs(r_all: np.ndarray, dist_all: np.ndarray, sigma: np.ndarray, nbr: np.ndarray,
                 nbr_keys: np.ndarray, held: np.ndarray, held_tol: float, gap_tol: float, rate: float,
                 always_key: int = -1) -> PairSelection:
    """The neighbour pairs a (of P) with gap h_a = dist_a - sigma_a below
    gap_tol, or held[a] with h_a below held_tol, or key always_key (-1: none).

    r_all (P, D) separations, dist_all (P,) their norms, sigma (P,) contact
    distances, nbr (P, 2) pairs, nbr_keys (P,), held (P,) bool; rate: the shear
    rate of gamma (+1 or -1)."""
    out = _select(r_all, dist_all, sigma, nbr, nbr_keys, held, float(held_tol), int(always_key), float(gap_tol),
                  float(rate))
    return PairSelection(*out[:10], float(out[10]), float(out[11]))
