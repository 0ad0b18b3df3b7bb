"""Constructed configurations (paper, "We next apply the following procedure";
docs/physics.md §4): remove the m weakest contacts of a shear-jammed state and
measure the pressure, the lowest mode of N and the Rayleigh bound of eq. (4).

Nothing moves: the pruned network keeps the positions of the jammed state.
Units: d = 1, xi0 = gammadot = 1. Forces f0~ are dimensionless (||f0~|| = 1);
p (= p_p d^(D-2)/(gammadot xi0)) and sigma (= eta) are in units of
xi0 gammadot d^(2-D); omega_min^2 is an eigenvalue of N (dimensionless).

Numerics (float64 throughout):
- N = T^t T of the remaining contacts is factored once per m by SuperLU with a
  symmetric ordering (``permc_spec="MMD_AT_PLUS_A"``, diagonal pivoting); the same
  factor gives p from eq. (2), f = -N^-1 |gamma>, and is the shift-invert operator
  of the Lanczos solver (``eigsh(sigma=0, which="LM", OPinv=...)``) for omega_min^2.
- omega_min^2 is reported as the Rayleigh quotient ||T v||^2 / ||v||^2 of the
  Lanczos eigenvector v, which keeps relative accuracy when the eigenvalue is
  tiny (its absolute floor is about (eps ||T||)^2 ~ 1e-31, not eps ||N||).
- N is declared *singular* when omega_min^2 <= ``singular_tol`` * lambda_max
  (Gershgorin bound), default 1e-12: then p, sigma, mu are NaN and the flag is
  set. A jammed state (m = 0) has an exact self-stress and is always singular.
- cond > ``COND_MAX_FLOAT64`` (1e10, measured by ``jamflow.bench.precision``) sets
  ``float64_unreliable`` and refuses the direct p, sigma, mu (NaN); p_deflated,
  accurate to ~eps sqrt(cond), is kept.
- p is also computed by a deflated solve (the lowest mode handled exactly,
  the rest by the factor): error ~ eps lambda_max / omega_2^2 instead of
  eps lambda_max / omega_min^2. ``p_rel_diff`` = |p - p_deflated| / |p| is the
  precision estimate; ``cond`` = lambda_max / omega_min^2 says where it runs out
  (relative error of the direct solve ~ 1e-16 cond).
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pandas as pd
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from jamflow.core import bounds
from jamflow.core.network import (
    build_network,
    contact_counts,
    coordination,
    remove_rattlers,
    stress,
)
from jamflow.core.state_file import State, read_state

SINGULAR_TOL = bounds.SINGULAR_TOL.default
# Above this cond = lambda_max / omega_min^2 the direct float64 solve N^-1 gamma is refused:
# ``float64_unreliable`` is set and p, sigma, mu are NaN (p_deflated is kept). Measured by
# jamflow.bench.precision against a longdouble QR reference: the direct p errs by <= 3e-17 cond,
# i.e. 1e-6 relative at cond ~ 3e10 (README, "Numerical stress and bad input").
COND_MAX_FLOAT64 = 1e10


def default_m_grid(nc: int, n_prime: int, m_dense: int = bounds.M_DENSE.default, n_log: int = bounds.N_LOG.default,
                   delta_z_max: float = bounds.DELTA_Z_MAX.default) -> np.ndarray:
    """m = 0, 1, ..., m_dense, then ``n_log`` log-spaced m up to delta z = delta_z_max.

    delta z = 2 m / N' (docs/physics.md §4), so m_max = delta_z_max N' / 2, capped at
    Nc - 1. Returns sorted unique int64 values.
    """
    m_max = int(min(nc - 1, np.floor(delta_z_max * n_prime / 2)))
    dense = np.arange(0, min(m_dense, m_max) + 1)
    if m_max <= m_dense:
        return dense.astype(np.int64)
    logs = np.unique(np.round(np.geomspace(m_dense, m_max, n_log)).astype(np.int64))
    return np.unique(np.concatenate([dense, logs])).astype(np.int64)


def m_for_delta_z(nc: int, n_prime: int, delta_z) -> list[int]:
    """The sorted distinct m (1 <= m <= Nc - 1) nearest to each requested delta z = 2 m / N'."""
    return sorted({min(max(1, round(dz * n_prime / 2)), nc - 1) for dz in delta_z})


