"""Contact-force statistics (Figs. 1b and 4, the theta and chi exponents, mu*).

Jammed states: x = f0~_a / <f0~> over the non-rattler contacts of each state,
pooled over states, log-binned; theta from a power-law fit of the small-x
tail (default window x in [1e-3, 0.3], bins with at least ``min_count``
pooled counts), with a bootstrap over states; the paper's alternative
P(x) = A / log(x0 / x) is fitted on the same window (``log_form_fit``).
Bucklers: contacts touching a particle with exactly D + 1 contacts
(theta_l), the rest give theta_e.

theta three ways (``jammed_force_statistics``): the tail fit with a scan of its window's upper edge (plain
and with the bend, ``theta_window_scan``), eq. 6 by order statistics of the weakest forces
(``force_scale.fstar_order_statistics``, with a scan of m_max and the buckler split), and the
-1/log form's residual beside the power law's.

Flow: P(f/p) per pressure bin (``flow_force_pdfs``); f* and chi: ``force_scale``.
Forces in units of xi0 gammadot d, p in xi0 gammadot d^(2-D) (d = 1: numbers).
"""
from __future__ import annotations

import numpy as np
import pandas as pd
from scipy.optimize import curve_fit

from jamflow.analysis.fits import PowerLawFit, percentile_interval
from jamflow.core import bounds
from jamflow.core.network import build_network, contact_counts, remove_rattlers, stress
from jamflow.core.state_file import State

THETA_WINDOW = (1e-3, 0.3)


def log_edges(lo: float = 1e-5, hi: float = 20.0, n_bins: int = 50) -> np.ndarray:
    return np.geomspace(lo, hi, n_bins + 1)


