"""The force estimators of Table 1 and Figs. 1b, 4 on synthetic forces of known answer, at the
default scene's sample sizes (jamflow.analysis.synthetic_forces): the bias of each estimator
must be smaller than its own 95 % interval's half-width."""
import numpy as np
import pandas as pd
import pytest

from jamflow.analysis.force_scale import collapse_curves, fstar_collapse, fstar_order_statistics
from jamflow.analysis.forces import order_statistics_table, theta_window_scan
from jamflow.analysis.prune import prune_state
from jamflow.analysis.synthetic_forces import eroded_flow, jammed_forces
from jamflow.pipeline.aggregate import pressure_edges
from synthetic import soft_packing


def _collapse(draw, n_boot=40):
    bins = np.digitize(draw["p"], pressure_edges(draw["p"], 5)) - 1
    return fstar_collapse(draw["forces"], draw["p"], draw["delta_z"], bins, draw["run"], n_boot=n_boot), bins


@pytest.mark.parametrize("kappa", [0.5, 1.5])
def test_horizontal_collapse_recovers_kappa_and_chi(kappa):
    fits = [_collapse(eroded_flow(np.random.default_rng(seed), kappa=kappa))[0] for seed in range(3)]
    est = np.array([f.kappa for f in fits])
    half = np.mean([(f.ci_high - f.ci_low) / 2 for f in fits])
    assert abs(est.mean() - kappa) < half < 0.5
    chi = np.array([f.chi for f in fits])
    chi_half = np.mean([(f.chi_ci_high - f.chi_ci_low) / 2 for f in fits])
    assert abs(chi.mean() - 0.38) < chi_half
    assert all(0.3 < f.cost < 2 for f in fits)  # the collapsed curves agree within their Poisson noise


def test_a_kappa_on_the_grids_edge_is_flagged():
    draw = eroded_flow(np.random.default_rng(1), kappa=1.5)
    bins = np.digitize(draw["p"], pressure_edges(draw["p"], 5)) - 1
    fit = fstar_collapse(draw["forces"], draw["p"], draw["delta_z"], bins, draw["run"],
                         kappas=np.linspace(0.0, 0.5, 11), n_boot=0)
    assert fit.kappa == 0.5 and fit.at_grid_edge
    assert not _collapse(draw, n_boot=0)[0].at_grid_edge


def test_collapse_needs_two_pressure_bins():
    draw = eroded_flow(np.random.default_rng(0), n_runs=2, samples_per_run=3)
    with pytest.raises(ValueError, match="fewer than 2 pressure bins"):
        fstar_collapse(draw["forces"], draw["p"], draw["delta_z"], np.zeros(6), draw["run"], n_boot=0)


def test_collapse_curves_coincide_at_the_true_kappa_only():
    draw = eroded_flow(np.random.default_rng(4), kappa=1.0)
    bins = np.digitize(draw["p"], pressure_edges(draw["p"], 3)) - 1
    edges = np.geomspace(0.05, 0.5, 4)

    def spread(kappa):
        curves = collapse_curves(draw["forces"], draw["p"], draw["delta_z"], bins, kappa, edges)
        return np.ptp(np.log(curves.pivot(index="x", columns="p_bin", values="pdf").to_numpy()), axis=1).max()

    assert spread(1.0) < 0.25 < spread(0.0)


@pytest.mark.parametrize("shape", ["power", "gamma"])
def test_order_statistics_theta_is_unbiased_and_the_plain_axis_is_not(shape):
    runs = []
    for seed in range(5):
        xs = jammed_forces(np.random.default_rng(seed), 0.18, shape=shape)
        runs.append(fstar_order_statistics(order_statistics_table(xs, 20), 20, n_boot=200))
    theta = np.mean([r["theta"] for r in runs])
    half = np.mean([(r["theta_ci"][1] - r["theta_ci"][0]) / 2 for r in runs])
    assert abs(theta - 0.18) < half < 0.1
    assert np.mean([r["theta_plain"] for r in runs]) < 0.18 - half  # log m for E log F: biased low


def test_order_statistics_table_is_the_prune_tables_f_star():
    state = soft_packing(64, 2, 0.86, seed=3)
    pruned = prune_state(state, m_grid=range(1, 8))
    from jamflow.analysis.forces import jammed_contacts

    x, _ = jammed_contacts(state)
    table = order_statistics_table([x], 7)
    ratio = pruned.f_star.to_numpy() / table.f_star.to_numpy()
    assert np.allclose(ratio, ratio[0], rtol=1e-12)  # the same forces, up to the normalisation <f>
    assert (pruned.Nc.to_numpy() == table.Nc.to_numpy()).all()


def test_theta_window_scan_shows_the_bend_bias():
    scans = pd.concat([theta_window_scan(jammed_forces(np.random.default_rng(s), 0.18, shape="gamma"),
                                         upper_edges=(0.1, 0.5), n_boot=100) for s in range(4)])
    mean = scans.groupby(["x_hi", "form"])[["theta", "ci_low", "ci_high"]].mean()
    bend = mean.loc[(0.5, "bend")]
    assert abs(bend.theta - 0.18) < (bend.ci_high - bend.ci_low) / 2
    plain = mean.loc[(0.5, "power")]
    assert plain.ci_high < 0.18  # a plain power law over a window where P bends is biased low
    assert scans.log_form_rms.notna().any()