@dataclass(frozen=True)
class JammedNetwork:
    """The non-rattler contact network of a jammed state, contacts sorted by f0~.

    T: (N*D, Nc~) csc, columns in the sorted order (weakest first). f0, r, gamma:
    (Nc~,) in that order. alive: (N,) non-rattler mask. n_prime: N'. dim, volume.
    pairs: (Nc~, 2) in sorted order.
    """

    T: sp.csc_matrix
    f0: np.ndarray
    r: np.ndarray
    gamma: np.ndarray
    pairs: np.ndarray
    alive: np.ndarray
    n_prime: int
    dim: int
    volume: float
    mu_star: float


SELF_STRESS_RTOL = 1e-6
"""A jammed state's forces f0~ must have unit norm and balance, |T f0~| <= this x |f0~| (the
engine's are balanced to ~1e-14; a relaxed soft packing to its relaxation tolerance)."""


def _check_self_stress(T: sp.spmatrix, f0: np.ndarray) -> None:
    """ValueError (one line) unless f0 (Nc,) is a unit-norm self-stress of T (N*D, Nc):
    pruning anything else measures nothing."""
    norm = float(np.linalg.norm(f0))
    if not abs(norm - 1.0) <= SELF_STRESS_RTOL:
        raise ValueError(f"the jammed state's forces have norm {norm:.6g}, not 1 (f0~ is a unit-norm self-stress)")
    balance = float(np.linalg.norm(T @ f0)) if f0.size else 0.0
    if balance > SELF_STRESS_RTOL * norm:
        raise ValueError(f"the jammed state's forces are not a self-stress: |T f0| / |f0| = {balance / norm:.3g}")


def jammed_network(state: State) -> JammedNetwork:
    """Remove rattlers of the jammed state and sort its contacts by f0~ (stable sort,
    ties broken by contact index). ValueError for a state that did not jam and when f0~ is
    not a unit-norm self-stress."""
    if state.attrs.get("jammed", True) is False:
        raise ValueError(f"not a shear-jammed state (outcome {state.attrs.get('outcome', 'unjammed')}): "
                         "its forces are not a self-stress, nothing to prune")
    alive, keep = remove_rattlers(state.pairs, state.n, state.dim)
    net = build_network(state.positions, state.pairs[keep], state.box)
    f0 = np.asarray(state.forces, dtype=np.float64)[keep]
    T = net.T().tocsc()
    _check_self_stress(T, f0)
    order = np.argsort(f0, kind="stable")
    T = T[:, order]
    st = stress(net, f0) if net.n_contacts else None
    return JammedNetwork(T=T.tocsc(), f0=f0[order], r=net.dist[order], gamma=net.gamma[order],
                         pairs=net.pairs[order], alive=alive, n_prime=int(alive.sum()), dim=state.dim,
                         volume=state.box.volume, mu_star=st.mu if st else float("nan"))


def factor_spd(N: sp.spmatrix):
    """SuperLU factor of a symmetric (semi-)definite sparse matrix with a symmetric
    ordering; None when SuperLU finds it exactly singular."""
    try:
        return spla.splu(sp.csc_matrix(N), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                         options={"SymmetricMode": True})
    except RuntimeError:
        return None


def gershgorin_max(N: sp.spmatrix) -> float:
    """Upper bound on the largest eigenvalue: max_a sum_b |N_ab|."""
    return float(np.abs(N).sum(axis=1).max()) if N.shape[0] else 0.0


@dataclass
class LowestMode:
    """Lowest eigenpair of N: lam (Rayleigh quotient ||T v||^2, v normalised),
    v (Nc,), iterations (operator applications)."""

    lam: float
    v: np.ndarray
    iterations: int


def lowest_mode(N: sp.spmatrix, T: sp.spmatrix, lu=None, v0: np.ndarray | None = None,
                shift: float = 0.0, tol: float = 0.0) -> LowestMode:
    """omega_min^2 and its eigenvector by shift-invert Lanczos around ``-shift``.

    lu: factor of N + shift I (computed when None). shift > 0 keeps the operator
    definite when N is singular. Tiny systems (Nc <= 3) use dense eigh. Without v0
    Lanczos starts from a fixed pseudo-random vector (seeded by Nc), so the same
    input gives the same bits in every call and process.
    """
    n = N.shape[0]
    if n <= 3:
        w, V = np.linalg.eigh(N.toarray())
        v = V[:, 0]
    else:
        if lu is None:
            lu = factor_spd(N + shift * sp.identity(n, format="csc"))
        count = [0]

        def solve(b):
            count[0] += 1
            return lu.solve(np.asarray(b, dtype=np.float64).ravel())

        op = spla.LinearOperator((n, n), matvec=solve, dtype=np.float64)
        if v0 is None:  # ARPACK's own random start differs from call to call: results would too
            v0 = np.random.default_rng(n).standard_normal(n)
        _, V = spla.eigsh(N, k=1, sigma=-shift, which="LM", OPinv=op, v0=v0, tol=tol)
        v = V[:, 0]
    v = v / np.linalg.norm(v)
    Tv = T @ v
    return LowestMode(lam=float(Tv @ Tv), v=v, iterations=count[0] if n > 3 else 0)


