"""Contact network: the operator T, the vectors |r> and |gamma>, N = T^t T,
rattlers, coordination and stresses.

Conventions (docs/physics.md §2): contact a = (i, j) with i < j, r_a = x_j - x_i
(minimum image), n_a = r_a / |r_a|. A repulsive force f_a >= 0 pushes j along
+n_a and i along -n_a, so column a of T holds -n_a in particle i's block and
+n_a in particle j's block, and the net forces are F = T f (shape (N*D,)).
Units: d = 1, xi0 = 1, gammadot = 1.
"""
from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np
import scipy.sparse as sp

from jamflow.core.geometry import Box, separations


@dataclass(frozen=True)
class Network:
    """Geometry of a set of contacts.

    pairs: (Nc, 2) int64, i < j. r: (Nc, D) separations [d]. dist: (Nc,) |r_a|.
    n: (Nc, D) unit normals. n_particles: N. box: the Box used.
    """

    pairs: np.ndarray
    r: np.ndarray
    dist: np.ndarray
    n: np.ndarray
    n_particles: int
    box: Box

    @property
    def dim(self) -> int:
        return self.box.dim

    @property
    def n_contacts(self) -> int:
        return int(self.pairs.shape[0])

    @property
    def gamma(self) -> np.ndarray:
        """|gamma>, (Nc,): d|r_a|/d(strain) under affine shear = r_x r_y / |r| [d]."""
        return self.r[:, 0] * self.r[:, 1] / self.dist

    def T(self) -> sp.csr_matrix:
        """Sparse T, shape (N*D, Nc)."""
        return build_T(self.pairs, self.n, self.n_particles)

    def N(self) -> sp.csc_matrix:
        """Sparse N = T^t T, shape (Nc, Nc), symmetric positive semi-definite."""
        return contact_operator(self.pairs, self.n, self.n_particles)


def check_pairs(pairs: np.ndarray, n_particles: int) -> np.ndarray:
    """Validate a contact list: (Nc, 2) int64, 0 <= i < j < N, unique rows."""
    pairs = np.asarray(pairs)
    if pairs.size == 0:
        return np.zeros((0, 2), dtype=np.int64)
    if pairs.ndim != 2 or pairs.shape[1] != 2:
        raise ValueError(f"contact pairs must have shape (Nc, 2), got {pairs.shape}")
    if not np.issubdtype(pairs.dtype, np.integer):
        raise ValueError("contact pairs must be integers")
    pairs = pairs.astype(np.int64)
    if np.any(pairs[:, 0] >= pairs[:, 1]):
        raise ValueError("contact pairs must satisfy i < j")
    if pairs.min() < 0 or pairs.max() >= n_particles:
        raise ValueError(f"contact pairs refer to particles outside 0..{n_particles - 1}")
    if np.unique(pairs, axis=0).shape[0] != pairs.shape[0]:
        raise ValueError("contact pairs contain duplicates")
    return pairs


def build_network(positions: np.ndarray, pairs: np.ndarray, box: Box) -> Network:
    """Network of the given contacts at the given positions (N, D)."""
    n_particles = positions.shape[0]
    pairs = check_pairs(pairs, n_particles)
    r = separations(positions, pairs, box)
    dist = np.linalg.norm(r, axis=1)
    n = r / dist[:, None] if pairs.shape[0] else r.copy()
    return Network(pairs=pairs, r=r, dist=dist, n=n, n_particles=n_particles, box=box)


def build_T(pairs: np.ndarray, normals: np.ndarray, n_particles: int) -> sp.csr_matrix:
    """T (N*D, Nc) from contact pairs (Nc, 2) and unit normals (Nc, D)."""
    nc, dim = normals.shape
    cols = np.repeat(np.arange(nc), 2 * dim)
    rows = np.empty((nc, 2, dim), dtype=np.int64)
    comp = np.arange(dim)
    rows[:, 0, :] = pairs[:, 0, None] * dim + comp
    rows[:, 1, :] = pairs[:, 1, None] * dim + comp
    vals = np.empty((nc, 2, dim))
    vals[:, 0, :] = -normals
    vals[:, 1, :] = normals
    return sp.csr_matrix((vals.ravel(), (rows.ravel(), cols)), shape=(n_particles * dim, nc))


