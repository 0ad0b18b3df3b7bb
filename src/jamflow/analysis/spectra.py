"""Spectra of N = T^t T: omega_min, full spectra, the density of states D(omega)
on a log grid, averages within pressure bins, the rescaled axis omega p^delta,
the plateau onset omega* (Fig. 2) and delta from omega* ~ p^-delta with a
bootstrap over configurations.

omega = sqrt(eigenvalue of N) (dimensionless, units xi0 = gammadot = d = 1).
D(omega) is normalised per mode: the integral over all omega of D is the
fraction of modes inside the grid (1 when the grid covers the spectrum); zero
modes (eigenvalue <= ``zero_tol``) are left out of D and counted separately.

Plateau onset rule (fixed before any real spectrum was looked at; it does not
use the paper's delta): the plateau *level* of a curve is the median of D over
the bins at and above the curve's own median mode frequency (the bin where half
of its modes lie below), bins without modes left out; walking down in omega from
the lowest of those bins, omega* is where D first drops below ``frac`` x level.
The reference thus follows the plateau when it moves with p, and the isolated
low mode (one mode in a few hundred) neither sets the level nor stops the walk.
The earlier rule, a fixed reference range of omega, is kept as
``plateau_range=(lo, hi)``: it fails once omega* enters that range.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd
import scipy.linalg as sla
import scipy.sparse as sp

from jamflow.analysis.fits import PowerLawFit, group_resamples, log_log_slopes, percentile_interval, power_law_fit
from jamflow.analysis.prune import lowest_mode
from jamflow.core import bounds


def omega_min(T: sp.spmatrix) -> float:
    """Lowest frequency of N = T^t T by shift-invert Lanczos (no dense diagonalisation)."""
    T = sp.csc_matrix(T)
    return float(np.sqrt(max(lowest_mode((T.T @ T).tocsc(), T).lam, 0.0)))


def full_spectrum(T: sp.spmatrix) -> np.ndarray:
    """All eigenvalues of N = T^t T, ascending (dense eigvalsh; Nc^3 work)."""
    T = sp.csc_matrix(T)
    return sla.eigvalsh((T.T @ T).toarray())


def log_grid(omega_lo: float = bounds.OMEGA_LO.default, omega_hi: float = bounds.OMEGA_HI.default,
             n_bins: int = bounds.OMEGA_BINS.default) -> np.ndarray:
    """Bin edges (n_bins + 1,) log-spaced in omega."""
    return np.geomspace(omega_lo, omega_hi, n_bins + 1)


def _mode_counts(lam, edges: np.ndarray, zero_tol: float) -> tuple[np.ndarray, int]:
    """Histogram (len(edges) - 1,) of the non-zero modes' omega and the number of zero modes."""
    lam = np.ravel(lam)
    zero = lam <= zero_tol
    counts, _ = np.histogram(np.sqrt(lam[~zero]), bins=edges)
    return counts, int(zero.sum())


def density_of_states(eigenvalues, edges: np.ndarray, zero_tol: float = 1e-12) -> tuple[np.ndarray, int]:
    """D(omega) (len(edges) - 1,) of one or several spectra pooled, and the number of zero modes.

    eigenvalues: array or list of arrays of eigenvalues of N.
    """
    lam = np.concatenate([np.ravel(e) for e in eigenvalues]) if isinstance(eigenvalues, (list, tuple)) \
        else np.ravel(eigenvalues)
    counts, n_zero = _mode_counts(lam, edges, zero_tol)
    return counts / (max(lam.size, 1) * np.diff(edges)), n_zero


@dataclass(frozen=True)
class ModeHistograms:
    """Per-configuration histograms on one omega grid. counts: (n_conf, n_bins) modes per
    omega bin; n_modes: (n_conf,) all modes (zero modes included); n_zero: (n_conf,) zero
    modes; edges: (n_bins + 1,) the grid."""

    counts: np.ndarray
    n_modes: np.ndarray
    n_zero: np.ndarray
    edges: np.ndarray


