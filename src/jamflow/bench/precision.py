"""Numerical stress test of the contact operator N = T^t T near jamming.

For a contact network (T: (N*D, Nc), |r>, |gamma> of shape (Nc,)) three answers
for p = -<r|N^-1|gamma>/(D Omega) and omega_min^2 = lowest eigenvalue of N are
compared:

- ``sparse``: what ``prune.analyze_operator`` reports in float64 (SuperLU on N
  with one refinement step; Lanczos shift-invert with a Rayleigh quotient
  ||T v||^2; also its deflated p);
- ``dense``: float64 dense eigendecomposition of N (``numpy.linalg.eigh``),
  p as the spectral sum -sum_k <r|v_k><v_k|gamma> / (lambda_k D Omega);
- ``reference``: Householder QR of T in ``numpy.longdouble`` (x86 80-bit,
  eps = 1.1e-19) and inverse iteration with R, treating the float64 T as exact
  data. QR works on T, not on N, so its error grows like eps_ld sqrt(cond N)
  instead of eps cond N: it stays a valid reference far past the point where
  the float64 N-based methods fail (error ~ 1e-16 cond N).

Units: d = 1, xi0 = gammadot = 1; p in xi0 gammadot d^(2-D); omega_min^2
dimensionless; cond = lambda_max / omega_min^2 (dimensionless).

Families of networks (``pruned_networks``, ``approach_networks``,
``ring_network``): pruned jammed states (m weakest contacts removed, delta
z = 2 m / N'), the force-bearing networks of the last engine steps before a shear
jam (p diverging), and an engineered near-straight ring of disks (``ring_network``) whose
condition number ~ 1/delta^2 is dialled at will.
"""
from __future__ import annotations

import collections
from dataclasses import dataclass

import numpy as np
import pandas as pd
import scipy.sparse as sp

from jamflow.analysis.prune import COND_MAX_FLOAT64, analyze_operator, jammed_network
from jamflow.core.network import build_T, coordination
from jamflow.engine.blas_threads import pinned_blas

LD = np.longdouble
EPS_LD = float(np.finfo(LD).eps)
REL_TOL = 1e-6  # agreement required between float64 and the reference (relative)
INVERSE_ITERATIONS = 200
SELF_STRESS_COND = 1e25  # cond beyond any float64 meaning: an exact self-stress


@dataclass(frozen=True)
class Net:
    """A contact network to analyse: T (N*D, Nc) sparse, r and gamma (Nc,) [d],
    volume Omega [d^D], dim D, and labels (family, system, seed, m, delta_z, p_engine)."""

    T: sp.spmatrix
    r: np.ndarray
    gamma: np.ndarray
    volume: float
    dim: int
    labels: dict


# -- longdouble linear algebra (small dense systems only) ----------------------------------------

def householder_r(A: np.ndarray) -> np.ndarray:
    """Upper-triangular R (n, n) of A = QR (A: (m, n), m >= n), in the dtype of A."""
    A = np.array(A, copy=True)
    m, n = A.shape
    if m < n:
        raise ValueError(f"QR needs at least as many rows as columns, got {A.shape}")
    for k in range(n):
        x = A[k:, k]
        norm = np.sqrt(x @ x)
        if norm == 0:
            continue
        v = x.copy()
        v[0] += norm if x[0] >= 0 else -norm
        A[k:, k:] -= np.outer(v, (2 / (v @ v)) * (v @ A[k:, k:]))
    return np.triu(A[:n, :n])


