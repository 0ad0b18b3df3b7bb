import numpy as np
import pytest

from jamflow.analysis.forces import (
    flow_force_pdfs,
    jammed_contacts,
    jammed_force_statistics,
    log_form_fit,
    mu_star_stats,
    tail_fit,
)
from synthetic import soft_packing, square_lattice


def power_samples(rng, theta, n_states=60, size=3000):
    # P(x) ∝ x^theta on (0, 1]: x = U^(1/(1+theta))
    return [rng.uniform(size=size) ** (1 / (1 + theta)) for _ in range(n_states)]


def test_theta_recovered_with_ci():
    rng = np.random.default_rng(0)
    fit, pdf = tail_fit(power_samples(rng, 0.18), window=(1e-3, 0.3), n_boot=300)
    assert fit.exponent == pytest.approx(0.18, abs=0.03)
    assert fit.ci_low < fit.exponent < fit.ci_high and fit.ci_high - fit.ci_low < 0.1
    fit0, _ = tail_fit(power_samples(rng, 0.44), window=(1e-3, 0.3), n_boot=100)
    assert fit0.exponent == pytest.approx(0.44, abs=0.03)


def test_log_form_fit_recovers_parameters_and_prefers_true_model():
    x = np.geomspace(1e-4, 0.3, 30)
    pdf = 0.7 / np.log(2.0 / x)
    res = log_form_fit(x, pdf, window=(1e-4, 0.3))
    assert res["A"] == pytest.approx(0.7, rel=1e-4) and res["x0"] == pytest.approx(2.0, rel=1e-4)
    assert res["rms_log_residual"] < 1e-6 < res["rms_log_residual_power_law"]
    res_pl = log_form_fit(x, x**0.18, window=(1e-4, 0.3))
    assert res_pl["rms_log_residual_power_law"] < 1e-10 < res_pl["rms_log_residual"]


def test_buckler_split_and_mu_star():
    lat = square_lattice(4)
    x, b = jammed_contacts(lat)
    assert np.allclose(x, 1.0) and not b.any()  # every lattice site has 4 = D + 2 contacts
    states = [soft_packing(64, 2, 0.86, seed=s) for s in range(2)]
    stats = jammed_force_statistics(states, window=(1e-2, 0.5), n_boot=20)
    assert 0 < stats["buckler_fraction"] < 1
    assert stats["mu_star"]["n"] == 2
    x, b = jammed_contacts(states[0])
    assert x.mean() == pytest.approx(1.0)
    m = mu_star_stats([0.1, 0.12, 0.14, np.nan])
    assert m["mean"] == pytest.approx(0.12) and m["sd"] == pytest.approx(np.std([0.1, 0.12, 0.14]))


def test_flow_force_pdfs_per_pressure_bin():
    rng = np.random.default_rng(2)
    ps = np.repeat(np.geomspace(1e2, 1e4, 4), 30)
    forces = [p * rng.exponential(size=400) for p in ps]
    p_edges = np.geomspace(50, 2e4, 5)
    table = flow_force_pdfs(forces, ps, p_edges)
    assert sorted(table.p_bin.unique()) == [0, 1, 2, 3]
    assert (table.groupby("p_bin").n_samples.first() == 30).all()
    widths = np.diff(np.log(table.x.unique()))  # log-binned: the pdf integrates to the mass in the grid
    mass = table.groupby("p_bin").apply(lambda g: float(np.sum(g.pdf * g.x * widths.mean())))
    assert np.allclose(mass, 1.0, atol=0.05)
