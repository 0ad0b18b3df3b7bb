"""Spectra of N = T^t T: omega_min, full spectra, the density of states D(omega)
on a log grid, averages within pressure bins, the rescaled axis omega p^delta
and the plateau onset omega* (Fig. 2).

omega = sqrt(eigenvalue of N) (dimensionless, units xi0 = gammadot = d = 1).
D(omega) is normalised per mode: the integral over all omega of D is the
fraction of modes inside the grid (1 when the grid covers the spectrum); zero
modes (eigenvalue <= ``zero_tol``) are left out of D and counted separately.
"""
from __future__ import annotations

import numpy as np
import pandas as pd
import scipy.linalg as sla
import scipy.sparse as sp

from jamflow.analysis.fits import power_law_fit
from jamflow.analysis.prune import lowest_mode


def omega_min(T: sp.spmatrix) -> float:
    """Lowest frequency of N = T^t T by shift-invert Lanczos (no dense diagonalisation)."""
    T = sp.csc_matrix(T)
    return float(np.sqrt(max(lowest_mode((T.T @ T).tocsc(), T).lam, 0.0)))


def full_spectrum(T: sp.spmatrix) -> np.ndarray:
    """All eigenvalues of N = T^t T, ascending (dense eigvalsh; Nc^3 work)."""
    T = sp.csc_matrix(T)
    return sla.eigvalsh((T.T @ T).toarray())


def log_grid(omega_lo: float = 1e-4, omega_hi: float = 3.0, n_bins: int = 60) -> np.ndarray:
    """Bin edges (n_bins + 1,) log-spaced in omega."""
    return np.geomspace(omega_lo, omega_hi, n_bins + 1)


def density_of_states(eigenvalues, edges: np.ndarray, zero_tol: float = 1e-12) -> tuple[np.ndarray, int]:
    """D(omega) (len(edges) - 1,) of one or several spectra pooled, and the number of zero modes.

    eigenvalues: array or list of arrays of eigenvalues of N.
    """
    lam = np.concatenate([np.ravel(e) for e in eigenvalues]) if isinstance(eigenvalues, (list, tuple)) \
        else np.ravel(eigenvalues)
    zero = lam <= zero_tol
    omega = np.sqrt(lam[~zero])
    counts, _ = np.histogram(omega, bins=edges)
    return counts / (max(lam.size, 1) * np.diff(edges)), int(zero.sum())


def binned_dos(spectra: list, p: np.ndarray, p_edges: np.ndarray, edges: np.ndarray,
               delta: float = 0.35, zero_tol: float = 1e-12) -> pd.DataFrame:
    """D(omega) averaged over the configurations in each pressure bin.

    spectra: list of eigenvalue arrays (one per configuration); p: (n_conf,)
    pressures; p_edges: pressure bin edges. Long table with columns p_bin, p_lo,
    p_hi, p_mean, n_configs, n_zero_modes, omega_lo, omega_hi, omega (geometric
    bin centre), dos, omega_rescaled = omega * p_mean ** delta, delta.
    """
    p = np.asarray(p, dtype=np.float64)
    which = np.digitize(p, p_edges) - 1
    centres = np.sqrt(edges[:-1] * edges[1:])
    tables = []
    for b in range(len(p_edges) - 1):
        members = np.flatnonzero(which == b)
        if members.size == 0:
            continue
        dos, n_zero = density_of_states([spectra[k] for k in members], edges, zero_tol)
        p_mean = float(p[members].mean())
        tables.append(pd.DataFrame({
            "p_bin": b, "p_lo": p_edges[b], "p_hi": p_edges[b + 1], "p_mean": p_mean,
            "n_configs": members.size, "n_zero_modes": n_zero, "omega_lo": edges[:-1], "omega_hi": edges[1:],
            "omega": centres, "dos": dos, "omega_rescaled": centres * p_mean**delta, "delta": delta}))
    return pd.concat(tables, ignore_index=True) if tables else pd.DataFrame()


def plateau_onset(omega: np.ndarray, dos: np.ndarray, frac: float = 0.5,
                  plateau_range: tuple[float, float] = (0.3, 1.5)) -> float:
    """Plateau onset omega* of one D(omega) curve (log-grid centres ``omega``).

    Criterion: the plateau level is the median of D over omega in
    ``plateau_range``; starting at the lowest bin of that range and walking down
    in omega, omega* is where D first drops below ``frac`` x plateau level
    (log-linear interpolation between the two bins). Isolated low-frequency peaks
    below omega* (the omega_min mode) are thereby ignored. NaN when D never drops.
    """
    omega = np.asarray(omega, dtype=np.float64)
    dos = np.asarray(dos, dtype=np.float64)
    in_range = (omega >= plateau_range[0]) & (omega <= plateau_range[1])
    if not in_range.any():
        return float("nan")
    level = float(np.median(dos[in_range]))
    threshold = frac * level
    start = int(np.flatnonzero(in_range)[0])
    for k in range(start, 0, -1):
        if dos[k - 1] < threshold <= dos[k]:
            t = (threshold - dos[k - 1]) / (dos[k] - dos[k - 1])
            return float(np.exp(np.log(omega[k - 1]) + t * (np.log(omega[k]) - np.log(omega[k - 1]))))
    return float("nan")


def onsets_by_bin(table: pd.DataFrame, frac: float = 0.5, plateau_range=(0.3, 1.5)) -> pd.DataFrame:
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