@nb.njit(cache=True)
def _incidence(pairs, n_particles):
    """CSR-like lists of the contacts of each particle: (start (N+1,), contact, sign)."""
    nc = pairs.shape[0]
    count = np.zeros(n_particles + 1, dtype=np.int64)
    for a in range(nc):
        count[pairs[a, 0] + 1] += 1
        count[pairs[a, 1] + 1] += 1
    start = np.cumsum(count)
    fill = start[:-1].copy()
    contact = np.empty(2 * nc, dtype=np.int64)
    sign = np.empty(2 * nc)
    for a in range(nc):
        for side in range(2):
            i = pairs[a, side]
            contact[fill[i]] = a
            sign[fill[i]] = -1.0 if side == 0 else 1.0
            fill[i] += 1
    return start, contact, sign


@nb.njit(cache=True)
def _operator_csc(pairs, normals, n_particles):
    """N = T^t T of the contacts as CSC arrays (indptr, indices, data), rows
    sorted within each column: N_aa = 2 and, for contacts a != b sharing one
    particle, N_ab = (+-n_a).(+-n_b). Filled row by row in increasing order, each
    row b scattered into the columns of the contacts at its two particles, so
    every column receives its rows sorted (a pair of particles shares at most one
    contact, so no row appears twice; 180 against 260 us for a merge of the
    particles' contact lists at 3D N = 1000, Nc = 2289)."""
    start, contact, sign = _incidence(pairs, n_particles)
    nc = pairs.shape[0]
    indptr = np.zeros(nc + 1, dtype=np.int32)  # int32: scipy.sparse keeps them without a copy
    for a in range(nc):
        i, j = pairs[a, 0], pairs[a, 1]
        indptr[a + 1] = indptr[a] + (start[i + 1] - start[i]) + (start[j + 1] - start[j]) - 1
    indices = np.empty(indptr[nc], dtype=np.int32)
    data = np.empty(indptr[nc])
    fill = indptr[:-1].copy()  # next free slot of each column
    for b in range(nc):
        for side in range(2):
            sign_b = -1.0 if side == 0 else 1.0
            p = pairs[b, side]
            for q in range(start[p], start[p + 1]):
                a = contact[q]
                if a == b and side == 0:
                    continue  # the diagonal, once (b is in the lists of both its particles)
                t = fill[a]
                fill[a] = t + 1
                indices[t] = b
                data[t] = operator_entry(normals, a, b, sign[q] * sign_b)
    return indptr, indices, data


@nb.njit(cache=True)
def operator_entry(normals, a, b, sign):
    """N_ab: 2 on the diagonal (a == b), else sign (n_a . n_b) for contacts a, b sharing one
    particle (sign: the product of their signs in T there), the components summed in order.
    The one formula of every assembly of N (here and in jamflow.core.contact_operator)."""
    if a == b:
        return 2.0
    dot = 0.0
    for k in range(normals.shape[1]):
        dot += normals[a, k] * normals[b, k]
    return sign * dot


@nb.njit(cache=True)
def _dense_from_csc(indptr, indices, data):
    n = indptr.shape[0] - 1
    out = np.zeros((n, n))
    for a in range(n):
        for t in range(indptr[a], indptr[a + 1]):
            out[indices[t], a] = data[t]
    return out


def contact_operator(pairs: np.ndarray, normals: np.ndarray, n_particles: int, dense: bool = False):
    """N = T^t T (Nc, Nc) assembled directly from pairs (Nc, 2) and unit normals
    (Nc, D): N_ab = sum over shared particles of (+-n_a).(+-n_b), so N_aa = 2 (the
    normals must be unit vectors). Sparse CSC, or a dense ndarray when ``dense``."""
    nc = pairs.shape[0]
    indptr, indices, data = _operator_csc(np.ascontiguousarray(pairs, dtype=np.int64),
                                          np.ascontiguousarray(normals, dtype=np.float64), n_particles)
    if dense:
        return _dense_from_csc(indptr, indices, data)
    out = sp.csc_matrix((data, indices, indptr), shape=(nc, nc))
    out.has_sorted_indices = True
    return out


@nb.njit(cache=True)
def _apply_T(pairs, normals, f, n_particles):
    dim = normals.shape[1]
    out = np.zeros(n_particles * dim)
    for a in range(pairs.shape[0]):
        i, j = pairs[a, 0], pairs[a, 1]
        for k in range(dim):
            out[i * dim + k] -= normals[a, k] * f[a]
            out[j * dim + k] += normals[a, k] * f[a]
    return out


def apply_T(pairs: np.ndarray, normals: np.ndarray, f: np.ndarray, n_particles: int) -> np.ndarray:
    """T f, shape (N*D,), without forming T (pairs (Nc, 2), normals (Nc, D), f (Nc,))."""
    return _apply_T(np.ascontiguousarray(pairs, dtype=np.int64), np.ascontiguousarray(normals, dtype=np.float64),
                    np.ascontiguousarray(f, dtype=np.float64), n_particles)


