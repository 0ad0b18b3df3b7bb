"""Power-law fits with bootstrap confidence intervals over independent states,
and Table 1 of the paper as data.

A fit y = A x^a is an ordinary least-squares line through (log x, log y) of the
points inside the window [x_lo, x_hi] (both ends included, non-positive values
dropped). The 95 % interval is a percentile bootstrap that resamples *groups*
(independent runs / jammed states) with replacement, never single points, so
correlations between the points of one run are respected.

When log x carries scatter too (omega_min against p: both are measured on the
same configuration), least squares is attenuated toward 0;
``errors_in_variables_fit`` gives the reduced-major-axis, orthogonal (major-axis)
and inverse-regression slopes with the same group bootstrap. ``window_scan``
reports a fit against the upper edge of its window, so that a reader sees where
a scaling holds.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd


@dataclass(frozen=True)
class PowerLawFit:
    """y = prefactor * x ** exponent. ci_low, ci_high: bootstrap interval of the
    exponent at level ``ci`` (NaN when fewer than 2 groups). window: (x_lo, x_hi)
    actually used; n_points, n_groups inside it; n_boot resamples."""

    exponent: float
    prefactor: float
    ci_low: float
    ci_high: float
    ci: float
    x_lo: float
    x_hi: float
    n_points: int
    n_groups: int
    n_boot: int

    def as_dict(self) -> dict:
        return asdict(self)


def _window_mask(x, y, window):
    lo, hi = window if window is not None else (-np.inf, np.inf)
    lo = -np.inf if lo is None else lo
    hi = np.inf if hi is None else hi
    return np.isfinite(x) & np.isfinite(y) & (x > 0) & (y > 0) & (x >= lo) & (x <= hi)


def _group_sums(lx, ly, codes, n_groups):
    """Per-group sums (G, 6): n, Sx, Sy, Sxx, Sxy, Syy."""
    cols = [np.ones_like(lx), lx, ly, lx * lx, lx * ly, ly * ly]
    return np.stack([np.bincount(codes, weights=c, minlength=n_groups) for c in cols], axis=1)


def _moments(S):
    """n x (centred second moments) cxx, cxy, cyy from summed statistics (..., 6)."""
    n, sx, sy, sxx, sxy, syy = (S[..., k] for k in range(6))
    return n * sxx - sx * sx, n * sxy - sx * sy, n * syy - sy * sy


def _ols_slope(S):
    cxx, cxy, _ = _moments(S)
    return cxy / cxx


def _rma_slope(S):
    cxx, cxy, cyy = _moments(S)
    return np.sign(cxy) * np.sqrt(cyy / cxx)


def _inverse_slope(S):
    cxx, cxy, cyy = _moments(S)
    return cyy / cxy


def _major_axis_slope(S):
    """Slope of the leading eigenvector of the 2x2 covariance of (log x, log y)."""
    cxx, cxy, cyy = _moments(S)
    return (cyy - cxx + np.sqrt((cyy - cxx) ** 2 + 4.0 * cxy * cxy)) / (2.0 * cxy)


SLOPES = {"ols": _ols_slope, "rma": _rma_slope, "orthogonal": _major_axis_slope, "inverse": _inverse_slope}
"""Line slope from summed statistics (..., 6), by regression method."""


def _line_from_sums(S, method: str = "ols"):
    """Slope and intercept (the line through the centroid) from summed statistics (..., 6)."""
    n, sx, sy = S[..., 0], S[..., 1], S[..., 2]
    with np.errstate(invalid="ignore", divide="ignore"):
        slope = SLOPES[method](S)
        intercept = (sy - slope * sx) / n
    return slope, intercept


def log_log_slopes(x, y, method: str = "ols") -> np.ndarray:
    """Slope of log y against log x along the last axis of (..., P) arrays, by ``method``
    (a key of SLOPES), one per leading index (shape x.shape[:-1]); points with a
    non-finite or non-positive x or y are left out, NaN with fewer than 2 left."""
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    ok = _window_mask(x, y, None)
    with np.errstate(invalid="ignore", divide="ignore"):
        lx, ly = np.where(ok, np.log(x), 0.0), np.where(ok, np.log(y), 0.0)
    S = np.stack([ok.sum(axis=-1), lx.sum(axis=-1), ly.sum(axis=-1), (lx * lx).sum(axis=-1),
                  (lx * ly).sum(axis=-1), (ly * ly).sum(axis=-1)], axis=-1).astype(np.float64)
    slope, _ = _line_from_sums(S, method)
    return np.where(S[..., 0] >= 2, slope, np.nan)


def group_resamples(rng: np.random.Generator, n_groups: int, n_boot: int) -> np.ndarray:
    """(n_boot, n_groups) multiplicities of a bootstrap over groups: each row counts how often
    every group is drawn when n_groups are drawn with replacement (one rng.integers call a row)."""
    rows = [np.bincount(rng.integers(0, n_groups, n_groups), minlength=n_groups) for _ in range(n_boot)]
    return np.stack(rows) if rows else np.zeros((0, n_groups), dtype=np.int64)


def percentile_interval(values, ci: float) -> tuple[float, float]:
    """The percentile interval at level ``ci`` of the finite ``values`` (a bootstrap's
    estimates); (NaN, NaN) when none is finite."""
    values = np.asarray(values, dtype=np.float64).ravel()
    values = values[np.isfinite(values)]
    if values.size == 0:
        return float("nan"), float("nan")
    alpha = (1.0 - ci) / 2.0
    lo, hi = np.quantile(values, [alpha, 1.0 - alpha])
    return float(lo), float(hi)


def _log_log_fit(x, y, groups, window, method: str, n_boot: int, ci: float, seed: int) -> PowerLawFit:
    """The fit of ``power_law_fit`` with the slope of ``method`` (a key of SLOPES)."""
    x = np.asarray(x, dtype=np.float64).ravel()
    y = np.asarray(y, dtype=np.float64).ravel()
    groups = np.arange(x.size) if groups is None else np.asarray(groups).ravel()
    mask = _window_mask(x, y, window)
    if mask.sum() < 2:
        raise ValueError(f"power-law fit needs at least 2 positive points in the window, got {int(mask.sum())}")
    lx, ly = np.log(x[mask]), np.log(y[mask])
    _, codes = np.unique(groups[mask], return_inverse=True)
    n_groups = int(codes.max()) + 1
    S = _group_sums(lx, ly, codes, n_groups)
    slope, intercept = _line_from_sums(S.sum(axis=0), method)
    lo = hi = float("nan")
    if n_groups >= 2 and n_boot > 0:
        boot, _ = _line_from_sums(group_resamples(np.random.default_rng(seed), n_groups, n_boot) @ S, method)
        lo, hi = percentile_interval(boot, ci)
    xs = x[mask]
    return PowerLawFit(exponent=float(slope), prefactor=float(np.exp(intercept)), ci_low=lo, ci_high=hi,
                       ci=ci, x_lo=float(xs.min()), x_hi=float(xs.max()), n_points=int(mask.sum()),
                       n_groups=n_groups, n_boot=int(n_boot))


def power_law_fit(x, y, groups=None, window=None, n_boot: int = 2000, ci: float = 0.95,
                  seed: int = 0) -> PowerLawFit:
    """Fit y = A x^a in log-log inside ``window`` with a group bootstrap CI.

    x, y: (P,) positive data. groups: (P,) labels of independent runs (default:
    every point its own group). window: (x_lo, x_hi) or None (all points).
    Raises ValueError with fewer than 2 positive points in the window.
    """
    return _log_log_fit(x, y, groups, window, "ols", n_boot, ci, seed)


def errors_in_variables_fit(x, y, groups=None, window=None, method: str = "rma", n_boot: int = 2000,
                            ci: float = 0.95, seed: int = 0) -> PowerLawFit:
    """Fit y = A x^a in log-log when log x scatters too, with the group bootstrap CI of
    ``power_law_fit`` (same arguments, same resamples for the same seed).

    method, with c.. the centred second moments of (log x, log y):
    - "rma" (reduced major axis): a = sign(cxy) sqrt(cyy / cxx); consistent when the
      scatter of log y about the line is |a| times that of log x;
    - "orthogonal" (major axis of the 2x2 covariance): consistent when the two
      scatters are equal (in log units);
    - "inverse": a = cyy / cxy, the least-squares fit of log x on log y; consistent
      when log y has no scatter.
    Least squares (``power_law_fit``) is the one consistent when log x has none. The
    prefactor is that of the line through the centroid. Raises ValueError for an
    unknown method or fewer than 2 positive points in the window.
    """
    if method not in ("rma", "orthogonal", "inverse"):
        raise ValueError(f"method must be 'rma', 'orthogonal' or 'inverse', got {method!r}")
    return _log_log_fit(x, y, groups, window, method, n_boot, ci, seed)


WINDOW_SCAN_COLUMNS = ("x_hi_requested", "exponent", "ci_low", "ci_high", "x_hi", "n_points", "n_groups")


def _window_counts(x, y, groups, window) -> tuple[int, int]:
    x = np.asarray(x, dtype=np.float64).ravel()
    y = np.asarray(y, dtype=np.float64).ravel()
    mask = _window_mask(x, y, window)
    n_groups = np.unique(np.asarray(groups).ravel()[mask]).size if groups is not None else int(mask.sum())
    return int(mask.sum()), int(n_groups)


def window_scan(x, y, groups, upper_edges, lower=None, n_boot: int = 1000, seed: int = 0,
                fit=power_law_fit) -> pd.DataFrame:
    """The fit of y = A x^a in the windows [lower, x_hi] for each x_hi in ``upper_edges``.

    x, y, groups: as for ``power_law_fit`` (groups None: every point its own group).
    fit: a function (x, y, groups, window, n_boot=, seed=) -> PowerLawFit, e.g.
    ``power_law_fit`` or ``functools.partial(errors_in_variables_fit, method=...)``.
    Returns one row per upper edge with columns WINDOW_SCAN_COLUMNS: the requested
    edge, the exponent and its CI, the largest x actually used, the numbers of points
    and groups in the window; exponent, CI and x_hi are NaN when the window holds
    fewer than 2 points or fewer than 2 groups.
    """
    rows = []
    for x_hi in upper_edges:
        n_points, n_groups = _window_counts(x, y, groups, (lower, x_hi))
        row = dict.fromkeys(WINDOW_SCAN_COLUMNS, float("nan"))
        row.update(x_hi_requested=float(x_hi), n_points=n_points, n_groups=n_groups)
        if n_points >= 2 and n_groups >= 2:
            f = fit(x, y, groups, (lower, x_hi), n_boot=n_boot, seed=seed)
            row.update(exponent=f.exponent, ci_low=f.ci_low, ci_high=f.ci_high, x_hi=f.x_hi)
        rows.append(row)
    return pd.DataFrame(rows, columns=list(WINDOW_SCAN_COLUMNS))


def predicted_exponents(theta: float) -> dict:
    """The paper's predictions for a force exponent theta (eqs. 6, 7, 10)."""
    return {
        "f*/p ~ dz^a": 1.0 / (1.0 + theta),
        "f*/<f> ~ dz^a": 1.0 / (1.0 + theta),
        "omega_min^2 ~ dz^a": (3.0 + theta) / (1.0 + theta),
        "eta ~ dz^a": -(3.0 + theta) / (1.0 + theta),
        "p ~ dz^a": -(3.0 + theta) / (1.0 + theta),
        "omega_min ~ p^a": -0.5,
    }


