"""Supernodal LDL^t solves and the compiled PCG (jamflow.ldl) against dense linear algebra."""
import numpy as np
import pytest
import scipy.sparse as sp

from jamflow.lcp import SPDFactor
from jamflow.ldl import WIDE_SUPERNODE, LowRank, ldl_solve, pcg, supernodes


def _unit_lower(n, pattern_seed, density=0.15):
    """A random unit lower-triangular CSC matrix with the diagonal stored (as SuperLU does)."""
    rng = np.random.default_rng(pattern_seed)
    dense = np.tril(rng.normal(size=(n, n)) * (rng.random((n, n)) < density), k=-1) + np.eye(n)
    return sp.csc_matrix(dense), dense


def _blocks_to_dense(first, row_ptr, rows, val_ptr, vals, n):
    """Rebuild the unit lower triangle from the supernodal blocks."""
    out = np.eye(n)
    for s in range(first.size - 1):
        c0, c1 = first[s], first[s + 1]
        width = c1 - c0
        block = vals[val_ptr[s]:val_ptr[s + 1]].reshape(-1, width)
        block_rows = np.concatenate([np.arange(c0, c1), rows[row_ptr[s]:row_ptr[s + 1]]])
        for j in range(width):
            below = block_rows > c0 + j
            out[block_rows[below], c0 + j] = block[below, j]
    return out