def contact_counts(pairs: np.ndarray, n_particles: int) -> np.ndarray:
    """Number of contacts per particle, (N,)."""
    return np.bincount(pairs.ravel(), minlength=n_particles) if pairs.size else np.zeros(n_particles, int)


def remove_rattlers(pairs: np.ndarray, n_particles: int, dim: int,
                    min_contacts: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Iteratively remove particles with fewer than ``min_contacts`` contacts (default D + 1,
    the definition of docs/physics.md; 0 removes none).

    Returns (mask (N,) bool of non-rattlers, mask (Nc,) bool of contacts between
    non-rattlers).
    """
    least = dim + 1 if min_contacts is None else int(min_contacts)
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    alive = np.ones(n_particles, dtype=bool)
    keep = np.ones(pairs.shape[0], dtype=bool)
    while True:
        counts = contact_counts(pairs[keep], n_particles)
        weak = alive & (counts < least)
        if not weak.any():
            return alive, keep
        alive &= ~weak
        keep &= alive[pairs[:, 0]] & alive[pairs[:, 1]]


@dataclass(frozen=True)
class Coordination:
    """Coordination of the non-rattler network.

    n_nonrattlers: N'. n_contacts: contacts among non-rattlers. z = 2 Nc / N'.
    nc_iso = D (N' - 1) + 1, z_c = 2 nc_iso / N', delta_z = z_c - z. When rattler removal
    leaves no particle (N' = 0: no rigid force-bearing cluster, as in most snapshots of a
    small loose flow) z is 0 and z_c, delta_z are undefined: NaN.
    """

    n_nonrattlers: int
    n_contacts: int
    z: float
    z_c: float
    delta_z: float
    nc_iso: int


def isostatic_count(n_nonrattlers: int, dim: int) -> int:
    """Contacts of an isostatic periodic packing of fixed box shape: D (N' - 1) + 1."""
    return dim * (n_nonrattlers - 1) + 1


def coordination(pairs: np.ndarray, n_particles: int, dim: int, n_nonrattlers: int | None = None,
                 min_contacts: int | None = None) -> Coordination:
    """Coordination after rattler removal (particles with fewer than ``min_contacts``
    contacts, removed iteratively: remove_rattlers).

    If ``n_nonrattlers`` is given (pruned configurations keep N' of the jammed
    state, docs/physics.md §4) all contacts in ``pairs`` are counted and N' is not
    recomputed.
    """
    if n_nonrattlers is None:
        alive, keep = remove_rattlers(pairs, n_particles, dim, min_contacts)
        n_nonrattlers = int(alive.sum())
        nc = int(keep.sum())
    else:
        nc = int(np.asarray(pairs).reshape(-1, 2).shape[0])
    if n_nonrattlers == 0:
        return Coordination(0, 0, 0.0, float("nan"), float("nan"), 0)
    nc_iso = isostatic_count(n_nonrattlers, dim)
    z = 2.0 * nc / n_nonrattlers
    z_c = 2.0 * nc_iso / n_nonrattlers
    return Coordination(n_nonrattlers, nc, z, z_c, z_c - z, nc_iso)


@dataclass(frozen=True)
class Stress:
    """Stresses of contact forces f (units xi0 = gammadot = d = 1).

    sigma = -<gamma|f> / Omega (particle shear stress), p_p = <r|f> / (D Omega),
    mu = sigma / p_p, p = p_p d^(D-2) / (gammadot xi0) (= p_p in these units),
    eta = sigma / gammadot. mu is undefined (NaN) when p_p = 0: no contact carries force.
    """

    sigma: float
    p_p: float
    mu: float
    p: float
    eta: float


def stress(network: Network, forces: np.ndarray) -> Stress:
    """Stress of forces (Nc,) on a network."""
    forces = np.asarray(forces, dtype=np.float64)
    if forces.shape != (network.n_contacts,):
        raise ValueError(f"forces must have shape ({network.n_contacts},), got {forces.shape}")
    omega = network.box.volume
    sigma = -float(network.gamma @ forces) / omega
    p_p = float(network.dist @ forces) / (network.dim * omega)
    mu = sigma / p_p if p_p != 0 else float("nan")
    return Stress(sigma=sigma, p_p=p_p, mu=mu, p=p_p, eta=sigma)


def net_forces(network: Network, forces: np.ndarray) -> np.ndarray:
    """Net particle forces F = T f, shape (N, D)."""
    return (network.T() @ forces).reshape(network.n_particles, network.dim)