def mode_histograms(spectra: list, edges: np.ndarray, zero_tol: float = 1e-12) -> ModeHistograms:
    """The ModeHistograms of a list of eigenvalue arrays (one per configuration)."""
    parts = [_mode_counts(lam, edges, zero_tol) for lam in spectra]
    return ModeHistograms(counts=np.array([c for c, _ in parts], dtype=np.float64).reshape(len(parts), -1),
                          n_modes=np.array([np.size(lam) for lam in spectra], dtype=np.float64),
                          n_zero=np.array([z for _, z in parts], dtype=np.float64), edges=np.asarray(edges))


def _bin_curves(weights: np.ndarray, hist: ModeHistograms, p: np.ndarray, members: list):
    """Pooled D(omega) of each pressure bin under configuration weights (R, n_conf).

    members: per pressure bin, the indices of its configurations. Returns p_mean (R, B),
    dos (R, B, n_bins), n_configs (R, B) and n_zero (R, B); NaN where a bin weighs nothing.
    """
    p_mean, dos, n_conf, n_zero = [], [], [], []
    widths = np.diff(hist.edges)
    for m in members:
        w = weights[:, m]
        total = w.sum(axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            p_mean.append(w @ p[m] / total)
            dos.append((w @ hist.counts[m]) / ((w @ hist.n_modes[m])[:, None] * widths))
        n_conf.append(total)
        n_zero.append(w @ hist.n_zero[m])
    return np.stack(p_mean, 1), np.stack(dos, 1), np.stack(n_conf, 1), np.stack(n_zero, 1)


def _bin_members(p: np.ndarray, p_edges: np.ndarray) -> tuple[list, list]:
    """(labels of the non-empty pressure bins, the configuration indices in each)."""
    which = np.digitize(p, p_edges) - 1
    bins = [b for b in range(len(p_edges) - 1) if np.any(which == b)]
    return bins, [np.flatnonzero(which == b) for b in bins]


def binned_dos(spectra: list, p: np.ndarray, p_edges: np.ndarray, edges: np.ndarray,
               delta: float = 0.35, zero_tol: float = 1e-12) -> pd.DataFrame:
    """D(omega) averaged over the configurations in each pressure bin.

    spectra: list of eigenvalue arrays (one per configuration); p: (n_conf,)
    pressures; p_edges: pressure bin edges. Long table with columns p_bin, p_lo,
    p_hi, p_mean, n_configs, n_zero_modes, omega_lo, omega_hi, omega (geometric
    bin centre), dos, omega_rescaled = omega * p_mean ** delta, delta.
    """
    p = np.asarray(p, dtype=np.float64)
    bins, members = _bin_members(p, p_edges)
    if not bins:
        return pd.DataFrame()
    hist = mode_histograms(spectra, edges, zero_tol)
    p_mean, dos, n_conf, n_zero = (a[0] for a in _bin_curves(np.ones((1, p.size)), hist, p, members))
    centres = np.sqrt(edges[:-1] * edges[1:])
    return pd.concat([pd.DataFrame({
        "p_bin": b, "p_lo": p_edges[b], "p_hi": p_edges[b + 1], "p_mean": p_mean[j],
        "n_configs": int(n_conf[j]), "n_zero_modes": int(n_zero[j]), "omega_lo": edges[:-1],
        "omega_hi": edges[1:], "omega": centres, "dos": dos[j], "omega_rescaled": centres * p_mean[j]**delta,
        "delta": delta}) for j, b in enumerate(bins)], ignore_index=True)


@dataclass(frozen=True)
class DosBootstrap:
    """Pressure-binned D(omega) of resampled configuration sets. p_mean: (n_boot, B);
    dos: (n_boot, B, n_bins) on the grid of ``binned_dos`` (NaN where a resample left a
    bin empty); p_bins: (B,) the bin labels (the table's p_bin values, ascending);
    n_groups: resampled units."""

    p_mean: np.ndarray
    dos: np.ndarray
    p_bins: np.ndarray
    n_groups: int
    seed: int

    @property
    def n_boot(self) -> int:
        return int(self.p_mean.shape[0])


def dos_bootstrap(spectra: list, p, p_edges: np.ndarray, edges: np.ndarray, groups=None, n_boot: int = 1000,
                  seed: int = 0, zero_tol: float = 1e-12) -> DosBootstrap:
    """``binned_dos`` curves of n_boot resamples, for the CI of omega* and delta.

    A resample draws groups (labels ``groups``, (n_conf,); default: every
    configuration its own group, e.g. the spectra of one jammed state at several
    delta z form a group) with replacement; every configuration keeps its pressure
    bin, and D per bin is recomputed from the drawn configurations. Raises
    ValueError for n_boot < 1.
    """
    if n_boot < 1:
        raise ValueError(f"dos_bootstrap needs n_boot >= 1, got {n_boot}")
    p = np.asarray(p, dtype=np.float64)
    groups = np.arange(p.size) if groups is None else np.asarray(groups).ravel()
    _, codes = np.unique(groups, return_inverse=True)
    n_groups = int(codes.max()) + 1
    drawn = group_resamples(np.random.default_rng(seed), n_groups, n_boot).astype(np.float64)
    bins, members = _bin_members(p, p_edges)
    p_mean, dos, _, _ = _bin_curves(drawn[:, codes], mode_histograms(spectra, edges, zero_tol), p, members)
    return DosBootstrap(p_mean=p_mean, dos=dos, p_bins=np.array(bins), n_groups=n_groups, seed=seed)


def _reference_bins(omega: np.ndarray, dos: np.ndarray, plateau_range) -> np.ndarray:
    """Bool (..., n_bins): the bins whose D sets the plateau level (module docstring)."""
    if plateau_range is not None:
        fixed = (omega >= plateau_range[0]) & (omega <= plateau_range[1])
        return np.broadcast_to(fixed, dos.shape)
    modes = np.nan_to_num(dos) * omega  # modes per bin up to a constant, on a log grid
    with np.errstate(invalid="ignore", divide="ignore"):
        below = np.cumsum(modes, axis=-1) / modes.sum(axis=-1, keepdims=True)
    return (below >= 0.5) & (dos > 0)


def plateau_onset(omega: np.ndarray, dos: np.ndarray, frac: float = 0.5, plateau_range=None):
    """Plateau onset omega* of D(omega) curves (the rule of the module docstring).

    omega: (n_bins,) geometric centres of a log-spaced grid; dos: (n_bins,) or
    (..., n_bins) D on it. plateau_range: None (the level from the bins at and above
    the curve's median mode frequency) or a fixed (lo, hi) range of omega. omega* is
    log-linearly interpolated between the two bins where D crosses frac x level.
    Returns a float for one curve, else an array of shape dos.shape[:-1]; NaN where D
    never drops below the threshold under the reference bins or the curve is empty.
    """
    omega = np.asarray(omega, dtype=np.float64)
    dos = np.asarray(dos, dtype=np.float64)
    ref = _reference_bins(omega, dos, plateau_range)
    has_ref = ref.any(axis=-1)
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN slices: curves without reference bins
        level = np.nanmedian(np.where(ref, dos, np.nan), axis=-1)
        threshold = (frac * level)[..., None]
        start = np.argmax(ref, axis=-1)[..., None]
        k = np.arange(1, omega.size)
        cross = (dos[..., :-1] < threshold) & (threshold <= dos[..., 1:]) & (k <= start)
    found = cross.any(axis=-1) & has_ref
    top = omega.size - 2 - np.argmax(cross[..., ::-1], axis=-1)  # highest crossing: k = top + 1
    lo = np.take_along_axis(dos, top[..., None], -1)[..., 0]
    hi = np.take_along_axis(dos, top[..., None] + 1, -1)[..., 0]
    with np.errstate(invalid="ignore", divide="ignore"):
        t = (threshold[..., 0] - lo) / (hi - lo)
    lw = np.log(omega)
    onset = np.where(found, np.exp(lw[top] + t * (lw[top + 1] - lw[top])), np.nan)
    return float(onset) if onset.ndim == 0 else onset


def onsets_by_bin(table: pd.DataFrame, frac: float = 0.5, plateau_range=None) -> pd.DataFrame:
    """omega* per pressure bin of a ``binned_dos`` table: columns p_bin, p_mean, n_configs, omega_star."""
    rows = []
    for b, grp in table.groupby("p_bin"):
        rows.append({"p_bin": b, "p_mean": grp.p_mean.iloc[0], "n_configs": grp.n_configs.iloc[0],
                     "omega_star": plateau_onset(grp.omega.to_numpy(), grp.dos.to_numpy(), frac, plateau_range)})
    return pd.DataFrame(rows)


def delta_from_onsets(onsets: pd.DataFrame, **fit_kw):
    """delta from omega* ~ p^-delta (fit over pressure bins). Returns (delta, PowerLawFit)."""
    ok = onsets.dropna(subset=["omega_star"])
    fit = power_law_fit(ok.p_mean, ok.omega_star, **fit_kw)
    return -fit.exponent, fit


def omega_centres(table: pd.DataFrame) -> np.ndarray:
    """The omega grid (bin centres) of a ``binned_dos`` table."""
    return table[table.p_bin == table.p_bin.iloc[0]].omega.to_numpy()


def onset_fit(table: pd.DataFrame, boot: DosBootstrap | None = None, frac: float = 0.5, plateau_range=None,
              ci: float = 0.95) -> PowerLawFit:
    """omega* ~ p^a over the pressure bins of a ``binned_dos`` table (delta = -a).

    The exponent is the least-squares fit over the bins with an onset; its CI is
    the percentile interval over the resamples of ``boot`` (made from the same
    spectra, grid and pressure bins; NaN without one), each giving its own onsets
    and fit (resamples with fewer than 2 onsets left out). n_groups is then the
    bootstrap's, n_boot the resamples used. Raises ValueError with fewer than 2
    onsets in the table.
    """
    _, fit = delta_from_onsets(onsets_by_bin(table, frac, plateau_range), n_boot=0)
    if boot is None:
        return fit
    slopes = log_log_slopes(boot.p_mean, plateau_onset(omega_centres(table), boot.dos, frac, plateau_range))
    lo, hi = percentile_interval(slopes, ci)
    return replace(fit, ci_low=lo, ci_high=hi, ci=ci, n_groups=boot.n_groups,
                   n_boot=int(np.isfinite(slopes).sum()))


def delta_threshold_scan(table: pd.DataFrame, fracs=(0.3, 0.4, 0.5, 0.6, 0.7), boot: DosBootstrap | None = None,
                         plateau_range=None, ci: float = 0.95) -> pd.DataFrame:
    """delta and its CI (``onset_fit``) for each threshold fraction, on the same resamples.

    Columns frac, delta, ci_low, ci_high (of delta; NaN without ``boot``), n_bins
    (pressure bins with an onset); delta NaN where fewer than 2 bins have one.
    """
    rows = []
    for frac in fracs:
        row = {"frac": float(frac), "delta": np.nan, "ci_low": np.nan, "ci_high": np.nan,
               "n_bins": int(onsets_by_bin(table, frac, plateau_range).omega_star.notna().sum())}
        if row["n_bins"] >= 2:
            fit = onset_fit(table, boot, frac, plateau_range, ci)
            row.update(delta=-fit.exponent, ci_low=-fit.ci_high, ci_high=-fit.ci_low)
        rows.append(row)
    return pd.DataFrame(rows)