def log_binned_pdf(values, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(centres, pdf, counts) of positive values; pdf = counts / (n_values * width),
    so it integrates to the fraction of values inside the grid."""
    values = np.ravel(values)
    counts, _ = np.histogram(values, bins=edges)
    return np.sqrt(edges[:-1] * edges[1:]), counts / (max(values.size, 1) * np.diff(edges)), counts


def jammed_contacts(state: State) -> tuple[np.ndarray, np.ndarray]:
    """(f0 / <f0>, buckler mask) over the non-rattler contacts of a jammed state."""
    alive, keep = remove_rattlers(state.pairs, state.n, state.dim)
    f = np.asarray(state.forces, dtype=np.float64)[keep]
    counts = contact_counts(state.pairs[keep], state.n)
    pairs = state.pairs[keep]
    buckler = (counts[pairs[:, 0]] == state.dim + 1) | (counts[pairs[:, 1]] == state.dim + 1)
    return f / f.mean(), buckler


def tail_fit(samples: list, window=THETA_WINDOW, edges=None, min_count: int = 10, n_boot: int = 1000,
             ci: float = 0.95, seed: int = 0, bend: bool = False) -> tuple[PowerLawFit, pd.DataFrame]:
    """Power-law exponent of the small-x tail of the pooled log-binned P(x).

    samples: list of 1D arrays (one per independent state or run). Bins whose
    centre lies in ``window`` and with >= min_count pooled counts are fitted in
    log-log, weighted by counts; the CI resamples whole samples. With ``bend`` the fitted
    form is P = A x^theta e^(b x) (a linear term in x beside log x: the first correction where
    P(x) already bends inside the window; exact for a Gamma-shaped P). Returns (fit, pdf table
    with columns x, pdf, counts).
    """
    edges = log_edges() if edges is None else edges
    per = np.stack([np.histogram(np.ravel(s), bins=edges)[0] for s in samples])
    sizes = np.array([np.size(s) for s in samples], dtype=np.float64)
    centres = np.sqrt(edges[:-1] * edges[1:])
    width = np.diff(edges)
    counts = per.sum(axis=0)
    use = (centres >= window[0]) & (centres <= window[1]) & (counts >= min_count)
    if use.sum() < 2 + bend:
        raise ValueError(f"tail fit: fewer than {2 + bend} bins with >= {min_count} counts in window {window}")
    pdf = counts / (sizes.sum() * width)
    lx, lw = np.log(centres[use]), np.log(width[use])
    extra = centres[use] if bend else None
    slope, intercept = _weighted_line(lx, counts[use], lw, extra)
    rng = np.random.default_rng(seed)
    boot = []
    for _ in range(n_boot):
        c = per[rng.integers(0, len(samples), len(samples))].sum(axis=0)[use]
        if np.count_nonzero(c) >= 2 + bend:
            boot.append(_weighted_line(lx, c, lw, extra)[0])
    lo, hi = percentile_interval(boot, ci)
    fit = PowerLawFit(slope, float(np.exp(intercept) / sizes.sum()), lo, hi, ci,
                      float(centres[use].min()), float(centres[use].max()), int(use.sum()), len(samples), n_boot)
    return fit, pd.DataFrame({"x": centres, "pdf": pdf, "counts": counts})


def _weighted_line(lx, counts, log_width, extra=None):
    """Slope and intercept of log(counts / width) vs lx (plus a term linear in ``extra``, when
    given), weighted by counts (Poisson variance of a log count is ~ 1 / count); empty bins drop
    out. The intercept is that of log(counts / width), not yet divided by the sample size."""
    ok = counts > 0
    y = np.log(counts[ok]) - log_width[ok]
    cols = [lx[ok], np.ones(ok.sum())] + ([extra[ok]] if extra is not None else [])
    w = np.sqrt(counts[ok])
    coef = np.linalg.lstsq(np.stack(cols, axis=1) * w[:, None], y * w, rcond=None)[0]
    return float(coef[0]), float(coef[1])


def order_statistics_table(samples: list, m_max: int) -> pd.DataFrame:
    """The prune tables' f_star column built straight from forces: per sample (a jammed
    state's f0~ / <f0~>) and m = 1 .. min(m_max, size - 1), the m-th smallest value (f_star)
    and the count left (Nc). Columns state (sample index), m, Nc, f_star; the input of
    ``force_scale.fstar_order_statistics``."""
    parts = []
    for k, x in enumerate(samples):
        x = np.sort(np.ravel(x))
        m = np.arange(1, min(m_max, x.size - 1) + 1)
        parts.append(pd.DataFrame({"state": k, "m": m, "Nc": x.size - m, "f_star": x[m - 1]}))
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(columns=["state", "m", "Nc", "f_star"])


THETA_UPPER_EDGES = (0.05, 0.1, 0.2, 0.3, 0.5)
"""The upper edges of the theta window scan (x = f/<f>); the lower edge is the data's
resolution: the bins with fewer than min_count pooled counts drop out."""


def theta_window_scan(samples: list, upper_edges=THETA_UPPER_EDGES, lower: float = 1e-5, n_boot: int = 500,
                      seed: int = 0) -> pd.DataFrame:
    """theta against the tail window's upper edge, plain (P ~ x^theta) and with the bend
    (P ~ x^theta e^(b x), ``tail_fit``'s bend), and the -1/log form's rms log residual beside
    the power law's on the same points. One row per (x_hi, form): x_hi, form ('power' or
    'bend'), theta, ci_low, ci_high, x_lo (lowest bin used), n_bins, log_form_rms,
    power_law_rms (power rows); NaN where the window holds too few bins."""
    rows = []
    for x_hi in upper_edges:
        for form in ("power", "bend"):
            row = {"x_hi": float(x_hi), "form": form}
            try:
                fit, pdf = tail_fit(samples, (lower, x_hi), n_boot=n_boot, seed=seed, bend=form == "bend")
                row.update(theta=fit.exponent, ci_low=fit.ci_low, ci_high=fit.ci_high, x_lo=fit.x_lo,
                           n_bins=fit.n_points)
                if form == "power":
                    used = pdf[(pdf.x >= fit.x_lo) & (pdf.x <= fit.x_hi)]
                    null = log_form_fit(used.x, used.pdf, (fit.x_lo, fit.x_hi))
                    row.update(log_form_rms=null["rms_log_residual"], power_law_rms=null["rms_log_residual_power_law"])
            except (ValueError, RuntimeError):
                row.update(theta=np.nan, ci_low=np.nan, ci_high=np.nan, x_lo=np.nan, n_bins=0)
            rows.append(row)
    return pd.DataFrame(rows)


def log_form_fit(x: np.ndarray, pdf: np.ndarray, window=THETA_WINDOW) -> dict:
    """Fit P(x) = A / log(x0 / x) (the paper's theta = 0 alternative) in ``window``.

    Least squares on log P. Returns A, x0 and the rms log residual, next to the
    rms log residual of the power law on the same points (smaller is better).
    """
    x, pdf = np.asarray(x), np.asarray(pdf)
    use = (x >= window[0]) & (x <= window[1]) & (pdf > 0)
    lx, ly = np.log(x[use]), np.log(pdf[use])

    (log_a, gap), _ = curve_fit(lambda t, a, g: log_a_model(t, a, g, lx.max()), lx, ly, p0=(0.0, 0.0),
                                bounds=([-50.0, -10.0], [50.0, 5.0]))
    pred = log_a_model(lx, log_a, gap, lx.max())
    line = np.polyval(np.polyfit(lx, ly, 1), lx)
    return {"A": float(np.exp(log_a)), "x0": float(np.exp(lx.max() + np.exp(gap))),
            "rms_log_residual": float(np.sqrt(np.mean((ly - pred) ** 2))),
            "rms_log_residual_power_law": float(np.sqrt(np.mean((ly - line) ** 2))), "n_points": int(use.sum())}


def log_a_model(lx, log_a, gap, lx_top):
    """log of A / log(x0 / x) with log x0 = lx_top + exp(gap) (x0 stays above the window)."""
    return log_a - np.log(lx_top + np.exp(gap) - lx)


THETA_M_MAX = bounds.THETA_M_MAX.default
THETA_M_MAX_SCAN = (5, 10, 20, 40)


def order_statistics_theta(samples: list, m_max: int, n_boot: int = 1000, seed: int = 0) -> dict:
    """``force_scale.fstar_order_statistics`` of per-state forces (order_statistics_table up to
    m_max), or {"error": reason, "m_max": m_max} when it cannot be estimated."""
    from jamflow.analysis.force_scale import fstar_order_statistics

    try:
        return fstar_order_statistics(order_statistics_table(samples, m_max), m_max, n_boot=n_boot, seed=seed)
    except ValueError as exc:
        return {"error": str(exc), "m_max": int(m_max)}


def theta_order_statistics(xs: list, bucklers: list, m_max: int = THETA_M_MAX, m_max_scan=THETA_M_MAX_SCAN,
                           n_boot: int = 1000, seed: int = 0) -> dict:
    """theta from eq. 6 on jammed states (``force_scale.fstar_order_statistics``): of all
    contacts at m_max ("all"), against m_max ("scan": one dict per value, those a state's size
    allows), and of bucklers (theta_l) and the rest (theta_e), each with the same quantile
    range m_max / Nc~ of its own contacts. xs, bucklers: per state f0~/<f0~> and the buckler mask
    (``jammed_contacts``). Entries that cannot be estimated hold {"error": reason}."""
    out = {"all": order_statistics_theta(xs, m_max, n_boot, seed),
           "scan": [order_statistics_theta(xs, m, n_boot, seed) for m in m_max_scan]}
    total = sum(np.size(x) for x in xs)
    for name, sel in (("theta_l", True), ("theta_e", False)):
        sub = [x[b == sel] for x, b in zip(xs, bucklers)]
        share = sum(np.size(x) for x in sub) / total if total else 0.0
        out[name] = order_statistics_theta(sub, max(int(round(m_max * share)), 2), n_boot, seed)
    return out


def jammed_force_statistics(states: list, window=THETA_WINDOW, n_boot: int = 1000, seed: int = 0,
                            m_max: int = THETA_M_MAX) -> dict:
    """theta (all contacts), theta_l (bucklers), theta_e (others) by the tail fit over
    ``window``, its window scan (``theta_window_scan``, a list of row dicts), eq. 6's order
    statistics (``theta_order_statistics``), the -1/log fit and mu* statistics over a list of
    jammed States. Returns a dict of fits and the pooled P(x) table under "pdf"."""
    xs, bucklers, mus = _contacts_and_mu(states)
    theta, pdf = tail_fit(xs, window, n_boot=n_boot, seed=seed)
    out = {"theta": theta, "pdf": pdf, "log_form": log_form_fit(pdf.x, pdf.pdf, window),
           "mu_star": mu_star_stats(mus), "buckler_fraction": float(np.mean(np.concatenate(bucklers))),
           "theta_scan": theta_window_scan(xs, n_boot=min(n_boot, 500), seed=seed).to_dict(orient="records"),
           "theta_order_statistics": theta_order_statistics(xs, bucklers, m_max, n_boot=n_boot, seed=seed)}
    for name, sel in (("theta_l", True), ("theta_e", False)):
        try:
            out[name], _ = tail_fit([x[b == sel] for x, b in zip(xs, bucklers)], window, n_boot=n_boot, seed=seed)
        except ValueError:
            out[name] = None
    return out


def _contacts_and_mu(states: list) -> tuple[list, list, list]:
    """Per jammed State: the f0~ / <f0~> of its non-rattler contacts, which of them are
    bucklers (jammed_contacts), and its mu*."""
    xs, bucklers, mus = [], [], []
    for st in states:
        x, b = jammed_contacts(st)
        xs.append(x)
        bucklers.append(b)
        net = build_network(st.positions, st.pairs, st.box)
        mus.append(stress(net, st.forces).mu)
    return xs, bucklers, mus


def theta_and_mu_star(states: list, window=THETA_WINDOW, n_boot: int = 1000, seed: int = 0,
                      m_max: int = THETA_M_MAX) -> dict:
    """theta (the tail fit of all contacts, as in jammed_force_statistics), theta by eq. 6's
    order statistics at m_max (theta_order_statistics) and the mu* statistics of a list of
    jammed States (the finite-size table's entries of one size); mu* is kept when theta cannot
    be fitted (then theta_error says why)."""
    xs, _, mus = _contacts_and_mu(states)
    out = {"n_states": len(states), "mu_star": mu_star_stats(mus)}
    try:
        out["theta"], _ = tail_fit(xs, window, n_boot=n_boot, seed=seed)
    except (ValueError, RuntimeError) as exc:
        out["theta_error"] = str(exc)
    out["theta_order_statistics"] = order_statistics_theta(xs, m_max, n_boot, seed)
    return out


def mu_star_stats(mus) -> dict:
    """Mean, standard deviation (ddof = 0, as in the paper), standard error and count of mu*."""
    mus = np.asarray(mus, dtype=np.float64)
    mus = mus[np.isfinite(mus)]
    return {"mean": float(mus.mean()), "sd": float(mus.std()), "sem": float(mus.std(ddof=1) / np.sqrt(mus.size))
            if mus.size > 1 else float("nan"), "n": int(mus.size)}


def flow_force_pdfs(forces: list, p: np.ndarray, p_edges: np.ndarray, edges=None) -> pd.DataFrame:
    """P(f/p) per pressure bin (Fig. 4a). forces: list of (Nc_k,) positive LCP
    forces per sample; p: (n_samples,). Long table: p_bin, p_mean, n_samples, x, pdf, counts."""
    edges = log_edges(1e-6, 1e3, 60) if edges is None else edges
    p = np.asarray(p, dtype=np.float64)
    which = np.digitize(p, p_edges) - 1
    rows = []
    for b in np.unique(which[(which >= 0) & (which < len(p_edges) - 1)]):
        members = np.flatnonzero(which == b)
        u = np.concatenate([np.asarray(forces[k]) / p[k] for k in members])
        x, pdf, counts = log_binned_pdf(u[u > 0], edges)
        rows.append(pd.DataFrame({"p_bin": b, "p_mean": p[members].mean(), "n_samples": members.size,
                                  "x": x, "pdf": pdf, "counts": counts}))
    return pd.concat(rows, ignore_index=True) if rows else pd.DataFrame()