def _grid_factor_L(m=8):
    """SuperLU's L of a 2D grid Laplacian (m^2 rows): fill with multi-column supernodes."""
    import scipy.sparse.linalg as spla
    lap = sp.diags([-1.0, 2.0, -1.0], [-1, 0, 1], shape=(m, m))
    A = (sp.kron(lap, sp.identity(m)) + sp.kron(sp.identity(m), lap)).tocsc()
    lu = spla.splu(A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    L = lu.L.tocsc()
    return L, L.toarray()


@pytest.mark.parametrize("seed", [0, 1, 2, "grid"])
def test_supernodes_hold_every_entry(seed):
    L, dense = _grid_factor_L() if seed == "grid" else _unit_lower(60, seed)
    rng = np.random.default_rng(0 if seed == "grid" else seed + 10)
    # shuffle the rows within each column: SuperLU's L is not sorted
    for j in range(L.shape[0]):
        lo, hi = L.indptr[j], L.indptr[j + 1]
        perm = rng.permutation(hi - lo)
        L.indices[lo:hi] = L.indices[lo:hi][perm]
        L.data[lo:hi] = L.data[lo:hi][perm]
    blocks = supernodes(L.indptr, L.indices, L.data)
    n = L.shape[0]
    assert np.array_equal(_blocks_to_dense(*blocks, n), dense)
    if seed == "grid":
        assert np.diff(blocks[0]).max() >= 4  # the separators of the grid are wide supernodes


def test_supernode_partition_of_known_patterns():
    n = 8
    full = sp.csc_matrix(np.tril(np.ones((n, n))))  # dense lower triangle: one supernode
    assert supernodes(full.indptr, full.indices, full.data)[0].tolist() == [0, n]
    diag = sp.identity(n, format="csc")  # no coupling: every column alone
    assert supernodes(diag.indptr, diag.indices, diag.data)[0].tolist() == list(range(n + 1))


def test_ldl_solve_matches_dense_factor():
    n = 40
    L, Ld = _unit_lower(n, 3)
    d = np.linspace(0.5, 3.0, n)
    perm = np.random.default_rng(4).permutation(n)
    A_perm = Ld @ np.diag(d) @ Ld.T  # P A P^t
    A = np.empty_like(A_perm)
    A[np.ix_(perm, perm)] = A_perm
    b = np.random.default_rng(5).normal(size=n)
    x = ldl_solve(*supernodes(L.indptr, L.indices, L.data), 1.0 / d, perm, b)
    assert np.linalg.norm(A @ x - b) <= 1e-12 * np.linalg.norm(A) * np.linalg.norm(x)


@pytest.mark.parametrize("m", [6, 12])
def test_ldl_solve_through_wide_and_narrow_supernodes(m):
    """The grid factor has supernodes on both sides of WIDE_SUPERNODE (block views
    and flat indices): the solve matches the dense one either way."""
    L, Ld = _grid_factor_L(m)
    n = L.shape[0]
    blocks = supernodes(L.indptr, L.indices, L.data)
    widths = np.diff(blocks[0])
    assert widths.max() >= WIDE_SUPERNODE and widths.min() < WIDE_SUPERNODE
    d = np.linspace(0.2, 4.0, n)[::-1]
    perm = np.random.default_rng(m).permutation(n)
    A = np.empty((n, n))
    A[np.ix_(perm, perm)] = Ld @ np.diag(d) @ Ld.T
    b = np.random.default_rng(m + 1).normal(size=n)
    x = ldl_solve(*blocks, 1.0 / d, perm, b)
    assert np.allclose(x, np.linalg.solve(A, b), rtol=1e-11, atol=1e-12 * np.abs(x).max())
    assert np.linalg.norm(A @ x - b) <= 1e-12 * np.linalg.norm(A) * np.linalg.norm(x)


def test_sparse_factor_of_a_contact_like_matrix():
    rng = np.random.default_rng(6)
    n = 300
    B = sp.random(n, n, density=0.02, random_state=7, format="csc")
    A = (B @ B.T + sp.identity(n)).tocsc()
    fac = SPDFactor(A)
    b = rng.normal(size=n)
    assert np.linalg.norm(A @ fac.solve(b) - b) <= 1e-12 * np.linalg.norm(b)


def test_pcg_without_corrections_is_exact_with_its_own_factor():
    n = 300
    B = sp.random(n, n, density=0.02, random_state=8, format="csc")
    A = (B @ B.T + sp.identity(n)).tocsc()
    A.sort_indices()
    fac = SPDFactor(A)
    empty2, empty1 = np.zeros((0, n)), np.zeros(0, dtype=np.int64)
    low_rank = LowRank(np.arange(n), np.arange(n), empty1, empty2, np.zeros((0, 0)), empty1,
                       empty2, empty2, np.zeros((0, 0)))
    b = np.random.default_rng(9).normal(size=n)
    x, res = np.zeros(n), b.copy()
    its = pcg(A, x, res, 1e-12 * np.linalg.norm(b), 10, fac.ldl, low_rank)
    assert its == 1  # the preconditioner is A^-1
    assert np.linalg.norm(A @ x - b) <= 1e-11 * np.linalg.norm(b)
    assert np.allclose(res, b - A @ x, atol=1e-12 * np.linalg.norm(b))
    # a matrix that is not positive definite breaks CG down: reported, not returned as a solution
    x, res = np.zeros(n), b.copy()
    assert pcg((-A).tocsc(), x, res, 1e-12 * np.linalg.norm(b), 10, fac.ldl, low_rank) == -1


def test_superlu_row_exchange_keeps_its_own_lu():
    """A redundant active set (2D N = 256 flow, phi = 0.825, seed 1: N_AA exactly singular) on which
    SuperLU met an exactly zero diagonal pivot and exchanged rows: the factor is not L D L^t. It must
    be flagged singular and still give the self-stress, and the cache must not run CG with it."""
    from pathlib import Path

    from jamflow.lcp import FactorCache

    A = sp.load_npz(Path(__file__).parent / "data" / "superlu_row_exchange_2d_n256.npz").tocsc()
    fac = SPDFactor(A)
    assert fac.ldl is None  # SuperLU's own LU is kept
    assert fac.pivot_ratio < 1e-12
    s, resid = fac.null_vector()
    assert np.linalg.norm(A @ s) <= 1e-9 and resid <= 1e-7
    cache = FactorCache()
    keys = np.arange(A.shape[0])
    cache.store(keys, fac)
    cache.iteration_cost = 1.0
    assert cache.solve(A, np.ones(A.shape[0]), keys, 1e-11) is None


def test_small_cholesky_flags_an_indefinite_matrix():
    from jamflow.ldl import _small_cholesky

    rng = np.random.default_rng(4)
    b = rng.normal(size=(5, 5))
    spd = b @ b.T + 0.1 * np.eye(5)
    low, ok = _small_cholesky(spd)
    assert ok and np.allclose(low @ low.T, spd, atol=1e-12)
    assert not _small_cholesky(spd - 2.0 * np.linalg.eigvalsh(spd)[0] * np.eye(5))[1]
