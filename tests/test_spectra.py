import numpy as np
import pytest

from jamflow.analysis.spectra import (
    binned_dos,
    delta_from_onsets,
    density_of_states,
    full_spectrum,
    log_grid,
    omega_min,
    onsets_by_bin,
    plateau_onset,
)
from jamflow.analysis.synthetic_spectra import plateau_spectra
from jamflow.core.network import build_network
from synthetic import open_chain, square_lattice


def test_chain_omega_min_and_lattice_zero_modes():
    n = 20
    s = open_chain(n)
    T = build_network(s.positions, s.pairs, s.box).T()
    assert omega_min(T) == pytest.approx(np.sqrt(2 - 2 * np.cos(np.pi / n)), rel=1e-10)
    L = 6
    lat = square_lattice(L)
    lam = full_spectrum(build_network(lat.positions, lat.pairs, lat.box).T())
    edges = log_grid(1e-3, 3.0, 40)
    dos, n_zero = density_of_states(lam, edges)
    assert n_zero == 2 * L
    # all non-zero modes lie in the grid: the integral is the non-zero fraction
    assert np.sum(dos * np.diff(edges)) == pytest.approx(1 - 2 * L / lam.size, rel=1e-12)


def test_plateau_onset_and_delta_recovered():
    rng = np.random.default_rng(0)
    ps = np.repeat(np.geomspace(1e2, 1e5, 5), 20) * rng.uniform(0.9, 1.1, 100)
    # nearly a step: D flat between omega* = p^-delta and 2, one isolated mode at 0.3 p^-1/2
    spectra = plateau_spectra(rng, ps, sharpness=60.0, omega_top=2.0, n_modes=2000)
    p_edges = np.geomspace(50, 2e5, 6)
    table = binned_dos(spectra, ps, p_edges, log_grid(1e-4, 3, 120), delta=0.35)
    assert set(table.p_bin) == set(range(5)) and (table.n_configs == 20).all()
    on = onsets_by_bin(table)
    # flat D: onset at the jump (within a bin width) despite the isolated peak below
    expected = on.p_mean ** -0.35
    assert np.allclose(on.omega_star / expected, 1.0, atol=0.06)
    delta, fit = delta_from_onsets(on, n_boot=200)
    assert delta == pytest.approx(0.35, abs=0.02)
    # rescaled axis: the onset sits at omega p^delta ~ 1 in every bin (the isolated modes at
    # 0.3 p^-0.15 <= 0.15 left out)
    for _, grp in table.groupby("p_bin"):
        first = grp.omega_rescaled[(grp.dos > 0.2) & (grp.omega_rescaled > 0.5)].iloc[0]
        assert 0.8 < first < 1.3


def test_plateau_onset_nan_without_drop():
    omega = np.geomspace(0.01, 2, 30)
    assert np.isnan(plateau_onset(omega, np.ones(30)))
    assert np.isnan(plateau_onset(omega, np.ones(30), plateau_range=(0.3, 1.5)))
    assert np.isnan(plateau_onset(omega, np.zeros(30)))
