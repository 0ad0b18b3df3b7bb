"""The estimators' own error table: each Table 1 / Fig. 2-4 estimator applied to repeated
synthetic draws whose answer is known, at the default scene's sample sizes
(jamflow.analysis.synthetic_forces, jamflow.analysis.synthetic_spectra).

Per estimator: the true value, the mean recovered value over the draws, the bias, the standard
deviation of the estimates, the mean half-width of the estimator's own 95 % interval, and the
fraction of draws whose interval holds the truth (coverage). An estimator is fit for Table 1
when |bias| < its mean half-width.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np
import pandas as pd


@dataclass(frozen=True)
class Case:
    """One estimator on one synthetic ensemble: ``run(rng)`` draws a data set and returns
    (estimate, ci_low, ci_high); truth: the value it should recover; sizes: what one draw
    holds (as the scene it stands for)."""

    name: str
    truth: float
    sizes: str
    run: Callable[[np.random.Generator], tuple[float, float, float]]


def _pressure_bins(p, n_bins: int = 5) -> np.ndarray:
    from jamflow.pipeline.aggregate import pressure_bins, pressure_edges

    return pressure_bins(p, pressure_edges(p, n_bins))


def _collapse(field: str, kappa: float = 1.0, n_boot: int = 50):
    def run(rng):
        from jamflow.analysis.force_scale import fstar_collapse
        from jamflow.analysis.synthetic_forces import eroded_flow

        d = eroded_flow(rng, kappa=kappa)
        fit = fstar_collapse(d["forces"], d["p"], d["delta_z"], _pressure_bins(d["p"]), d["run"], n_boot=n_boot)
        return (fit.kappa, fit.ci_low, fit.ci_high) if field == "kappa" else (fit.chi, fit.chi_ci_low, fit.chi_ci_high)
    return run


def _order_statistics(shape: str, theta: float, plain: bool = False):
    def run(rng):
        from jamflow.analysis.force_scale import fstar_order_statistics
        from jamflow.analysis.forces import THETA_M_MAX, order_statistics_table
        from jamflow.analysis.synthetic_forces import jammed_forces

        xs = jammed_forces(rng, theta, shape=shape)
        est = fstar_order_statistics(order_statistics_table(xs, THETA_M_MAX), THETA_M_MAX, n_boot=300)
        if plain:
            return est["theta_plain"], np.nan, np.nan
        return est["theta"], est["theta_ci"][0], est["theta_ci"][1]
    return run


def _tail(shape: str, theta: float, x_hi: float, bend: bool):
    def run(rng):
        from jamflow.analysis.forces import tail_fit
        from jamflow.analysis.synthetic_forces import jammed_forces

        fit, _ = tail_fit(jammed_forces(rng, theta, shape=shape), (1e-5, x_hi), n_boot=200, bend=bend)
        return fit.exponent, fit.ci_low, fit.ci_high
    return run


def _omega_p(method: str):
    def run(rng):
        from jamflow.analysis.fits import errors_in_variables_fit, power_law_fit
        from jamflow.analysis.synthetic_spectra import noisy_power_law

        x, y, g = noisy_power_law(rng, 110, 30, sd_x=0.18, sd_y=0.18)
        fit = power_law_fit(x, y, g, n_boot=300) if method == "ols" else \
            errors_in_variables_fit(x, y, g, method=method, n_boot=300)
        return fit.exponent, fit.ci_low, fit.ci_high
    return run


def _window(x_hi: float):
    def run(rng):
        from jamflow.analysis.fits import power_law_fit
        from jamflow.analysis.synthetic_spectra import crossover_power_law

        x, y, g = crossover_power_law(rng, 110, 30)
        fit = power_law_fit(x, y, g, (None, x_hi), n_boot=300)
        return fit.exponent, fit.ci_low, fit.ci_high
    return run


def _delta(rng):
    from jamflow.analysis.spectra import binned_dos, dos_bootstrap, log_grid, onset_fit
    from jamflow.analysis.synthetic_spectra import constructed_pressures, plateau_spectra
    from jamflow.pipeline.aggregate import pressure_edges

    p, states = constructed_pressures(rng)
    spectra = plateau_spectra(rng, p)
    edges, p_edges = log_grid(1e-3, 3.0, 40), pressure_edges(p, 5)
    fit = onset_fit(binned_dos(spectra, p, p_edges, edges), dos_bootstrap(spectra, p, p_edges, edges, states, 200))
    return -fit.exponent, -fit.ci_high, -fit.ci_low


JAMMED = "110 states x 190 contacts"
FLOW = "12 runs x 24 snapshots x 290 contacts, 5 pressure bins"
CASES = [
    Case("kappa (f*/p collapse), kappa = 1", 1.0, FLOW, _collapse("kappa")),
    Case("kappa (f*/p collapse), kappa = 0.5", 0.5, FLOW, _collapse("kappa", 0.5)),
    Case("chi (collapsed tail)", 0.38, FLOW, _collapse("chi")),
    Case("theta eq. 6 order statistics, power-law P(f)", 0.18, JAMMED, _order_statistics("power", 0.18)),
    Case("theta eq. 6 order statistics, Gamma P(f)", 0.18, JAMMED, _order_statistics("gamma", 0.18)),
    Case("theta eq. 6 on the log m axis (no CI), Gamma P(f)", 0.18, JAMMED, _order_statistics("gamma", 0.18, True)),
    Case("theta tail fit x <= 0.5, Gamma P(f)", 0.18, JAMMED, _tail("gamma", 0.18, 0.5, False)),
    Case("theta tail fit x <= 0.1, Gamma P(f)", 0.18, JAMMED, _tail("gamma", 0.18, 0.1, False)),
    Case("theta tail fit with bend x <= 0.5, Gamma P(f)", 0.18, JAMMED, _tail("gamma", 0.18, 0.5, True)),
    Case("omega_min ~ p^a least squares (equal scatter)", -0.5, "110 states x 30 rows", _omega_p("ols")),
    Case("omega_min ~ p^a orthogonal (equal scatter)", -0.5, "110 states x 30 rows", _omega_p("orthogonal")),
    Case("p ~ dz^a, dz <= 0.5 (crossover at 0.5)", -2.85, "110 states x 30 rows", _window(0.5)),
    Case("p ~ dz^a, dz <= 2 (crossover at 0.5)", -2.85, "110 states x 30 rows", _window(2.0)),
    Case("delta (plateau onset, threshold 0.5)", 0.35, "110 states x 5 dz, 200 modes, 5 pressure bins", _delta),
]


def error_table(n_draws: int = 10, seed: int = 0, cases=CASES, log=None) -> pd.DataFrame:
    """One row per case: estimator, sizes, truth, mean, bias, sd, ci_half_width (mean over
    draws), coverage (fraction of draws whose CI holds the truth; NaN without CIs), fit
    (|bias| < ci_half_width), draws, seconds per draw. Draw k of every case uses seed + k."""
    rows = []
    for case in cases:
        t0 = time.perf_counter()
        est = np.array([case.run(np.random.default_rng(seed + k)) for k in range(n_draws)], dtype=np.float64)
        value, lo, hi = est.T
        half = np.nanmean((hi - lo) / 2) if np.isfinite(lo).any() else np.nan
        bias = float(np.mean(value) - case.truth)
        rows.append({"estimator": case.name, "sizes": case.sizes, "truth": case.truth, "mean": float(np.mean(value)),
                     "bias": bias, "sd": float(np.std(value, ddof=1)) if n_draws > 1 else np.nan,
                     "ci_half_width": half,
                     "coverage": float(np.mean((lo <= case.truth) & (case.truth <= hi))) if np.isfinite(half)
                     else np.nan,
                     "fit": bool(abs(bias) < half) if np.isfinite(half) else False, "draws": n_draws,
                     "seconds_per_draw": (time.perf_counter() - t0) / n_draws})
        if log:
            log(f"{case.name}: mean {rows[-1]['mean']:.3f} (truth {case.truth:g})")
    return pd.DataFrame(rows)


def error_markdown(table: pd.DataFrame, meta: dict) -> str:
    """The error table as Markdown with the line that says what made it."""
    head = (f"Each estimator on {int(table.draws.iloc[0])} synthetic draws of known answer "
            f"(`jamflow bench estimators`; commit {meta.get('git_commit', '?')}, {meta.get('machine', '?')}). "
            "fit: |bias| < the mean half-width of the estimator's own 95 % interval.\n\n")
    show = table.drop(columns=["seconds_per_draw"])
    return head + show.to_markdown(index=False, floatfmt=".3g") + "\n"
