"""The finite-size table: every quantity per (D, N) from the aggregation's per-size entries."""
import numpy as np
import pandas as pd

from jamflow.analysis.finite_size import PAPER_VALUES, finite_size_table, markdown


def _fit(exponent, lo, hi, groups=10):
    return {"exponent": exponent, "prefactor": 1.0, "ci_low": lo, "ci_high": hi, "ci": 0.95, "x_lo": 0.1,
            "x_hi": 1.0, "n_points": 40, "n_groups": groups, "n_boot": 100}


def test_rows_per_size_with_intervals_and_the_papers_values():
    jammed = {"by_size": {
        "D3_N64": {"n_states": 20, "theta": _fit(0.3, 0.2, 0.4, 20), "mu_star": {"mean": 0.14, "sem": 0.01, "n": 20},
                   "theta_order_statistics": {"theta": 0.19, "theta_ci": [0.1, 0.27], "n_states": 20}},
        "D3_N32": {"n_states": 5, "error": "too few forces"},
        "D2_N32": {"n_states": 8, "theta": _fit(0.4, 0.1, 0.6, 8), "mu_star": {"mean": 0.1, "sem": None, "n": 1}}}}
    fits = {"by_size": {"constructed": {"D3_N64": {"p ~ dz^a": _fit(-2.6, -2.9, -2.3), "error-free": "x"}},
                        "flow": {"D2_N256": {"error": "no delta z", "omega_min ~ p^a": _fit(-0.48, -0.5, -0.46, 9)},
                                 "D3_N128": {"eta ~ dz^a": {"exponent": None}}}}}
    table = finite_size_table(jammed, fits)
    eq6 = table[table.kind == "jammed, eq. 6"].iloc[0]
    assert (eq6.quantity, eq6.n, eq6.value, eq6.ci_low, eq6.ci_high) == ("theta", 64, 0.19, 0.1, 0.27)
    theta = table[(table.quantity == "theta") & (table.kind == "jammed")].set_index("n")
    assert theta.loc[64].value == 0.3 and theta.loc[64].n_samples == 20 and theta.loc[64].paper == 0.18
    assert len(theta) == 2 and not ((theta.index == 32) & (theta.dim == 3)).any()  # D3 N32: no theta, left out
    mu = table[(table.quantity == "mu*") & (table.dim == 3)].iloc[0]
    assert np.isclose(mu.ci_low, 0.14 - 2.0930241 * 0.01) and np.isclose(mu.ci_high, 0.14 + 2.0930241 * 0.01)  # t(19)
    assert np.isnan(table[(table.quantity == "mu*") & (table.dim == 2)].iloc[0].ci_low)  # one state: no interval
    row = table[(table.kind == "constructed") & (table.quantity == "p ~ dz^a")].iloc[0]
    assert (row.dim, row.n, row.value, row.paper) == (3, 64, -2.6, PAPER_VALUES["p ~ dz^a"])
    assert np.isclose(row.inv_n, 1 / 64)
    flow = table[table.kind == "flow"]
    assert set(flow.quantity) == {"omega_min ~ p^a", "eta ~ dz^a"}  # an error string is not a quantity
    assert np.isnan(flow[flow.quantity == "eta ~ dz^a"].iloc[0].value)
    assert "### theta (jammed)" in markdown(table)


def test_empty_scene():
    table = finite_size_table({}, {})
    assert table.empty and list(table.columns)[:4] == ["quantity", "kind", "dim", "n"]
    assert "No quantity" in markdown(pd.DataFrame())
