import itertools

import numpy as np
import pytest

from jamflow.core.errors import GeometryError
from jamflow.core.geometry import Box, gaps, neighbour_pairs, separations, wrap


def brute_min_image(dr, box, reach=3):
    """Shortest vector among explicit Lees–Edwards images dr + ny*(off, Ly) + nx*Lx (+ nz*Lz)."""
    lx, ly = box.lengths[:2]
    off = box.le_offset
    best = None
    ranges = [range(-reach, reach + 1)] * box.dim
    for idx in itertools.product(*ranges):
        cand = dr.copy()
        cand[0] += idx[0] * lx + idx[1] * off
        cand[1] += idx[1] * ly
        if box.dim == 3:
            cand[2] += idx[2] * box.lengths[2]
        if best is None or cand @ cand < best @ best:
            best = cand
    return best


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("strain", [0.0, 0.37, 0.5, 0.4999, 1.731, -2.26])
def test_min_image_matches_brute_force(dim, strain):
    rng = np.random.default_rng(1)
    box = Box(np.full(dim, 4.3), strain)
    x = rng.uniform(0, 4.3, size=(40, dim))
    pairs = np.array([(i, j) for i in range(40) for j in range(i + 1, 40)])
    r = separations(x, pairs, box)
    for a in range(0, len(pairs), 7):
        i, j = pairs[a]
        ref = brute_min_image(x[j] - x[i], box)
        assert np.linalg.norm(r[a]) == pytest.approx(np.linalg.norm(ref), abs=1e-12)


def test_le_offset_range_and_wrap_is_an_image():
    box = Box(np.array([5.0, 5.0]), 0.93)
    assert 0 <= box.le_offset < 5.0
    rng = np.random.default_rng(2)
    x = rng.uniform(-12, 12, size=(100, 2))
    w = wrap(x, box)
    assert np.all(w >= 0) and np.all(w < 5.0)
    # a wrapped point is an image of the original: min-image distance zero
    d = separations(np.vstack([x, w]), np.array([(k, k + 100) for k in range(100)]), box)
    assert np.abs(d).max() < 1e-12


def image_shifts(box, reach):
    """All explicit Lees–Edwards image shifts nx*Lx + ny*(off, Ly) (+ nz*Lz), shape (S, D)."""
    lx, ly = box.lengths[:2]
    shifts = []
    for idx in itertools.product(*[range(-reach, reach + 1)] * box.dim):
        v = np.zeros(box.dim)
        v[0] = idx[0] * lx + idx[1] * box.le_offset
        v[1] = idx[1] * ly
        if box.dim == 3:
            v[2] = idx[2] * box.lengths[2]
        shifts.append(v)
    return np.array(shifts)


def all_pairs_brute(x, radii, box, skin):
    i, j = np.triu_indices(len(x), 1)
    dr = x[j] - x[i]
    dist = np.min(np.linalg.norm(dr[:, None, :] + image_shifts(box, 2)[None], axis=2), axis=1)
    keep = dist - radii[i] - radii[j] < skin
    return np.stack([i[keep], j[keep]], axis=1).astype(np.int64).reshape(-1, 2)


@pytest.mark.parametrize("dim,length,n", [(2, 12.0, 120), (3, 7.0, 150), (2, 4.0, 12), (3, 3.9, 10)])
@pytest.mark.parametrize("strain", [0.0, 0.2, 0.49, 0.5, 0.51, 3.77])
def test_neighbour_search_matches_brute_force(dim, length, n, strain):
    rng = np.random.default_rng(int(strain * 100) + n)
    box = Box(np.full(dim, length), strain)
    x = rng.uniform(0, length, size=(n, dim))
    radii = np.where(np.arange(n) % 2 == 0, 0.5, 0.7)
    skin = 0.3
    got = neighbour_pairs(x, radii, box, skin)
    ref = all_pairs_brute(x, radii, box, skin)
    assert got.shape == ref.shape
    assert np.array_equal(got, ref)
    assert np.all(got[:, 0] < got[:, 1])


def test_box_too_small_is_refused():
    box = Box(np.array([2.5, 2.5]), 0.0)
    with pytest.raises(GeometryError, match="twice the neighbour cutoff"):
        neighbour_pairs(np.zeros((2, 2)) + 1.0, np.array([0.5, 0.7]), box, 0.1)


def test_gap_of_a_pair_across_the_sheared_boundary():
    box = Box(np.array([6.0, 6.0]), 0.25)  # offset 1.5
    x = np.array([[1.0, 0.2], [1.0 + 1.5 + 0.3, 5.9]])  # j sits just below the top, shifted by offset
    h = gaps(x, np.array([0.5, 0.5]), np.array([[0, 1]]), box)
    r = np.hypot(1.8 - 1.5, -0.3)
    assert h[0] == pytest.approx(r - 1.0, abs=1e-12)


@pytest.mark.parametrize("bad", [[1.0], [1.0, -2.0], [np.nan, 1.0], [1, 1, 1, 1]])
def test_bad_box(bad):
    with pytest.raises(GeometryError):
        Box(np.array(bad, dtype=float))
