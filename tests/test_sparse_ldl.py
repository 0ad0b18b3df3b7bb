"""The supernodal L D L^t factorisation (jamflow.sparse_ldl) against dense linear
algebra and SuperLU."""
import numpy as np
import pytest
import scipy.sparse as sp

from jamflow.lcp import SPDFactor
from jamflow.ldl import ldl_solve
from jamflow.network import contact_operator
from jamflow.ordering import nested_dissection
from jamflow.sparse_ldl import factorise


def _contact_matrix(n_particles, n_contacts, dim, seed):
    """N = T^t T of a random contact network (distinct pairs, random unit normals)."""
    rng = np.random.default_rng(seed)
    pairs = set()
    while len(pairs) < n_contacts:
        i, j = sorted(rng.choice(n_particles, 2, replace=False))
        pairs.add((int(i), int(j)))
    pairs = np.array(sorted(pairs))
    normals = rng.normal(size=(len(pairs), dim))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return contact_operator(pairs, normals, n_particles), pairs


def _dense_factor(ldl):
    """(L, D, perm) as dense arrays from the LDLFactor blocks."""
    n = ldl.dinv.size
    L = np.eye(n)
    for s in range(ldl.first.size - 1):
        c0, c1 = ldl.first[s], ldl.first[s + 1]
        width = c1 - c0
        block = ldl.vals[ldl.val_ptr[s]:ldl.val_ptr[s + 1]].reshape(-1, width)
        block_rows = np.concatenate([np.arange(c0, c1), ldl.rows[ldl.row_ptr[s]:ldl.row_ptr[s + 1]]])
        for j in range(width):
            below = block_rows > c0 + j
            L[block_rows[below], c0 + j] = block[below, j]
        assert np.all(np.triu(block[:width]) == 0.0)  # unit diagonal implicit, nothing above it
    return L, 1.0 / ldl.dinv, ldl.perm


@pytest.mark.parametrize("dim,n_particles,n_contacts,seed", [(2, 60, 80, 0), (3, 80, 150, 1), (3, 300, 600, 2)])
def test_factor_reproduces_the_permuted_matrix(dim, n_particles, n_contacts, seed):
    N, _ = _contact_matrix(n_particles, n_contacts, dim, seed)
    A = (N + 1e-3 * sp.identity(N.shape[0])).tocsc()  # hypostatic networks can be singular: shift
    order = np.random.default_rng(seed).permutation(A.shape[0])
    ldl, counts = factorise(A.indptr, A.indices, A.data, order)
    L, d, perm = _dense_factor(ldl)
    assert sorted(perm) == list(range(A.shape[0]))
    dense = A.toarray()
    assert np.allclose(L @ np.diag(d) @ L.T, dense[np.ix_(perm, perm)], rtol=0, atol=1e-12 * np.abs(dense).max())
    assert np.array_equal(counts, (np.abs(L) > 0).sum(axis=0))  # column counts of L, diagonal included
    b = np.random.default_rng(seed + 1).normal(size=A.shape[0])
    x = ldl_solve(*ldl, b)
    assert np.linalg.norm(A @ x - b) <= 1e-12 * np.linalg.norm(b) / 1e-3


def test_fill_and_pivots_match_superlu_in_the_same_order():
    N, _ = _contact_matrix(400, 900, 3, 3)
    A = (N + 1e-2 * sp.identity(N.shape[0])).tocsc()
    order = nested_dissection(A)
    own = SPDFactor(A, order)
    superlu = SPDFactor(A, order, superlu=True)
    assert own.ldl is not None and superlu.ldl is not None
    assert own.fill == superlu.fill
    assert own.pivot_ratio == pytest.approx(superlu.pivot_ratio, rel=1e-10)
    b = np.random.default_rng(4).normal(size=A.shape[0])
    assert np.allclose(own.solve(b), superlu.solve(b), rtol=1e-10, atol=1e-12 * np.abs(superlu.solve(b)).max())


def test_a_matrix_that_is_not_positive_definite_is_refused():
    N, _ = _contact_matrix(60, 80, 2, 5)
    indefinite = (N - 0.5 * sp.identity(N.shape[0])).tocsc()
    order = np.arange(N.shape[0])
    assert factorise(indefinite.indptr, indefinite.indices, indefinite.data, order) is None


def test_a_redundant_network_falls_back_to_superlu_and_is_flagged_singular():
    """More contacts than degrees of freedom (2D, 12 particles, 30 contacts):
    N has a null space, the own factorisation refuses it (or keeps a rounding-level
    pivot), and SPDFactor still flags it singular and finds a null vector."""
    N, pairs = _contact_matrix(12, 30, 2, 6)
    order = np.arange(N.shape[0])[::-1].copy()
    fac = SPDFactor(N, order)
    assert fac.pivot_ratio < 1e-12
    s, resid = fac.null_vector()
    assert resid < 1e-6 and abs(np.linalg.norm(s) - 1.0) < 1e-12


def _cubic_lattice_operator(m):
    """N of the nearest-neighbour contacts of an m^3 simple cubic lattice, normals
    exactly along the axes: contacts at right angles couple by an exact 0."""
    index = np.arange(m**3).reshape(m, m, m)
    pairs, normals = [], []
    for axis in range(3):
        lo = index.take(range(m - 1), axis=axis).ravel()
        hi = index.take(range(1, m), axis=axis).ravel()
        pairs.append(np.stack([lo, hi], 1))
        normals.append(np.tile(np.eye(3)[axis], (lo.size, 1)))
    pairs, normals = np.concatenate(pairs), np.concatenate(normals)
    order = np.lexsort((pairs[:, 1], pairs[:, 0]))
    return contact_operator(pairs[order], normals[order], m**3)


def test_stored_zeros_do_not_count_as_fill():
    N = _cubic_lattice_operator(6)
    assert (N.data == 0).sum() > N.nnz / 2  # most couplings are exact zeros
    stored = N.nnz
    order = nested_dissection(N)  # N is positive definite: an open lattice carries no self-stress
    own, superlu = SPDFactor(N, order), SPDFactor(N, order, superlu=True)
    assert (own.method, superlu.method) == ("sparse_ldl", "superlu")
    assert own.fill == superlu.fill
    assert own.factor_cost == pytest.approx(superlu.factor_cost, rel=1e-12)
    assert N.nnz == stored  # the caller's matrix keeps its stored zeros
    b = np.random.default_rng(7).normal(size=N.shape[0])
    assert np.allclose(own.solve(b), superlu.solve(b), rtol=1e-10, atol=1e-12 * np.abs(superlu.solve(b)).max())


def test_an_indefinite_matrix_is_factorised_by_superlu():
    N, _ = _contact_matrix(300, 600, 3, 8)
    indefinite = (N - 0.3 * sp.identity(N.shape[0])).tocsc()
    fac = SPDFactor(indefinite, nested_dissection(indefinite))
    assert fac.method == "superlu"
    assert SPDFactor((N + 1e-3 * sp.identity(N.shape[0])).tocsc(), nested_dissection(N)).method == "sparse_ldl"


def test_an_order_that_is_not_a_permutation_is_refused():
    N, _ = _contact_matrix(60, 80, 2, 9)
    order = np.arange(N.shape[0])
    order[3] = order[4]
    with pytest.raises(ValueError, match="permutation"):
        factorise(N.indptr, N.indices, N.data, order)
