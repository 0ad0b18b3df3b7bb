"""Fill-reducing orderings of N: nested dissection, reuse across sets, exact solves."""
from functools import lru_cache
from pathlib import Path

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from jamflow.bench.measure import saved_state_simulation
from jamflow.core.network import contact_operator
from jamflow.engine.contact_forces import restrict
from jamflow.engine.packing import isotropic_packing
from jamflow.engine.simulation import Simulation
from jamflow.linalg.factor import FactorCache, SPDFactor, spare_slots
from jamflow.linalg.ordering import ContactOrdering, nested_dissection

DATA = Path(__file__).parent / "data"


@lru_cache(maxsize=None)
def contact_set(name="flow_3d_n1000"):
    """(N on the active contacts, their keys) of a saved flow state: 3D N = 1000 at
    phi = 0.62 (2287 active contacts) or 2D N = 1000 at phi = 0.80 (1418)."""
    sim = saved_state_simulation(str(DATA / f"{name}.npz"))
    pairs, r, res = sim.forces()
    idx = np.flatnonzero(res.active)
    N = contact_operator(pairs, r / np.linalg.norm(r, axis=1)[:, None], sim.n)
    return restrict(N, idx), sim.last.keys[idx]


def fill(matrix, order):
    lu = spla.splu(sp.csc_matrix(matrix)[order][:, order], permc_spec="NATURAL", diag_pivot_thresh=0.0,
                   options={"SymmetricMode": True})
    return lu.L.nnz


def test_nested_dissection_is_a_fill_reducing_permutation():
    M, _ = contact_set()
    order = nested_dissection(M)
    assert np.array_equal(np.sort(order), np.arange(M.shape[0]))
    # far less fill than the natural (contact-list) order, and less than SuperLU's MMD in 3D
    mmd = spla.splu(sp.csc_matrix(M), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                    options={"SymmetricMode": True}).L.nnz
    assert fill(M, order) < 0.5 * fill(M, np.arange(M.shape[0]))
    assert fill(M, order) < 0.9 * mmd


def test_compiled_dissection_is_pymetis_nested_dissection():
    """The compiled METIS call (graph, options, output) orders as pymetis' own wrapper does."""
    import pymetis

    for name in ("flow_3d_n1000", "flow_2d_n1000"):
        M, _ = contact_set(name)
        adj = sp.csr_matrix(M, copy=True)
        adj.setdiag(0)
        adj.eliminate_zeros()
        perm, _ = pymetis.nested_dissection(adjacency=pymetis.CSRAdjacency(adj.indptr, adj.indices))
        assert np.array_equal(nested_dissection(M), np.asarray(perm))


def test_ordered_factor_solves_exactly_and_flags_singularity():
    M, _ = contact_set()
    order = nested_dissection(M)
    b = np.random.default_rng(0).normal(size=M.shape[0])
    fac = SPDFactor(M, order)
    assert np.linalg.norm(M @ fac.solve(b) - b) <= 1e-10 * np.linalg.norm(b)
    assert np.allclose(fac.solve(b), SPDFactor(M).solve(b), rtol=0, atol=1e-8 * np.abs(fac.solve(b)).max())
    # a duplicated contact makes the matrix singular: the pivot ratio says so in any order
    dup = sp.bmat([[M, M[:, :1]], [M[:1, :], M[:1, :1]]]).tocsc()
    order2 = np.append(order, M.shape[0])
    assert SPDFactor(dup, order2).pivot_ratio < 1e-12


def test_reused_ordering_keeps_ranks_and_places_new_contacts_after_their_neighbours():
    M, keys = contact_set()
    ordering = ContactOrdering(min_contacts=0, reorder_fraction=0.05)
    first = ordering.order(M, keys)
    assert ordering.n_dissections == 1
    # drop three contacts and give three others new keys: the rest keep their relative order
    keep = np.ones(keys.size, dtype=bool)
    keep[[5, 50, 100]] = False
    new_keys = keys.copy()
    new_keys[[7, 70, 140]] = keys.max() + np.arange(1, 4)
    sub = np.flatnonzero(keep)
    second = ordering.order(M[sub][:, sub], new_keys[sub])
    assert ordering.n_dissections == 1
    rank_first = np.empty(keys.size)
    rank_first[first] = np.arange(keys.size)
    rank_second = np.empty(sub.size)
    rank_second[second] = np.arange(sub.size)
    old = ~np.isin(new_keys[sub], new_keys[[7, 70, 140]])
    assert np.all(np.diff(rank_first[sub][old][np.argsort(rank_second[old])]) > 0)
    sub_csc = sp.csc_matrix(M[sub][:, sub])
    for a in np.flatnonzero(~old):
        neighbours = sub_csc.indices[sub_csc.indptr[a]:sub_csc.indptr[a + 1]]
        neighbours = neighbours[old[neighbours]]
        assert rank_second[a] > rank_second[neighbours].max()
    # past reorder_fraction of inserted contacts a fresh dissection is made
    many = keys.copy()
    many[: int(0.1 * keys.size)] += keys.max() + 10
    ordering.order(M, many)
    assert ordering.n_dissections == 2