def solve_refined(N: sp.spmatrix, lu, b: np.ndarray) -> tuple[np.ndarray, float]:
    """x = N^-1 b with one step of iterative refinement; returns (x, ||N x - b|| / ||b||)."""
    x = lu.solve(b)
    x += lu.solve(b - N @ x)
    nb = np.linalg.norm(b)
    return x, float(np.linalg.norm(N @ x - b) / nb) if nb > 0 else 0.0


def deflated_solve(lu, mode: LowestMode, b: np.ndarray) -> np.ndarray:
    """N^-1 b with the lowest mode treated exactly: (<v|b>/lam) v + P N^-1 P b, P = 1 - |v><v|."""
    v = mode.v
    c = float(v @ b)
    y = lu.solve(b - c * v)
    y -= (v @ y) * v
    return (c / mode.lam) * v + y


def analyze_operator(T: sp.spmatrix, r: np.ndarray, gamma: np.ndarray, volume: float, dim: int,
                     singular_tol: float = SINGULAR_TOL, v0: np.ndarray | None = None,
                     want_spectrum: bool = False, cond_max: float = COND_MAX_FLOAT64) -> tuple[dict, LowestMode]:
    """p, sigma, mu, omega_min of the contact network with operator T (N*D, Nc).

    r, gamma: (Nc,) contact lengths [d] and affine shear rates [d]; volume Omega
    [d^D]. Forces f = -N^-1 gamma (all contacts closed, xi0 = gammadot = 1);
    p = <r|f>/(D Omega), sigma = -<gamma|f>/Omega. Returns (record, lowest mode);
    the record holds Nc, singular, omega_min2, omega_min, proj_gamma, lam_max_bound,
    cond, eig_iterations, p, p_residual, p_deflated, p_rel_diff, sigma, mu and,
    when ``want_spectrum``, "spectrum": all eigenvalues of N (dense eigvalsh).
    cond > ``cond_max`` sets float64_unreliable and p, sigma, mu to NaN.
    """
    T = sp.csc_matrix(T)
    N = (T.T @ T).tocsc()
    lam_max = gershgorin_max(N)
    lu = factor_spd(N)
    shift = 0.0
    if lu is None:  # exactly singular for SuperLU: shift off zero for the eigensolver
        shift = max(singular_tol, 1e-15) * max(lam_max, 1e-300) * 1e3  # N + shift I must factor
    mode = lowest_mode(N, T, lu=None if shift else lu, v0=v0, shift=shift)
    singular = bool(lu is None or mode.lam <= singular_tol * lam_max)
    cond = lam_max / mode.lam if mode.lam > 0 else float("inf")
    norm_g = np.linalg.norm(gamma)
    nan = float("nan")
    rec = dict(
        Nc=N.shape[0], singular=singular, omega_min2=mode.lam, omega_min=float(np.sqrt(max(mode.lam, 0.0))),
        proj_gamma=float(abs(mode.v @ gamma) / norm_g) if norm_g > 0 else nan,
        lam_max_bound=lam_max, cond=cond, float64_unreliable=bool(cond > cond_max),
        eig_iterations=mode.iterations, p=nan, p_residual=nan, p_deflated=nan, p_rel_diff=nan,
        sigma=nan, mu=nan,
    )
    if not singular:
        x, res = solve_refined(N, lu, gamma)
        xd = deflated_solve(lu, mode, gamma)
        p = -float(r @ x) / (dim * volume)
        p_def = -float(r @ xd) / (dim * volume)
        sigma = float(gamma @ x) / volume
        rec.update(p=p, p_residual=res, p_deflated=p_def, p_rel_diff=abs(p - p_def) / abs(p) if p else nan,
                   sigma=sigma, mu=sigma / p if p != 0 else nan)
        if rec["float64_unreliable"]:
            rec.update(p=nan, sigma=nan, mu=nan)
    if want_spectrum:
        rec["spectrum"] = sla.eigvalsh(N.toarray())
    return rec, mode


