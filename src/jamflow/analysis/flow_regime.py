"""Where the flows sit against the jammed states: the friction mu = sigma / p and the
coordination z of flow snapshots per pressure bin, beside the jammed states' mu* and z_c.

The paper's flow exponents hold near phi_c, where mu has reached mu* (the scaling regime);
flows far from it mix regimes. ``flow_regime`` bins the snapshots by pressure in bins of equal
counts (quantiles of p), so every bin holds the same number of snapshots.
"""
from __future__ import annotations

import numpy as np
import pandas as pd

REGIME_TOLERANCE = 0.10
"""A pressure bin is in the scaling regime when its mean mu is within this fraction of mu*."""


REGIME_COLUMNS = ["p_bin", "p_lo", "p_hi", "p_mean", "snapshots", "runs", "mu_mean", "mu_sem", "z_mean",
                  "z_c_mean", "delta_z_mean"]


def flow_regime(table: pd.DataFrame, n_bins: int = 5, group_col: str = "state") -> pd.DataFrame:
    """mu and z per pressure bin of equal snapshot counts.

    table: flow snapshots with columns p, mu, z, delta_z (jamflow.analysis.flow_snapshots) and
    ``group_col`` (the run). Rows with finite p > 0 and finite mu are used. Returns one row per
    bin: p_bin, p_lo, p_hi, p_mean, snapshots, runs, mu_mean, mu_sem (standard error over the
    bin's runs' means, NaN with one run), z_mean, z_c_mean (NaN without a z_c column),
    delta_z_mean. Empty table without usable rows."""
    cols = REGIME_COLUMNS
    if table.empty or not {"p", "mu", "z"} <= set(table.columns):
        return pd.DataFrame(columns=cols)
    ok = table[np.isfinite(table.p) & (table.p > 0) & np.isfinite(table.mu)]
    if ok.empty:
        return pd.DataFrame(columns=cols)
    k = min(n_bins, len(ok))
    which = pd.qcut(ok.p.rank(method="first"), k, labels=False)
    rows = []
    for b, grp in ok.groupby(which):
        runs = grp.groupby(group_col).mu.mean() if group_col in grp else grp.mu
        rows.append({"p_bin": int(b), "p_lo": float(grp.p.min()), "p_hi": float(grp.p.max()),
                     "p_mean": float(grp.p.mean()), "snapshots": int(len(grp)), "runs": int(runs.size),
                     "mu_mean": float(grp.mu.mean()),
                     "mu_sem": float(runs.std(ddof=1) / np.sqrt(runs.size)) if runs.size > 1 else float("nan"),
                     "z_mean": float(grp.z.mean()),
                     "z_c_mean": float(pd.to_numeric(grp.get("z_c"), errors="coerce").mean()),
                     "delta_z_mean": float(pd.to_numeric(grp.get("delta_z"), errors="coerce").mean())})
    return pd.DataFrame(rows, columns=cols)


def in_scaling_regime(regime: pd.DataFrame, mu_star: float, tolerance: float = REGIME_TOLERANCE) -> pd.Series:
    """Bool per bin of ``flow_regime``: |mu_mean - mu*| <= tolerance x mu*."""
    return (regime.mu_mean - mu_star).abs() <= tolerance * mu_star