PAPER_OBSERVED = {"f*/p ~ dz^a": 1.0, "omega_min^2 ~ dz^a": 2.85, "eta ~ dz^a": -2.85,
                  "p ~ dz^a": -2.85, "omega_min ~ p^a": -0.5}
"""The paper's Table 1 observations (f*/<f> is predicted by eq. 6 but not in its table)."""


def table1(theta: float, measured: dict, theta_ci: tuple | None = None) -> pd.DataFrame:
    """Table 1 as data: one row per scaling law.

    measured: {scaling: PowerLawFit} with keys of ``predicted_exponents`` (missing
    ones give NaN). Columns: scaling, predicted_theta (for the measured theta),
    predicted_theta0, theta, measured, ci_low, ci_high, x_lo, x_hi, n_points,
    n_groups, paper_observed. With theta_ci = (lo, hi) the predicted exponent's
    range over that interval is given too (predicted_lo, predicted_hi).
    """
    rows = []
    pred, pred0 = predicted_exponents(theta), predicted_exponents(0.0)
    for key in pred:
        fit = measured.get(key)
        row = {"scaling": key, "theta": theta, "predicted_theta": pred[key], "predicted_theta0": pred0[key]}
        if theta_ci is not None:
            ends = [predicted_exponents(t)[key] for t in theta_ci]
            row.update(predicted_lo=min(ends), predicted_hi=max(ends))
        nan = float("nan")
        row.update(measured=fit.exponent if fit else nan, ci_low=fit.ci_low if fit else nan,
                   ci_high=fit.ci_high if fit else nan, x_lo=fit.x_lo if fit else nan,
                   x_hi=fit.x_hi if fit else nan, n_points=fit.n_points if fit else 0,
                   n_groups=fit.n_groups if fit else 0, paper_observed=PAPER_OBSERVED.get(key, nan))
        rows.append(row)
    return pd.DataFrame(rows)


