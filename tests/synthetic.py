"""Synthetic configurations with known answers, for tests and benchmarks of the
analysis layer (prune, spectra, forces). Nothing here is physics output.

- ``square_lattice``: periodic 2D square lattice of equal touching disks; the
  uniform force vector is a self-stress and the spectrum of N is analytic,
  {2 - 2 cos(2 pi k / L)} for every row and every column (2 L zero modes).
- ``open_chain``: straight chain of touching disks at angle ``angle`` in a large
  box; N = tridiag(-1, 2, -1), eigenvalues 2 - 2 cos(k pi / n), k = 1..n-1, and
  N f = -gamma has f_a = -c a (n - a) / 2, c = cos(angle) sin(angle).
- ``soft_packing``: bidisperse (1 : 1.4) soft harmonic spheres relaxed at fixed
  phi; above jamming the overlaps f_a are positive and balance (T f = 0 to the
  relaxation tolerance), so f / ||f|| is a positive self-stress, as in a
  shear-jammed state but hyperstatic by a few contacts.

Units: d = 1 (small diameter). States are ``jamflow.core.state_file.State`` objects.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

from jamflow.core.geometry import Box, neighbour_pairs, separations, wrap
from jamflow.core.state_file import State


def _uniform_state(x, radii, box, pairs, attrs=None) -> State:
    pairs = np.sort(np.asarray(pairs, dtype=np.int64), axis=1)
    order = np.lexsort((pairs[:, 1], pairs[:, 0]))
    pairs = pairs[order]
    forces = np.full(pairs.shape[0], 1.0 / np.sqrt(pairs.shape[0]))
    return State(wrap(x, box), radii, box, pairs, forces, dict(attrs or {}))


def square_lattice(L: int, strain: float = 0.0) -> State:
    """L x L periodic square lattice (L >= 3) of unit disks, forces uniform, ||f|| = 1."""
    if L < 3:
        raise ValueError("square lattice needs L >= 3")
    i, j = np.meshgrid(np.arange(L), np.arange(L), indexing="ij")
    idx = (i * L + j).ravel()
    x = np.c_[i.ravel() + 0.5, j.ravel() + 0.5].astype(np.float64)
    right = (((i + 1) % L) * L + j).ravel()
    up = (i * L + (j + 1) % L).ravel()
    pairs = np.vstack([np.c_[idx, right], np.c_[idx, up]])
    return _uniform_state(x, np.full(L * L, 0.5), Box(np.array([L, L], float), strain), pairs)


def open_chain(n: int, angle: float = np.pi / 6, box_side: float | None = None) -> State:
    """n unit disks touching in a straight open chain at ``angle`` to x."""
    side = float(box_side or 4.0 * n + 10.0)
    e = np.array([np.cos(angle), np.sin(angle)])
    x = 5.0 + np.arange(n)[:, None] * e[None, :]
    pairs = np.c_[np.arange(n - 1), np.arange(1, n)]
    return _uniform_state(x, np.full(n, 0.5), Box(np.array([side, side]), 0.0), pairs)


def _harmonic_energy(flat, radii, box, dim):
    x = wrap(flat.reshape(-1, dim), box)
    pairs = neighbour_pairs(x, radii, box, skin=0.0)
    if pairs.shape[0] == 0:
        return 0.0, np.zeros_like(flat)
    r = separations(x, pairs, box)
    dist = np.linalg.norm(r, axis=1)
    overlap = radii[pairs[:, 0]] + radii[pairs[:, 1]] - dist
    f = np.clip(overlap, 0.0, None)
    fn = (f / dist)[:, None] * r  # force on j along +n
    grad = np.zeros_like(x)
    np.add.at(grad, pairs[:, 1], -fn)
    np.add.at(grad, pairs[:, 0], fn)
    return 0.5 * float(f @ f), grad.ravel()


def soft_packing(n: int, dim: int, phi: float, seed: int = 0, gtol: float = 1e-13,
                 maxiter: int = 20000) -> State:
    """Relaxed soft packing (U = sum overlap^2 / 2) of n bidisperse spheres at phi.

    Returns a State whose contacts are the overlapping pairs and whose forces are
    the overlaps normalised to ||f|| = 1 (a positive near-self-stress; the
    residual ||T f|| is whatever the minimiser reached, stored in attrs).
    """
    rng = np.random.default_rng(seed)
    radii = np.where(np.arange(n) < n // 2, 0.5, 0.7)
    unit = np.pi if dim == 2 else 4.0 * np.pi / 3.0
    volume = float(np.sum(unit * radii**dim)) / phi
    box = Box(np.full(dim, volume ** (1.0 / dim)), 0.0)
    x0 = rng.uniform(0, box.lengths[0], (n, dim)).ravel()
    res = minimize(_harmonic_energy, x0, args=(radii, box, dim), jac=True, method="L-BFGS-B",
                   options={"gtol": gtol, "ftol": 1e-300, "maxiter": maxiter, "maxcor": 30})
    x = wrap(res.x.reshape(n, dim), box)
    pairs = neighbour_pairs(x, radii, box, skin=0.0)
    r = separations(x, pairs, box)
    overlap = radii[pairs[:, 0]] + radii[pairs[:, 1]] - np.linalg.norm(r, axis=1)
    keep = overlap > 0
    f = overlap[keep]
    attrs = {"jammed": True, "synthetic": "soft_packing", "grad_norm": float(np.abs(res.jac).max()),
             "f_scale": float(np.linalg.norm(f))}
    return State(x, radii, box, pairs[keep], f / np.linalg.norm(f), attrs)
