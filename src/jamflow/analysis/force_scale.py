"""The force scale f* of flowing and constructed configurations (the paper's eq. 6, Fig. 4, the
f*/p row of Table 1).

Flow (``fstar_collapse``): the paper seeks "a rescaling f/f* that collapses the low-force tail"
of P(f/p) and plots P(f/p) against f/(p delta z) (Fig. 4b): the curves of the pressure bins are
shifted horizontally only. With f* = s delta z^kappa (s = p, or the sample's mean force <f>),
kappa is the value that makes the curves P_b(f/s) of the pressure bins coincide as functions of
u = f/(s delta z^kappa) over the low tail u in ``u_window`` (f/f* below ~0.5). If the low tail is
P(f/s) = A (f/f*)^chi with A the same in every bin, the curves collapse exactly at the true
kappa; chi is then the slope of the collapsed tail (``CollapseFit.chi``).

Constructed configurations (``fstar_order_statistics``, eq. 6): removing the m weakest contacts
of a jammed state gives delta z = 2 m / N' and f*(m) = the m-th smallest force (the prune
tables' f_star column), so f*/<f> against delta z is the quantile function of P(f) near 0:
f* ~ delta z^(1/(1+theta)) -- an estimate of theta that needs no histogram.

Forces in units of xi0 gammadot d, p in xi0 gammadot d^(2-D); u, f/p, delta z dimensionless.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd
from scipy.special import digamma

from jamflow.analysis.fits import group_resamples, percentile_interval

U_WINDOW = (None, 0.5)
"""The low tail over which the curves are compared, in u = f/f*: from the data's resolution
(the smallest u whose bins hold ``min_count`` contacts) to f/f* = 0.5."""

KAPPAS = np.linspace(0.0, 4.0, 81)
"""The kappa grid of the collapse (a minimum on its edge is flagged: CollapseFit.at_grid_edge)."""


@dataclass(frozen=True)
class CollapseFit:
    """The horizontal collapse of the low-force tail (``fstar_collapse``).

    kappa: f* = s delta z^kappa; ci_low, ci_high: its bootstrap interval over runs at level
    ``ci`` (NaN with fewer than 2 runs); cost: the collapse's chi-square per degree of freedom
    at kappa (about 1 when the curves agree within their Poisson noise). chi, chi_ci_low,
    chi_ci_high: the slope of the collapsed tail P ~ u^chi and its interval (the same
    resamples). u_lo, u_hi: the window in u; n_bins: pressure bins compared; n_groups: runs;
    n_boot: resamples; at_grid_edge: kappa is the first or last value of the grid searched (the
    collapse did not determine it there: read kappa as a bound)."""

    kappa: float
    ci_low: float
    ci_high: float
    cost: float
    chi: float
    chi_ci_low: float
    chi_ci_high: float
    ci: float
    u_lo: float
    u_hi: float
    n_bins: int
    n_groups: int
    n_boot: int
    at_grid_edge: bool

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class _Contacts:
    """Every contact of the collapse: log(f/s), log delta z of its sample, its pressure bin and
    run (codes), with the per-bin contact counts of each run (to renormalise resamples)."""

    lx: np.ndarray
    ldz: np.ndarray
    bin: np.ndarray
    group: np.ndarray
    per_bin_group: np.ndarray  # (n_bins, n_groups) contacts
    n_bins: int
    n_groups: int


def _contacts(forces, scale, delta_z, bins, groups) -> _Contacts:
    """Flatten per-sample forces (list of (Nc_k,) arrays) into a _Contacts; samples without
    a bin (bins < 0), a finite positive scale or delta z are left out, as are forces <= 0."""
    scale, delta_z, bins = (np.asarray(a, dtype=np.float64) for a in (scale, delta_z, bins))
    groups = np.arange(len(forces)) if groups is None else np.asarray(groups)
    if not (len(forces) == scale.size == delta_z.size == bins.size == groups.size):
        raise ValueError("fstar_collapse: forces, scale, delta_z, bins and groups need one entry per sample")
    ok = np.isfinite(scale) & (scale > 0) & np.isfinite(delta_z) & (delta_z > 0) & (bins >= 0)
    keep = np.flatnonzero(ok)
    if keep.size == 0:
        raise ValueError("fstar_collapse: no sample with a pressure bin, a positive scale and delta z > 0")
    _, bin_codes = np.unique(bins[keep].astype(np.int64), return_inverse=True)
    _, group_codes = np.unique(groups[keep], return_inverse=True)
    lx, ldz, b, g = [], [], [], []
    for k, sample in enumerate(keep):
        f = np.asarray(forces[sample], dtype=np.float64)
        f = f[f > 0]
        lx.append(np.log(f / scale[sample]))
        ldz.append(np.full(f.size, np.log(delta_z[sample])))
        b.append(np.full(f.size, bin_codes[k]))
        g.append(np.full(f.size, group_codes[k]))
    lx, ldz, b, g = (np.concatenate(a) for a in (lx, ldz, b, g))
    n_bins, n_groups = int(bin_codes.max()) + 1, int(group_codes.max()) + 1
    per = np.bincount(b * n_groups + g, minlength=n_bins * n_groups).reshape(n_bins, n_groups)
    return _Contacts(lx, ldz, b, g, per.astype(np.float64), n_bins, n_groups)


def _tail_histogram(c: _Contacts, kappa: float, log_edges: np.ndarray, weights: np.ndarray):
    """Per pressure bin and u bin (n_bins, G): the horizontally shifted density
    P_b(f/s) at u (each contact weighted by delta z^-kappa, the inverse of the Jacobian
    du/dx, and normalised by all contacts of the bin) and the contact counts; ``weights``:
    (n_groups,) resample multiplicities of the runs."""
    G = log_edges.size - 1
    lu = c.lx - kappa * c.ldz
    k = np.searchsorted(log_edges, lu, side="right") - 1
    inside = (k >= 0) & (k < G)
    idx = c.bin[inside] * G + k[inside]
    w = weights[c.group[inside]]
    counts = np.bincount(idx, weights=w, minlength=c.n_bins * G).reshape(c.n_bins, G)
    mass = np.bincount(idx, weights=w * np.exp(-kappa * c.ldz[inside]), minlength=c.n_bins * G)
    totals = c.per_bin_group @ weights
    width = np.diff(np.exp(log_edges))
    with np.errstate(invalid="ignore", divide="ignore"):
        dens = mass.reshape(c.n_bins, G) / (totals[:, None] * width[None, :])
    return dens, counts


def _collapse_cost(c: _Contacts, kappa: float, log_edges, weights, min_count: int) -> tuple[float, int]:
    """(chi-square per degree of freedom, degrees of freedom) of the pressure bins' log
    densities about their count-weighted mean, over the u bins where >= 2 pressure bins hold
    >= min_count contacts (Poisson: var log P ~ 1 / count)."""
    dens, counts = _tail_histogram(c, kappa, log_edges, weights)
    use = counts >= min_count
    n_use = use.sum(axis=0)
    cols = n_use >= 2
    if not cols.any():
        return np.inf, 0
    lp = np.where(use, np.log(np.where(use, dens, 1.0)), 0.0)[:, cols]
    w = np.where(use, counts, 0.0)[:, cols]
    mean = (w * lp).sum(axis=0) / w.sum(axis=0)
    chi2 = float((w * (lp - mean) ** 2).sum())
    dof = int((n_use[cols] - 1).sum())
    return chi2 / dof, dof


def _best_kappa(c: _Contacts, kappas, log_edges, weights, min_count: int, min_overlap: float) -> tuple[float, float]:
    """(kappa, cost) minimising the collapse cost over ``kappas`` (then a parabola through
    the lowest point and its neighbours). Kappas whose overlap has fewer degrees of freedom
    than min_overlap x the largest overlap are not candidates (a collapse judged on a few
    points is no collapse)."""
    costs, dofs = np.array([_collapse_cost(c, k, log_edges, weights, min_count) for k in kappas]).T
    costs[dofs < min_overlap * dofs.max()] = np.inf
    if not np.isfinite(costs).any():
        return np.nan, np.inf
    i = int(np.argmin(costs))
    kappa = float(kappas[i])
    if 0 < i < len(kappas) - 1 and np.isfinite(costs[i - 1: i + 2]).all():
        lo, mid, hi = costs[i - 1: i + 2]
        curv = lo - 2 * mid + hi
        if curv > 0:
            kappa -= 0.5 * (kappas[i + 1] - kappas[i]) * (hi - lo) / curv
    return kappa, float(costs[i])


def _chi(c: _Contacts, kappa: float, log_edges, weights, min_count: int) -> float:
    """Slope of the pooled shifted density against u in log-log over the u bins with >=
    min_count contacts, weighted by counts."""
    dens, counts = _tail_histogram(c, kappa, log_edges, weights)
    pooled_mass = (dens * (c.per_bin_group @ weights)[:, None]).sum(axis=0)
    pooled = pooled_mass / (c.per_bin_group @ weights).sum()
    n = counts.sum(axis=0)
    ok = (n >= min_count) & (pooled > 0)
    if ok.sum() < 2:
        return np.nan
    centres = 0.5 * (log_edges[:-1] + log_edges[1:])
    return float(np.polyfit(centres[ok], np.log(pooled[ok]), 1, w=np.sqrt(n[ok]))[0])


def _log_edges(c: _Contacts, kappas, u_window, per_decade: int, min_count: int) -> np.ndarray:
    """Log-u bin edges of the window: from u_window[1] down ``per_decade`` bins a decade to
    u_window[0], or (None) to the smallest u at which any kappa of the grid leaves min_count
    contacts in one bin."""
    hi = np.log(u_window[1])
    step = np.log(10.0) / per_decade
    if u_window[0] is not None:
        n = max(int(np.ceil((hi - np.log(u_window[0])) / step)), 1)
    else:
        low = [np.sort(c.lx - k * c.ldz)[min(min_count, c.lx.size) - 1] for k in (min(kappas), max(kappas))]
        n = max(int(np.ceil((hi - min(low)) / step)), 1)
    return hi - step * np.arange(n, -1, -1)


def _within_reach(c: _Contacts, kappas, log_edges) -> _Contacts:
    """The contacts that fall inside the u window for some kappa of the grid (the others only
    count in their bins' totals, which per_bin_group keeps)."""
    lu = c.lx[:, None] - np.array([min(kappas), max(kappas)])[None, :] * c.ldz[:, None]
    near = (lu.max(axis=1) >= log_edges[0]) & (lu.min(axis=1) < log_edges[-1])
    return _Contacts(c.lx[near], c.ldz[near], c.bin[near], c.group[near], c.per_bin_group, c.n_bins, c.n_groups)


def fstar_collapse(forces: list, scale, delta_z, bins, groups=None, u_window=U_WINDOW, kappas=KAPPAS,
                   per_decade: int = 5, min_count: int = 10, min_overlap: float = 0.5, n_boot: int = 200,
                   ci: float = 0.95, seed: int = 0) -> CollapseFit:
    """kappa of f* = s delta z^kappa by the horizontal collapse of the low-force tail.

    forces: list of (Nc_k,) contact forces of each sample; scale: (n_samples,) s (the sample's
    pressure p for f*/p, or its mean force <f> for f*/<f>); delta_z: (n_samples,) the sample's
    z_c - z; bins: (n_samples,) pressure-bin index (< 0: not used); groups: (n_samples,) run
    labels, the bootstrap unit (default: each sample its own run). For each kappa of ``kappas``
    the density P_b(f/s) of each pressure bin b (normalised over all its contacts) is
    histogrammed against u = f/(s delta z^kappa), ``per_decade`` log bins a decade over
    ``u_window``; the cost is the chi-square per degree of freedom of the bins' log densities
    about their weighted mean where >= 2 bins hold >= min_count contacts. kappa minimises it;
    the interval resamples runs (n_boot times). ValueError when no sample is usable or the
    curves never overlap."""
    c = _contacts(forces, scale, delta_z, bins, groups)
    if c.n_bins < 2:
        raise ValueError("fstar_collapse: the samples fill fewer than 2 pressure bins: nothing to collapse")
    kappas = np.asarray(kappas, dtype=np.float64)
    edges = _log_edges(c, kappas, u_window, per_decade, min_count)
    c = _within_reach(c, kappas, edges)
    ones = np.ones(c.n_groups)
    kappa, cost = _best_kappa(c, kappas, edges, ones, min_count, min_overlap)
    if not np.isfinite(kappa):
        raise ValueError(f"fstar_collapse: the pressure bins' tails never overlap with >= {min_count} contacts")
    chi = _chi(c, kappa, edges, ones, min_count)
    boot = []
    for w in group_resamples(np.random.default_rng(seed), c.n_groups, n_boot if c.n_groups >= 2 else 0):
        w = w.astype(np.float64)
        kb, _ = _best_kappa(c, kappas, edges, w, min_count, min_overlap)
        if np.isfinite(kb):
            boot.append((kb, _chi(c, kb, edges, w, min_count)))
    boot = np.array(boot, dtype=np.float64).reshape(-1, 2)
    (klo, khi), (clo, chi_hi) = percentile_interval(boot[:, 0], ci), percentile_interval(boot[:, 1], ci)
    return CollapseFit(kappa=kappa, ci_low=klo, ci_high=khi, cost=cost, chi=chi,
                       chi_ci_low=clo, chi_ci_high=chi_hi, ci=ci, u_lo=float(np.exp(edges[0])),
                       u_hi=float(np.exp(edges[-1])), n_bins=c.n_bins, n_groups=c.n_groups, n_boot=len(boot),
                       at_grid_edge=bool(kappa <= kappas.min() or kappa >= kappas.max()))


def collapse_curves(forces: list, scale, delta_z, bins, kappa: float, edges=None) -> pd.DataFrame:
    """Fig. 4b's curves: per pressure bin, P(f/s) against u = f/(s delta z^kappa) (shifted
    horizontally, as ``fstar_collapse`` compares them). Arguments as fstar_collapse; edges: u bin
    edges (default 60 log bins over 1e-6..1e4). Long table: p_bin (the bins' own labels),
    n_samples, x (bin centre in u), pdf, counts."""
    edges = np.geomspace(1e-6, 1e4, 61) if edges is None else np.asarray(edges, dtype=np.float64)
    bins = np.asarray(bins)
    rows = []
    for b in np.unique(bins[bins >= 0]):
        members = np.flatnonzero(bins == b)
        c = _contacts([forces[k] for k in members], np.asarray(scale)[members], np.asarray(delta_z)[members],
                      np.zeros(members.size), None)
        dens, counts = _tail_histogram(c, kappa, np.log(edges), np.ones(c.n_groups))
        rows.append(pd.DataFrame({"p_bin": b, "n_samples": members.size, "x": np.sqrt(edges[:-1] * edges[1:]),
                                  "pdf": dens[0], "counts": counts[0]}))
    return pd.concat(rows, ignore_index=True) if rows else pd.DataFrame(columns=["p_bin", "n_samples", "x", "pdf",
                                                                                  "counts"])


def fstar_order_statistics(table: pd.DataFrame, m_max: int = 20, group_col: str = "state", n_boot: int = 1000,
                           ci: float = 0.95, seed: int = 0) -> dict:
    """theta from eq. 6 on constructed configurations: f* ~ delta z^(1/(1+theta)).

    table: prune rows with columns m (contacts removed), Nc (contacts left), f_star (the
    largest removed force, f0~ of the m-th weakest contact) and ``group_col`` (the jammed
    state); rows with 1 <= m <= m_max are used. Within each state the m-th smallest of
    Nc~ = Nc + m forces has F(f*) ~ Beta(m, Nc~ - m + 1), so E log F(f*) = psi(m) - psi(Nc~ + 1)
    exactly, and log f* = log F(f*) / (1 + theta) + const for P(f) ~ f^theta near 0. The
    exponent b = 1/(1 + theta) is the slope of log f* on psi(m) - psi(Nc~ + 1) with one
    intercept per state (so the normalisation <f> drops out); ``b_plain`` is the slope on log m
    (log delta z: the paper's axis), biased by the skew of small-m order statistics.
    The interval resamples states. Returns a JSON-friendly dict: b, b_ci, theta, theta_ci,
    b_plain, theta_plain, m_max, n_states, n_points; ValueError without 2 usable states."""
    rows = table[(table.m >= 1) & (table.m <= m_max) & (table.f_star > 0)]
    if rows[group_col].nunique() < 2:
        raise ValueError(f"fstar_order_statistics: need >= 2 states with rows 1 <= m <= {m_max}")
    _, codes = np.unique(rows[group_col], return_inverse=True)
    m = rows.m.to_numpy(np.float64)
    y = np.log(rows.f_star.to_numpy(np.float64))
    x_exact = digamma(m) - digamma(rows.Nc.to_numpy(np.float64) + m + 1)
    n_groups = int(codes.max()) + 1
    exact, plain = _centred_moments(x_exact, y, codes, n_groups), _centred_moments(np.log(m), y, codes, n_groups)
    b, b_plain = (float(mom[:, 1].sum() / mom[:, 0].sum()) for mom in (exact, plain))
    draws = group_resamples(np.random.default_rng(seed), n_groups, n_boot)
    with np.errstate(invalid="ignore", divide="ignore"):
        boot = (draws @ exact[:, 1]) / (draws @ exact[:, 0])
    lo, hi = percentile_interval(boot, ci)
    return {"b": b, "b_ci": [lo, hi], "theta": 1 / b - 1, "theta_ci": [1 / hi - 1, 1 / lo - 1],
            "b_plain": b_plain, "theta_plain": 1 / b_plain - 1, "m_max": int(m_max), "n_states": n_groups,
            "n_points": int(len(rows)), "ci": ci}


def _centred_moments(x, y, codes, n_groups) -> np.ndarray:
    """(G, 2): per group, sum (x - mean x)^2 and sum (x - mean x)(y - mean y): a resample of
    groups with multiplicities w has the within-group slope (w @ M[:, 1]) / (w @ M[:, 0])."""
    n = np.bincount(codes, minlength=n_groups).astype(np.float64)
    mx = np.bincount(codes, weights=x, minlength=n_groups) / np.maximum(n, 1)
    my = np.bincount(codes, weights=y, minlength=n_groups) / np.maximum(n, 1)
    dx, dy = x - mx[codes], y - my[codes]
    return np.stack([np.bincount(codes, weights=dx * dx, minlength=n_groups),
                     np.bincount(codes, weights=dx * dy, minlength=n_groups)], axis=1)
