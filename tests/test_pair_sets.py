"""Key membership and the compiled selection of neighbour pairs, against plain NumPy."""
import numpy as np

from jamflow.core.keys import insert_key, lookup, member
from jamflow.engine.pair_selection import select_pairs


def test_member_and_lookup_match_numpy():
    rng = np.random.default_rng(0)
    for trial in range(300):
        ref = rng.choice(1000, rng.integers(0, 50), replace=False)
        keys = rng.choice(1000, rng.integers(0, 80))
        if trial % 2:
            keys = np.sort(keys)  # the merge-walk branch
        if trial % 3 == 0:
            ref = np.sort(ref)  # ascending references, as the last step's keys: no sort needed
        if trial % 5 == 0:
            keys, ref = keys.astype(np.int32), ref.astype(np.int32)
        values = rng.random(ref.size)
        assert np.array_equal(member(keys, ref), np.isin(keys, ref))
        want = np.array([values[ref == k][0] if k in ref else 0.0 for k in keys])
        assert np.array_equal(lookup(keys, ref, values), want)


def test_insert_key_keeps_sorted_keys_sorted():
    keys = np.array([3, 8, 20], dtype=np.int64)
    assert insert_key(keys, 10).tolist() == [3, 8, 10, 20]
    assert insert_key(keys, 1).tolist() == [1, 3, 8, 20] and insert_key(keys, 99).tolist() == [3, 8, 20, 99]
    assert insert_key(np.zeros(0, dtype=np.int64), 5).tolist() == [5]
    assert insert_key(np.array([9, 2], dtype=np.int64), 5).tolist() == [9, 2, 5]  # unsorted: appended
    assert keys.tolist() == [3, 8, 20]


def test_merged_slot_index_equals_a_fresh_one():
    """FactorCache's key -> slot index, updated by merge_slots after deletions and additions
    (a freed slot may take a new contact), equals the one index_slots sorts afresh."""
    from jamflow.linalg import factor_kernels as fk

    rng = np.random.default_rng(3)
    size = 300
    slot_keys = np.full(size, -1, dtype=np.int64)
    slot_keys[rng.choice(size, 240, replace=False)] = rng.choice(10**6, 240, replace=False)
    state = np.zeros(fk.STATE_SIZE, dtype=np.int64)
    sorted_keys, sorted_slots = np.zeros(size, dtype=np.int64), np.zeros(size, dtype=np.int64)
    fk.index_slots(slot_keys, sorted_keys, sorted_slots, state)
    for _ in range(20):
        occupied = np.flatnonzero(slot_keys >= 0)
        slot_keys[rng.choice(occupied, 3, replace=False)] = -1
        free = rng.choice(np.flatnonzero(slot_keys < 0), 4, replace=False)
        added = rng.choice(np.setdiff1d(np.arange(10**6), slot_keys), 4, replace=False)
        slot_keys[free] = added
        fk.merge_slots(slot_keys, sorted_keys, sorted_slots, state, added, free.astype(np.int64))
        ref_keys, ref_slots, ref_state = np.zeros(size, np.int64), np.zeros(size, np.int64), state.copy()
        fk.index_slots(slot_keys, ref_keys, ref_slots, ref_state)
        m = int(ref_state[fk.OCCUPIED])
        assert state[fk.OCCUPIED] == m == (slot_keys >= 0).sum()
        assert np.array_equal(sorted_keys[:m], ref_keys[:m]) and np.array_equal(sorted_slots[:m], ref_slots[:m])


def test_selection_matches_its_definition():
    rng = np.random.default_rng(1)
    n_pairs, dim = 400, 3
    r_all = rng.normal(size=(n_pairs, dim))
    dist = np.linalg.norm(r_all, axis=1)
    sigma = dist - rng.choice([-1e-8, 0.0, 5e-10, 2e-9, 5e-7, 1e-3], n_pairs)  # gaps around the tolerances
    nbr = np.sort(rng.choice(500, (n_pairs, 2), replace=True), axis=1)
    keys = np.arange(n_pairs) * 7 + 3
    held = rng.random(n_pairs) < 0.3
    for held_tol, always in ((1e-6, -1), (np.inf, int(keys[17]))):
        sel = select_pairs(r_all, dist, sigma, nbr, keys, held, held_tol, 1e-9, -1.0, always_key=always)
        h = dist - sigma
        mask = (h < 1e-9) | (held & (h < held_tol)) | (keys == always)
        assert np.array_equal(sel.mask, mask) and np.array_equal(sel.idx, np.flatnonzero(mask))
        assert np.array_equal(sel.pairs, nbr[mask]) and np.array_equal(sel.keys, keys[mask])
        assert np.array_equal(sel.r, r_all[mask]) and np.array_equal(sel.dist, dist[mask])
        assert np.array_equal(sel.normals, r_all[mask] / dist[mask, None])
        assert np.array_equal(sel.gamma, -1.0 * r_all[mask, 0] * r_all[mask, 1] / dist[mask])
        assert np.array_equal(sel.h, h[mask]) and np.array_equal(sel.held, held[mask])
        assert sel.h_min == h.min() and sel.held_gap_max == np.abs(h[held]).max()


def test_gap_extremes_are_the_selections_without_selecting():
    from jamflow.engine.pair_selection import gap_extremes

    rng = np.random.default_rng(5)
    for _ in range(50):
        p = int(rng.integers(0, 40))
        dist, sigma = rng.uniform(0.9, 1.1, p), rng.uniform(0.95, 1.05, p)
        held = rng.random(p) < 0.3
        want_min = np.min(dist - sigma) if p else np.inf
        want_held = np.max(np.abs(dist - sigma)[held]) if held.any() else 0.0
        assert gap_extremes(dist, sigma, held) == (want_min, want_held)
        r = rng.normal(size=(p, 3))
        sel = select_pairs(r, dist, sigma, np.zeros((p, 2), dtype=np.int64), np.arange(p), held, 1e-6, 1e-9, 1.0)
        assert (sel.h_min, sel.held_gap_max) == (want_min, want_held)
