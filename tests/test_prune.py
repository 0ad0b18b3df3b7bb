import numpy as np
import pytest
import scipy.linalg as sla

from jamflow.analysis.prune import (
    analyze_operator,
    default_m_grid,
    jammed_network,
    prune_state,
)
from jamflow.core.network import build_network
from synthetic import open_chain, soft_packing, square_lattice


@pytest.fixture(scope="module")
def packing():
    return soft_packing(64, 2, 0.86, seed=1)


@pytest.fixture(scope="module")
def pruned(packing):
    jn = jammed_network(packing)
    spectra = {}
    grid = np.arange(0, 70)
    df = prune_state(packing, grid, spectra_m=grid[::3], spectra=spectra)
    return jn, df, spectra


def dense_N(jn, m):
    T = jn.T[:, m:].toarray()
    return T.T @ T


def test_rayleigh_bound_every_m(pruned):
    _, df, _ = pruned
    assert len(df) == 70
    assert np.all(df.omega_min2 <= df.rayleigh_bound * (1 + 1e-10) + 1e-15)
    # the bound is not vacuous: it is tight near m = 0 and loose later
    assert df.rayleigh_bound.iloc[0] < 1e-14


def test_omega_min_matches_dense_eigvalsh(pruned):
    jn, df, spectra = pruned
    for _, row in df.iloc[::3].iterrows():
        w = spectra[row.m]
        assert w.shape == (row.Nc,)
        assert np.allclose(w, sla.eigvalsh(dense_N(jn, row.m)), atol=1e-12)
        if row.singular:
            assert w[0] < 1e-12 * row.lam_max_bound
        else:
            assert row.omega_min2 == pytest.approx(w[0], rel=1e-8)


def test_p_by_solve_and_by_spectral_sum_agree(pruned):
    jn, df, _ = pruned
    ok = df[~df.singular]
    assert len(ok) > 20
    for _, row in ok.iloc[::3].iterrows():
        w, V = np.linalg.eigh(dense_N(jn, row.m))
        r, g = jn.r[row.m:], jn.gamma[row.m:]
        p_spec = -np.sum((r @ V) * (V.T @ g) / w) / (jn.dim * jn.volume)
        assert row.p == pytest.approx(p_spec, rel=1e-8)
        assert row.p_deflated == pytest.approx(p_spec, rel=1e-8)
        assert row.p_residual < 1e-14 * max(row.cond, 1.0)  # backward stable: ~ eps cond
        assert row.p > 0 and row.sigma > 0  # the pruned network resists the shear like f0
    # p grows as the network approaches the jammed one (largest at the first non-singular m)
    assert ok.p.iloc[0] > 10 * ok.p.iloc[-1]


def test_jammed_state_is_flagged_singular_not_huge_p(packing, pruned):
    jn, df, _ = pruned
    first = df.iloc[0]
    assert first.m == 0 and bool(first.singular) and np.isnan(first.p) and np.isnan(first.mu)
    # hyperstatic by s contacts: while Nc > D (N' - 1) a self-stress must remain (singular);
    # far below that the pruned network has none left
    s = jn.f0.size - (jn.dim * (jn.n_prime - 1))
    assert s > 3 and df.singular.iloc[:s].all()
    assert not df.singular.iloc[-20:].any()
    assert df.mu_star.iloc[0] == pytest.approx(-jn.dim * (jn.gamma @ jn.f0) / (jn.r @ jn.f0))


def test_square_lattice_exact_self_stress_and_analytic_spectrum():
    L = 5
    state = square_lattice(L)
    net = build_network(state.positions, state.pairs, state.box)
    assert np.abs(net.T() @ state.forces).max() < 1e-14  # uniform f is a self-stress
    spectra = {}
    df = prune_state(state, range(0, 2 * L + 1), spectra_m=[0], spectra=spectra)
    k = np.arange(L)
    analytic = np.sort(np.tile(2 - 2 * np.cos(2 * np.pi * k / L), 2 * L))
    assert np.allclose(spectra[0], analytic, atol=1e-12)
    # 2L independent self-stresses (one per row and column): removing m < 2L contacts leaves N singular
    assert df.singular[df.m < 2 * L].all()
    assert np.all(df.omega_min2 <= df.rayleigh_bound + 1e-15)


def test_open_chain_analytic_spectrum_and_pressure():
    n, angle = 12, np.pi / 6
    state = open_chain(n, angle)
    net = build_network(state.positions, state.pairs, state.box)
    rec, mode = analyze_operator(net.T(), net.dist, net.gamma, net.box.volume, 2, want_spectrum=True)
    k = np.arange(1, n)
    assert np.allclose(rec["spectrum"], np.sort(2 - 2 * np.cos(k * np.pi / n)), atol=1e-12)
    assert rec["omega_min2"] == pytest.approx(2 - 2 * np.cos(np.pi / n), rel=1e-10)
    c = np.cos(angle) * np.sin(angle)
    f = -c * k * (n - k) / 2
    assert rec["p"] == pytest.approx(f.sum() / (2 * net.box.volume), rel=1e-12)
    assert rec["sigma"] == pytest.approx(-(net.gamma @ f) / net.box.volume, rel=1e-12)
    assert not rec["singular"]


def test_warm_start_does_not_change_results(packing):
    grid = np.arange(15, 40)
    a = prune_state(packing, grid, warm_start=True)
    b = prune_state(packing, grid, warm_start=False)
    assert np.allclose(a.omega_min2, b.omega_min2, rtol=1e-9, atol=1e-20)
    assert np.allclose(a.p, b.p, rtol=1e-12, equal_nan=True)


def test_particle_order_does_not_matter(packing):
    rng = np.random.default_rng(5)
    perm = rng.permutation(packing.n)
    inv = np.argsort(perm)
    pairs = np.sort(inv[packing.pairs], axis=1)
    from jamflow.core.state_file import State
    other = State(packing.positions[perm], packing.radii[perm], packing.box, pairs, packing.forces)
    grid = [0, 20, 30, 50]
    a, b = prune_state(packing, grid), prune_state(other, grid)
    for col in ("omega_min2", "p", "delta_z", "rayleigh_bound"):
        assert np.allclose(a[col], b[col], rtol=1e-9, atol=1e-20, equal_nan=True)


def test_default_m_grid():
    g = default_m_grid(nc=3000, n_prime=1000)
    assert list(g[:21]) == list(range(21))
    assert g[-1] == 500 and np.all(np.diff(g) > 0) and len(g) > 35
    assert list(default_m_grid(nc=10, n_prime=8)) == [0, 1, 2, 3, 4]