SCALING_COLUMNS = {
    "p ~ dz^a": ("delta_z", "p"),
    "eta ~ dz^a": ("delta_z", "sigma"),
    "omega_min^2 ~ dz^a": ("delta_z", "omega_min2"),
    "omega_min ~ p^a": ("p", "omega_min"),
}


def regular(table: pd.DataFrame) -> pd.Series:
    """Bool (rows,): the configurations whose operator is not singular (all without a
    ``singular`` column); a fit never uses the others."""
    return ~table.get("singular", pd.Series(False, index=table.index)).astype(bool)


def scaling_fits(table: pd.DataFrame, group_col: str = "state", windows: dict | None = None,
                 n_boot: int = 2000, seed: int = 0) -> dict:
    """Fig. 3 / Table 1 fits from per-configuration records (prune or flow tables).

    table: rows with delta_z, p, sigma, omega_min2, omega_min and a column
    ``group_col`` naming the independent state or run (bootstrap unit); singular
    rows and delta_z <= 0 are dropped. windows: {scaling: (x_lo, x_hi)}. Returns
    {scaling: PowerLawFit} for the keys of SCALING_COLUMNS.
    """
    windows = windows or {}
    ok, groups = _fit_rows(table, group_col)
    return {key: power_law_fit(ok[x], ok[y], groups, windows.get(key), n_boot=n_boot, seed=seed)
            for key, (x, y) in SCALING_COLUMNS.items()}


def _fit_rows(table: pd.DataFrame, group_col: str):
    """(rows a fit may use: regular, delta_z > 0; their ``group_col`` or None without one)."""
    ok = table[(table.delta_z > 0) & regular(table)]
    return ok, (ok[group_col] if group_col in ok else None)


def scaling_window_scans(table: pd.DataFrame, group_col: str = "state",
                         upper_edges=(0.25, 0.5, 1.0, 2.0), n_boot: int = 1000, seed: int = 0,
                         fit=power_law_fit) -> dict:
    """``window_scan`` against delta z of each scaling of SCALING_COLUMNS whose x is delta_z.

    table, group_col: as for ``scaling_fits`` (same rows dropped). Every window is
    (0, dz_hi]. Returns {scaling: [row dict, ...]} (JSON-friendly: plain floats and
    ints, NaN where a window holds fewer than 2 points or groups).
    """
    ok, groups = _fit_rows(table, group_col)
    return {key: window_scan(ok[x], ok[y], groups, upper_edges, n_boot=n_boot, seed=seed, fit=fit)
            .astype({"n_points": int, "n_groups": int}).to_dict(orient="records")
            for key, (x, y) in SCALING_COLUMNS.items() if x == "delta_z"}
