"""The contact operator through T (core/contact_operator.py) against the assembled N = T^t T:
products on subsets, columns for row additions, |N| |x|, the CHOLMOD input of a subset's
factor, and the same in the assembled form."""
import numpy as np
import pytest

from jamflow.core.contact_operator import (
    ContactOperator,
    abs_product,
    subset_column,
    subset_lower,
    subset_positions,
    subset_product,
)
from jamflow.core.network import build_T, contact_operator
from jamflow.linalg.factor import _slot_lower
from test_lcp import random_operator


@pytest.mark.parametrize("dim", [2, 3])
def test_through_T_equals_the_assembled_operator_on_subsets(dim):
    n = 80
    pairs, normals = random_operator(n_contacts=200, n=n, dim=dim, seed=dim)
    N = contact_operator(pairs, normals, n).toarray()
    T = build_T(pairs, normals, n).toarray()
    assert np.allclose(N, T.T @ T, atol=1e-14)  # the reference itself
    rng = np.random.default_rng(4)
    idx = np.sort(rng.choice(200, 130, replace=False))
    loc = subset_positions(idx, 200)
    assert (loc[idx] == np.arange(idx.size)).all() and (loc >= 0).sum() == idx.size
    sub = N[np.ix_(idx, idx)]
    p = rng.normal(size=idx.size)
    assembled = ContactOperator.assembled(contact_operator(pairs, normals, n))
    for op in (ContactOperator.through_T(pairs, normals, n), assembled):
        out = np.empty(idx.size)
        subset_product(op.op, idx, loc, p, out)
        assert np.allclose(out, sub @ p, rtol=0, atol=1e-13 * np.abs(sub).sum(axis=1).max() * np.abs(p).max())
        for t in (0, 57, idx.size - 1):
            rows, vals = subset_column(op.op, idx, loc, t)
            column = np.zeros(idx.size)
            column[rows] = vals  # each row once: no two contacts share both particles
            assert np.unique(rows).size == rows.size
            assert np.array_equal(column, sub[:, t])  # the entries the assembly stores, bit for bit
        x = rng.normal(size=200)
        assert np.allclose(abs_product(op.op, x), np.abs(N) @ np.abs(x), rtol=1e-14, atol=0)
        assert np.allclose(op @ x, N @ x, rtol=0, atol=1e-13 * np.abs(N).sum(axis=1).max() * np.abs(x).max())
        assert np.array_equal(op.matrix().toarray(), N)


@pytest.mark.parametrize("dim", [2, 3])
def test_product_through_T_keeps_the_rounding_of_a_loop_over_the_components(dim):
    """The unrolled product is bit for bit a plain loop over D (v = T p, then T^t v), zero
    entries of p included: a rewrite that changes the rounding changes every trajectory."""
    n = 80
    pairs, normals = random_operator(n_contacts=200, n=n, dim=dim, seed=20 + dim)
    rng = np.random.default_rng(6)
    idx = np.sort(rng.choice(200, 150, replace=False))
    p = rng.normal(size=idx.size)
    p[::7] = 0.0
    v = np.zeros(n * dim)
    for t, a in enumerate(idx):
        for k in range(dim):
            v[pairs[a, 0] * dim + k] -= normals[a, k] * p[t]
            v[pairs[a, 1] * dim + k] += normals[a, k] * p[t]
    expected = np.empty(idx.size)
    for t, a in enumerate(idx):
        acc = 0.0
        for k in range(dim):
            acc += normals[a, k] * (v[pairs[a, 1] * dim + k] - v[pairs[a, 0] * dim + k])
        expected[t] = acc
    out = np.empty(idx.size)
    subset_product(ContactOperator.through_T(pairs, normals, n).op, idx, subset_positions(idx, 200), p, out)
    assert np.array_equal(out, expected)


@pytest.mark.parametrize("dim", [2, 3])
def test_subset_lower_is_the_slot_input_of_the_assembled_submatrix(dim):
    """The lower triangle with spare slots, made from the operator without assembling N, is
    bit for bit what the assembled submatrix gives (sorted rows, no stored zeros, spares last)."""
    n = 80
    pairs, normals = random_operator(n_contacts=200, n=n, dim=dim, seed=10 + dim)
    a, b = np.flatnonzero((pairs == pairs[0, 0]).any(axis=1))[:2]
    normals[a], normals[b] = np.eye(dim)[0], np.eye(dim)[1]  # orthogonal at a shared particle: a stored zero
    N = contact_operator(pairs, normals, n)
    assert (N.data == 0).any()
    rng = np.random.default_rng(5)
    for idx in (np.arange(pairs.shape[0]), np.sort(rng.choice(pairs.shape[0], 97, replace=False))):
        expected = _slot_lower(N[idx][:, idx].tocsc(), 9)
        for op in (ContactOperator.through_T(pairs, normals, n), ContactOperator.assembled(N)):
            got = subset_lower(op.op, idx, 9)
            for want, have in zip(expected, got):
                assert have.dtype == want.dtype and np.array_equal(have, want)
        ptr, rows, vals = got
        assert ptr.size == idx.size + 10 and (vals != 0).all()
        assert np.array_equal(rows[ptr[idx.size]:], idx.size + np.arange(9))