def _row(jn: JammedNetwork, m: int, singular_tol: float, v0, want_spectrum: bool) -> tuple[dict, LowestMode]:
    keep_idx = np.arange(m, jn.f0.size)
    T = jn.T[:, keep_idx]
    rec, mode = analyze_operator(T, jn.r[keep_idx], jn.gamma[keep_idx], jn.volume, jn.dim,
                                 singular_tol, v0, want_spectrum)
    f0 = jn.f0[keep_idx]
    F0 = T @ f0
    counts = contact_counts(jn.pairs[keep_idx], jn.alive.size)
    coord = coordination(jn.pairs[keep_idx], jn.alive.size, jn.dim, n_nonrattlers=jn.n_prime)
    row = dict(m=m, N_prime=jn.n_prime, z=coord.z, z_c=coord.z_c, delta_z=coord.delta_z)
    row.update(rec)
    row.update(rayleigh_bound=float(F0 @ F0 / (f0 @ f0)), F0_norm2=float(F0 @ F0), f0_norm2=float(f0 @ f0),
               f_star=float(jn.f0[m - 1]) if m > 0 else 0.0,
               n_underconstrained=int(np.sum(jn.alive & (counts < jn.dim + 1))))
    return row, mode


def prune_state(state: State, m_grid=None, spectra_m=None, spectra: dict | None = None,
                singular_tol: float = SINGULAR_TOL, warm_start: bool = True) -> pd.DataFrame:
    """Table of constructed configurations of one jammed state, one row per m.

    Rattlers of the jammed state are removed first; N' is kept for z (delta z =
    2 m / N'). m_grid: iterable of m (default ``default_m_grid``); values with
    m >= Nc~ are dropped. spectra_m: m values whose full spectrum (dense eigvalsh)
    is stored in the dict ``spectra`` as {m: eigenvalues (Nc,)}. warm_start: start
    Lanczos at m from the eigenvector at the previous m (restricted).

    Columns: m, Nc, N_prime, z, z_c, delta_z, singular, p, p_residual, p_deflated,
    p_rel_diff, sigma, mu, omega_min2, omega_min, proj_gamma = |<v|gamma>|/||gamma||,
    rayleigh_bound = <f0|N|f0>/<f0|f0>, F0_norm2 = ||T f0||^2, f0_norm2, f_star (the
    largest removed f0~ component), n_underconstrained (non-rattlers of the jammed
    state left with < D+1 contacts), lam_max_bound, cond, eig_iterations, seconds.
    """
    jn = jammed_network(state)
    nc = jn.f0.size
    if nc == 0:
        raise ValueError("no contacts between non-rattlers: not a jammed state, nothing to prune")
    grid = default_m_grid(nc, jn.n_prime) if m_grid is None else np.unique(np.asarray(list(m_grid), dtype=np.int64))
    grid = grid[(grid >= 0) & (grid < nc)]
    wanted = set() if spectra_m is None else {int(m) for m in np.ravel(spectra_m)}
    rows, prev_v, prev_m = [], None, None
    for m in grid:
        t0 = time.perf_counter()
        v0 = None
        if warm_start and prev_v is not None:
            v0 = prev_v[m - prev_m:]
            v0 = v0 if np.linalg.norm(v0) > 1e-3 else None
        row, mode = _row(jn, int(m), singular_tol, v0, int(m) in wanted)
        if "spectrum" in row:
            spectrum = row.pop("spectrum")
            if spectra is not None:
                spectra[int(m)] = spectrum
        row["seconds"] = time.perf_counter() - t0
        prev_v, prev_m = mode.v, m
        rows.append(row)
    df = pd.DataFrame(rows)
    df.insert(len(df.columns) - 1, "mu_star", jn.mu_star)
    return df


def prune_file(path, m_grid=None, spectra_m=None, group: str = "state",
               singular_tol: float = SINGULAR_TOL, warm_start: bool = True) -> tuple[pd.DataFrame, dict, dict]:
    """Prune the jammed state in ``path``. Returns (table, spectra {m: eigenvalues},
    state attrs incl. jammed / jam_strain / long_enough when present)."""
    _, state = read_state(path, group)
    spectra: dict = {}
    df = prune_state(state, m_grid, spectra_m=spectra_m, spectra=spectra,
                     singular_tol=singular_tol, warm_start=warm_start)
    for key in ("jammed", "jam_strain", "long_enough"):
        if key in state.attrs:
            df[key] = state.attrs[key]
    return df, spectra, dict(state.attrs)