def solve_upper(R: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x with R x = b (R upper triangular, back substitution in R's dtype)."""
    n = R.shape[0]
    x = np.zeros(n, dtype=R.dtype)
    for i in range(n - 1, -1, -1):
        x[i] = (b[i] - R[i, i + 1:] @ x[i + 1:]) / R[i, i]
    return x


def solve_lower(L: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x with L x = b (L lower triangular, forward substitution in L's dtype)."""
    return solve_upper(L[::-1, ::-1], b[::-1])[::-1]


def normal_solve(R: np.ndarray, b: np.ndarray) -> np.ndarray:
    """N^-1 b for N = R^t R (R from ``householder_r`` of T)."""
    return solve_upper(R, solve_lower(R.T, b))


def reference(T: sp.spmatrix, r: np.ndarray, gamma: np.ndarray, volume: float, dim: int,
              v0: np.ndarray | None = None) -> dict:
    """Longdouble reference: p_ref, omega_min2_ref (inverse iteration with R from
    QR of T, started from ``v0``), and a flag ``ref_ok`` (R has no zero pivot)."""
    Tl = np.asarray(T.toarray(), dtype=LD)
    R = householder_r(Tl)
    if np.any(np.diag(R) == 0):
        return dict(ref_ok=False, p_ref=np.nan, omega_min2_ref=np.nan)
    x = normal_solve(R, np.asarray(gamma, dtype=LD))
    p_ref = -(np.asarray(r, dtype=LD) @ x) / LD(dim * volume)
    v = np.asarray(v0 if v0 is not None else np.ones(R.shape[0]), dtype=LD)
    v /= np.sqrt(v @ v)
    lam = np.inf
    for _ in range(INVERSE_ITERATIONS):
        v = normal_solve(R, v)
        v /= np.sqrt(v @ v)
        Rv = R @ v
        new = Rv @ Rv
        if abs(new - lam) <= 4 * EPS_LD * new:
            lam = new
            break
        lam = new
    return dict(ref_ok=True, p_ref=float(p_ref), omega_min2_ref=float(lam))


def dense_float64(T: sp.spmatrix, r: np.ndarray, gamma: np.ndarray, volume: float, dim: int) -> dict:
    """Float64 dense eigendecomposition of N: omega_min2_dense, cond_dense, p_dense
    (spectral sum; NaN when an eigenvalue is <= 0) and the eigenvector v_dense (Nc,)."""
    Td = T.toarray()
    lam, V = np.linalg.eigh(Td.T @ Td)
    cond = lam[-1] / lam[0] if lam[0] > 0 else np.inf
    p = -float((r @ V) @ ((V.T @ gamma) / lam)) / (dim * volume) if lam[0] > 0 else np.nan
    return dict(omega_min2_dense=float(lam[0]), cond_dense=float(cond), p_dense=p, v_dense=V[:, 0])


def _rel(a, b) -> float:
    return float(abs(a - b) / abs(b)) if np.isfinite(a) and np.isfinite(b) and b != 0 else np.inf


def compare(net: Net) -> dict:
    """One row: the sparse, dense and reference answers for ``net`` and their
    relative differences err_* = |x - x_ref| / |x_ref|; ``agree`` when the sparse
    float64 p and omega_min^2 are within REL_TOL of the reference."""
    sparse, _ = analyze_operator(net.T, net.r, net.gamma, net.volume, net.dim, singular_tol=0.0,
                                 cond_max=np.inf)
    dense = dense_float64(net.T, net.r, net.gamma, net.volume, net.dim)
    ref = reference(net.T, net.r, net.gamma, net.volume, net.dim, v0=dense.pop("v_dense"))
    row = dict(net.labels)
    row.update(Nc=int(net.T.shape[1]), cond=sparse["cond"], cond_dense=dense["cond_dense"],
               p_sparse=sparse["p"], p_deflated=sparse["p_deflated"], p_dense=dense["p_dense"],
               p_ref=ref["p_ref"], omega_min2_sparse=sparse["omega_min2"],
               omega_min2_dense=dense["omega_min2_dense"], omega_min2_ref=ref["omega_min2_ref"],
               ref_ok=ref["ref_ok"])
    for name in ("p_sparse", "p_deflated", "p_dense"):
        row[f"err_{name}"] = _rel(row[name], row["p_ref"])
    for name in ("omega_min2_sparse", "omega_min2_dense"):
        row[f"err_{name}"] = _rel(row[name], row["omega_min2_ref"])
    row["agree"] = bool(row["err_p_sparse"] <= REL_TOL and row["err_omega_min2_sparse"] <= REL_TOL)
    row["flagged"] = bool(row["cond"] > COND_MAX_FLOAT64)
    return row


# -- families of networks ----------------------------------------------------------------------

def m_ladder(nc: int) -> list[int]:
    """m = 0, 1, 2, 4, 8, ... below nc."""
    return [0] + [2**k for k in range(int(np.log2(max(nc - 1, 1))) + 1) if 2**k < nc]


def pruned_networks(state, labels: dict) -> list[Net]:
    """The jammed state and its constructed configurations for m in ``m_ladder``."""
    jn = jammed_network(state)
    out = []
    for m in m_ladder(jn.f0.size):
        keep = np.arange(m, jn.f0.size)
        out.append(Net(jn.T[:, keep], jn.r[keep], jn.gamma[keep], jn.volume, jn.dim,
                       dict(labels, family="pruned", m=m, delta_z=2.0 * m / jn.n_prime)))
    return out


class ApproachRecorder:
    """Progress hook of ``protocols.shear_to_jam`` keeping the force-bearing
    networks of the last ``keep`` force solves (the approach to the jam)."""

    def __init__(self, keep: int = 12):
        self.solves = collections.deque(maxlen=keep)

    def __call__(self, sim, p: float, target: float):
        last = sim.last
        bearing = last.result.forces > 0
        self.solves.append((p, last.pairs[bearing], last.r[bearing], last.dist[bearing], sim.n, sim.dim,
                            float(np.prod(sim.lengths))))

    def done(self):
        pass

    def networks(self, labels: dict) -> list[Net]:
        """Nets of the recorded solves (the jammed solve, p = 0, is skipped)."""
        out = []
        for k, (p, pairs, r, dist, n, dim, volume) in enumerate(self.solves):
            if p <= 0 or pairs.shape[0] == 0:
                continue
            coord = coordination(pairs, n, dim)
            T = build_T(pairs, r / dist[:, None], n).tocsc()
            out.append(Net(T, dist, r[:, 0] * r[:, 1] / dist, volume, dim,
                           dict(labels, family="approach", step=k - len(self.solves), p_engine=p,
                                delta_z=coord.delta_z)))
        return out


def jam_with_approach(dim: int, n: int, phi: float, seed: int, max_strain: float = 5.0, keep: int = 12):
    """Shear-jam a fresh isotropic packing; returns (State, attrs, ApproachRecorder)."""
    from jamflow.engine.packing import isotropic_packing
    from jamflow.engine.protocols import shear_to_jam
    from jamflow.engine.simulation import EngineConfig, Simulation

    x, radii, box, _ = isotropic_packing(dim, n, phi, seed)
    rec = ApproachRecorder(keep)
    state, attrs, _ = shear_to_jam(Simulation(x, radii, box, EngineConfig()), 0.0, max_strain, rec)
    return state, attrs, rec


RING_S = np.array([0.0, 1.1, 1.9, 3.2, 4.0])  # positions along the ring [d], period 5
RING_LIFT = np.array([0.0, 1.0, 0.3, -0.7, 0.0])


def ring_network(delta: float) -> Net:
    """An engineered near-jammed network: five disks on a ring that wraps the
    periodic square box once along its anti-diagonal (period 5 d, L = 5/sqrt 2;
    contacts i, i+1 and 0, 4 across the corner). Straight (delta = 0) the ring
    carries a positive self-stress that resists shear, <gamma|f0> != 0, like a
    one-chain shear-jammed state; moving the disks by delta * RING_LIFT normal to
    the ring makes N invertible with omega_min^2 ~ delta^2, so cond N ~ 1/delta^2
    and p ~ 1/delta^2."""
    e = np.array([1.0, -1.0]) / np.sqrt(2.0)  # compressed by +x shear: p > 0
    x = RING_S[:, None] * e + (delta * RING_LIFT)[:, None] * np.array([-e[1], e[0]])
    pairs = np.array([[0, 1], [1, 2], [2, 3], [3, 4], [0, 4]])
    r = x[pairs[:, 1]] - x[pairs[:, 0]]
    r[-1] -= 5.0 * e  # 0 -> image of 4 one period back
    dist = np.linalg.norm(r, axis=1)
    T = build_T(pairs, r / dist[:, None], 5).tocsc()
    return Net(T, dist, r[:, 0] * r[:, 1] / dist, 12.5, 2, dict(family="ring", system="ring", delta=delta))


# -- the benchmark ------------------------------------------------------------------------------

@pinned_blas()
def run(systems, seeds, deltas=tuple(10.0 ** -np.arange(1, 10.5, 0.5)), keep: int = 12) -> pd.DataFrame:
    """Rows of ``compare`` for every system (dim, n, phi) x seed (pruned + approach
    families) and the ring at every delta."""
    rows = []
    for dim, n, phi in systems:
        for seed in seeds:
            state, attrs, rec = jam_with_approach(dim, n, phi, seed, keep=keep)
            labels = dict(system=f"D{dim}_N{n}_phi{phi:g}", seed=seed)
            if not attrs["jammed"]:
                continue
            for net in pruned_networks(state, labels) + rec.networks(labels):
                rows.append(compare(net))
    rows += [compare(ring_network(d)) for d in deltas]
    return pd.DataFrame(rows)


def summarize(table: pd.DataFrame) -> dict:
    """Thresholds measured on ``table`` (rows of ``compare``).

    err_per_cond: max of err_p_sparse / cond over rows with 1e3 <= cond <= 1e16 (the
    direct float64 p errs by about this times cond); cond_at_tol = REL_TOL /
    err_per_cond; cond_all_agree: the largest cond below which every row agrees;
    cond_first_disagree: the smallest cond of a disagreeing row. On the pruned
    states (m >= 1): the smallest delta z, the largest cond and error, and from a
    log-log fit cond ~ delta_z^slope the delta z where cond reaches cond_at_tol
    and COND_MAX_FLOAT64 (an extrapolation to larger systems)."""
    ok = table[table.ref_ok & np.isfinite(table.cond)].sort_values("cond")
    bad = ok[~ok.agree]
    first_bad = float(bad.cond.min()) if len(bad) else np.inf
    window = ok[(ok.cond >= 1e3) & (ok.cond <= 1e16)]
    per_cond = float((window.err_p_sparse / window.cond).max()) if len(window) else np.nan
    out = dict(rel_tol=REL_TOL, cond_max_float64=COND_MAX_FLOAT64, err_per_cond=per_cond,
               cond_at_tol=REL_TOL / per_cond if per_cond > 0 else np.inf,
               cond_all_agree=float(ok.cond[ok.cond < first_bad].max()) if (ok.cond < first_bad).any() else np.nan,
               cond_first_disagree=first_bad)
    pruned = (table.family == "pruned") & (table.m >= 1) & np.isfinite(table.cond) if "m" in table else None
    pr = table[pruned] if pruned is not None else table.iloc[:0]
    if len(pr) >= 3:
        slope, icpt = np.polyfit(np.log(pr.delta_z), np.log(pr.cond), 1)

        def dz_at(cond):
            return float(np.exp((np.log(cond) - icpt) / slope))

        out.update(pruned_delta_z_min=float(pr.delta_z.min()), pruned_cond_max=float(pr.cond.max()),
                   pruned_worst_err_p=float(pr.err_p_sparse.max()), pruned_all_agree=bool(pr.agree.all()),
                   cond_dz_slope=float(slope), delta_z_at_tol=dz_at(out["cond_at_tol"]),
                   delta_z_at_cond_max=dz_at(COND_MAX_FLOAT64))
    for fam in ("pruned", "approach", "ring"):
        sub = table[table.family == fam]
        out[f"n_{fam}"] = int(len(sub))
        if fam == "approach" and len(sub):
            out["approach_cond_max"] = float(sub.cond.max())
            out["approach_p_max"] = float(sub.p_ref.max())
    return out


def markdown(table: pd.DataFrame, summary: dict) -> str:
    """A short report: thresholds and a per-family / per-decade table of worst errors."""
    lines = ["# Numerical stress of N = T^t T near jamming", "",
             f"Relative tolerance for agreement: {summary['rel_tol']:g}. Reference: longdouble QR of T "
             f"(eps {EPS_LD:.2g}). Refusal threshold (prune.COND_MAX_FLOAT64): cond > {summary['cond_max_float64']:g}.",
             "", "| quantity | value |", "| --- | --- |"]
    lines += [f"| {k} | {v:.4g} |" if isinstance(v, float) else f"| {k} | {v} |" for k, v in summary.items()]
    exact = (table.cond > SELF_STRESS_COND) | ~np.isfinite(table.cond) | ~table.ref_ok
    t = table[~exact].copy()
    t["decade"] = np.floor(np.log10(t.cond)).astype(int)
    lines += ["", "Worst relative error against the reference, by family and decade of cond:", "",
              "| family | log10 cond | rows | p sparse | p deflated | p dense | omega_min2 sparse | omega_min2 dense |",
              "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for (fam, dec), g in t.groupby(["family", "decade"]):
        errs = [g[c].max() for c in ("err_p_sparse", "err_p_deflated", "err_p_dense",
                                     "err_omega_min2_sparse", "err_omega_min2_dense")]
        lines.append(f"| {fam} | {dec} | {len(g)} | " + " | ".join(f"{e:.1e}" for e in errs) + " |")
    lines += ["", f"Networks with an exact self-stress (cond > {SELF_STRESS_COND:g}: the jammed states, m = 0): "
              f"{int(exact.sum())}; there omega_min^2 is rounding noise in every precision and prune flags them "
              "singular.", ""]
    return "\n".join(lines)
