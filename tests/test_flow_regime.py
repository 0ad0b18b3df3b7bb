"""The flows' mu and z per pressure bin against the jammed states' mu* (the scaling regime)."""
import numpy as np
import pandas as pd

from jamflow.analysis.flow_regime import flow_regime, in_scaling_regime
from jamflow.analysis.table1_notes import regime_markdown


def _flows(rng, n_runs=12, per_run=24):
    p = np.exp(rng.uniform(np.log(0.5), np.log(500.0), n_runs * per_run))
    mu = 0.17 + 0.2 * p ** -0.5 + rng.normal(0, 0.005, p.size)  # mu -> mu* = 0.17 as p grows
    return pd.DataFrame({"p": p, "mu": mu, "z": 5.0, "z_c": 6.0, "delta_z": 1.0,
                         "state": np.repeat(np.arange(n_runs), per_run)})


def test_bins_hold_equal_counts_and_mu_reaches_mu_star_at_high_pressure():
    regime = flow_regime(_flows(np.random.default_rng(0)), n_bins=5)
    assert len(regime) == 5 and regime.snapshots.isin([57, 58]).all() and regime.snapshots.sum() == 288
    assert (np.diff(regime.p_mean) > 0).all() and (np.diff(regime.mu_mean) < 0).all()
    inside = in_scaling_regime(regime, 0.17)
    assert not inside.iloc[0] and inside.iloc[-1]  # only the high-pressure bins are within 10 % of mu*
    md = regime_markdown({"flow_regime": regime.to_dict(orient="records")}, {"D3": {"mu_star": {"mean": 0.17}}}, 0.1)
    assert f"({int(inside.sum())} of 5 bins)" in md


def test_no_usable_snapshot_gives_an_empty_table():
    assert flow_regime(pd.DataFrame({"p": [np.nan], "mu": [0.2], "z": [4.0]})).empty
    assert flow_regime(pd.DataFrame()).empty
