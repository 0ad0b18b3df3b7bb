"""Isotropic, overlap-free starting configurations of bidisperse spheres.

Protocol: uniform random positions at the target packing fraction, then a
soft-sphere energy minimisation (harmonic overlaps, L-BFGS) to zero energy, then a
uniform dilation of the box by the smallest factor that opens every remaining
overlap (of order the minimiser tolerance, so phi changes by ~1e-9; the actual
phi is returned). This reaches any phi below the soft-sphere jamming point of a
fast quench (for N = 32 about 0.81-0.83 in 2D and 0.63-0.64 in 3D; larger
systems reach higher phi); a start that ends with finite energy is replaced by
a new random start, up to QUENCH_ATTEMPTS. Soft-sphere minimisation was chosen
over Lubachevsky–Stillinger growth: short, robust, and no event calendar of
its own.

Units: small diameter d = 1 (radii 0.5 and 0.7, ratio 1.4, half and half).
"""
from __future__ import annotations

import numba as nb
import numpy as np
from scipy.optimize import minimize

from jamflow.core.bounds import MAX_PARTICLES, PHI_MIN
from jamflow.core.errors import PackingError
from jamflow.core.geometry import Box, gaps, min_image_inplace, neighbour_pairs, particle_volume, wrap

SMALL_RADIUS = 0.5
SIZE_RATIO = 1.4


def bidisperse_radii(n: int) -> np.ndarray:
    """Radii (N,): first half small (0.5), second half large (0.7)."""
    return np.where(np.arange(n) < n // 2, SMALL_RADIUS, SMALL_RADIUS * SIZE_RATIO)


def box_for(radii: np.ndarray, dim: int, phi: float) -> Box:
    """Cubic box of packing fraction phi."""
    side = (particle_volume(radii, dim) / phi) ** (1.0 / dim)
    return Box(np.full(dim, side), 0.0)


def validate_request(dim: int, n: int, phi: float) -> None:
    """One clear error for impossible parameters (before anything is allocated)."""
    if dim not in (2, 3):
        raise PackingError(f"dimension must be 2 or 3, got {dim}")
    if n < 2 or n % 2:
        raise PackingError(f"N must be even and >= 2 (half small, half large), got {n}")
    if n > MAX_PARTICLES:
        raise PackingError(f"N = {n} is above the {MAX_PARTICLES} particles a run accepts")
    if not (PHI_MIN <= phi < 1.0):
        raise PackingError(f"phi must lie in [{PHI_MIN}, 1), got {phi}")


@nb.njit(cache=True)
def _soft_energy_grad(x, radii, pairs, lengths, offset):
    n, dim = x.shape
    grad = np.zeros((n, dim))
    energy = 0.0
    for a in range(pairs.shape[0]):
        i, j = pairs[a, 0], pairs[a, 1]
        dr = x[j] - x[i]
        min_image_inplace(dr, lengths, offset)
        dist = np.sqrt(np.sum(dr * dr))
        overlap = radii[i] + radii[j] - dist
        if overlap > 0:
            energy += 0.5 * overlap * overlap
            coef = overlap / dist
            for k in range(dim):
                grad[i, k] += coef * dr[k]
                grad[j, k] -= coef * dr[k]
    return energy, grad


QUENCH_ATTEMPTS = 8
"""Random starts tried (from the same seeded generator) before giving up."""


def _quench(x, radii, box, energy_tol, max_rounds=200, skin=0.4):
    """Soft-sphere minimisation (harmonic overlaps, L-BFGS; the neighbour list
    is rebuilt until particles move less than a quarter skin); returns
    (positions, energy)."""
    n, dim = x.shape
    energy = np.inf
    for _ in range(max_rounds):
        pairs = neighbour_pairs(x, radii, box, skin)

        def fun(flat):
            e, g = _soft_energy_grad(flat.reshape(n, dim), radii, pairs, box.lengths, 0.0)  # noqa: B023 (used in this round)
            return e, g.ravel()

        res = minimize(fun, x.ravel(), jac=True, method="L-BFGS-B",
                       options={"maxiter": 20000, "ftol": 1e-30, "gtol": 1e-16, "maxcor": 20})
        moved = np.abs(res.x.reshape(n, dim) - x).max()
        x = wrap(res.x.reshape(n, dim), box)
        energy = res.fun
        if moved < skin / 4 and (energy / n < energy_tol or res.nit < 20000):
            break
    return x, energy


def isotropic_packing(dim: int, n: int, phi: float, seed: int,
                      energy_tol: float = 1e-20) -> tuple[np.ndarray, np.ndarray, Box, float]:
    """Overlap-free isotropic configuration; returns (positions (N, D), radii (N,),
    box, actual phi). Reproducible from the seed: up to QUENCH_ATTEMPTS random
    starts drawn from one generator seeded with ``seed``; the first that
    relaxes to zero energy is kept."""
    validate_request(dim, n, phi)
    radii = bidisperse_radii(n)
    box = box_for(radii, dim, phi)
    rng = np.random.default_rng(seed)
    for _ in range(QUENCH_ATTEMPTS):
        x, energy = _quench(rng.uniform(0.0, 1.0, size=(n, dim)) * box.lengths, radii, box, energy_tol)
        if energy / n <= 1e-12:
            break
    x, box = _dilate_to_remove_overlaps(x, radii, box)
    actual_phi = particle_volume(radii, dim) / box.volume
    if energy / n > 1e-12 or abs(actual_phi - phi) > 1e-6 * phi:
        raise PackingError(
            f"phi = {phi} is above what the soft-sphere protocol reaches for D={dim}, N={n} "
            f"in {QUENCH_ATTEMPTS} random starts (residual energy per particle {energy / n:.2e}); "
            f"choose a lower phi"
        )
    return x, radii, box, actual_phi


def _dilate_to_remove_overlaps(x, radii, box):
    """Scale box and positions by the smallest factor (+1e-12) that leaves every gap >= 0."""
    pairs = neighbour_pairs(x, radii, box, 0.0)
    if pairs.shape[0] == 0:
        return x, box
    h = gaps(x, radii, pairs, box)
    sig = radii[pairs[:, 0]] + radii[pairs[:, 1]]
    scale = float(np.max(sig / (h + sig))) * (1.0 + 1e-12)
    scale = max(scale, 1.0)
    new_box = Box(box.lengths * scale, 0.0)
    return wrap(x * scale, new_box), new_box