def test_small_sets_are_left_to_amd():
    M, keys = contact_set("flow_2d_n1000")
    assert ContactOrdering(min_contacts=M.shape[0] + 1).order(M, keys) is None


def test_nested_dissection_in_the_engine_does_not_change_the_trajectory():
    # 2D N = 256 (about 380 contacts): the same window with and without nested dissection
    x, radii, box, _ = isotropic_packing(2, 256, 0.80, 2)
    finals = []
    for min_contacts in (0, 10**9):
        sim = Simulation(x, radii, box)
        sim.cache.ordering = ContactOrdering(min_contacts=min_contacts)
        sim.cache.ordering.pays = True  # used even where it does not pay (2D)
        while sim.strain < 0.03:
            sim.step()
        finals.append((sim.x.copy(), sim.events, sim.cache.ordering.n_dissections))
    assert finals[0][2] >= 1 and finals[1][2] == 0
    assert finals[0][1] == finals[1][1]
    assert np.abs(finals[0][0] - finals[1][0]).max() < 1e-9


def test_nested_dissection_is_kept_only_where_it_pays():
    # compared once with AMD on the first large set: fewer nonzeros in 3D, not in 2D
    for name, expected in (("flow_3d_n1000", True), ("flow_2d_n1000", False)):
        M, keys = contact_set(name)
        cache = FactorCache()
        cache.ordering = ContactOrdering(min_contacts=0)
        fac = cache.factorise(M, keys)
        amd = SPDFactor(M, spare=spare_slots(M.shape[0]))  # as the cache makes it (postordered, spares)
        assert cache.ordering.pays is expected, (name, fac.fill, amd.fill)
        assert fac.fill <= amd.fill
        assert np.array_equal(fac.order, amd.order) != expected


def test_slot_lower_matches_scipy():
    """The compiled lower triangle with spare identity slots equals tril + eliminate_zeros +
    block_diag for any CSC the cache may be given (unsorted, int64 indices, stored zeros,
    duplicates)."""
    import scipy.sparse as sp

    from jamflow.linalg.factor import _slot_lower

    rng = np.random.default_rng(5)
    for trial in range(60):
        n = int(rng.integers(1, 40))
        a = sp.random(n, n, density=0.2, random_state=trial, format="csr")
        a = (a + a.T + sp.identity(n)).tocsc()
        a.data[rng.random(a.nnz) < 0.1] = 0.0  # stored zeros
        if trial % 2:  # unsorted rows, int64 indices
            perm = [rng.permutation(np.arange(a.indptr[c], a.indptr[c + 1])) for c in range(n)]
            order = np.concatenate(perm) if perm else np.zeros(0, int)
            a = sp.csc_matrix((a.data[order], a.indices[order].astype(np.int64), a.indptr), shape=a.shape)
            a.has_sorted_indices = False
        if trial % 3 == 0:  # a duplicate entry (summed by scipy)
            a = sp.csc_matrix((np.r_[a.data, 0.5], (np.r_[a.tocoo().row, n - 1], np.r_[a.tocoo().col, 0])),
                              shape=a.shape)
        spare = int(rng.integers(0, 3))
        want = sp.tril(a, format="csc")
        want.sum_duplicates()
        want.eliminate_zeros()
        want = sp.block_diag([want, sp.identity(spare)], format="csc") if spare else want
        want.sort_indices()
        indptr, indices, data = _slot_lower(a, spare)
        assert np.array_equal(indptr, want.indptr) and np.array_equal(indices, want.indices)
        assert np.array_equal(data, want.data)
