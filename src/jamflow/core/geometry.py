"""Lees–Edwards periodic box, minimum images, neighbour search and pair gaps.

Units: lengths in small-particle diameters (d = 1). Simple shear is in the (x, y)
plane: the periodic image of the box above (+y) is shifted along +x by the
Lees–Edwards offset ``le_offset = (strain * L_y) mod L_x``.

Shapes: positions ``(N, D)``, radii ``(N,)``, box lengths ``(D,)``, pair lists
``(P, 2)`` int64 with ``i < j``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from jamflow.core.errors import GeometryError


def particle_volume(radii: np.ndarray, dim: int) -> float:
    """Sum of particle volumes [d^D]."""
    unit = math.pi if dim == 2 else 4.0 * math.pi / 3.0
    return float(unit * np.sum(radii**dim))


@dataclass(frozen=True)
class Box:
    """Periodic box with Lees–Edwards boundaries.

    lengths: (D,) box side lengths [d]; D is 2 or 3.
    strain: accumulated shear strain gamma (dimensionless); the offset is derived.
    """

    lengths: np.ndarray
    strain: float = 0.0

    def __post_init__(self):
        lengths = np.asarray(self.lengths, dtype=np.float64)
        if lengths.ndim != 1 or lengths.size not in (2, 3):
            raise GeometryError(f"box lengths must have 2 or 3 entries, got shape {lengths.shape}")
        if not np.all(np.isfinite(lengths)) or np.any(lengths <= 0):
            raise GeometryError(f"box lengths must be finite and positive, got {lengths}")
        if not np.isfinite(self.strain):
            raise GeometryError(f"strain must be finite, got {self.strain}")
        object.__setattr__(self, "lengths", lengths)
        object.__setattr__(self, "strain", float(self.strain))

    @property
    def dim(self) -> int:
        return int(self.lengths.size)

    @property
    def volume(self) -> float:
        """Box volume Omega [d^D]."""
        return float(np.prod(self.lengths))

    @property
    def le_offset(self) -> float:
        """x shift of the image above, in [0, L_x)."""
        return float(np.mod(self.strain * self.lengths[1], self.lengths[0]))

    def with_strain(self, strain: float) -> "Box":
        return Box(self.lengths, strain)


@nb.njit(cache=True)
def _wrap_inplace(x, lengths, offset):
    n, dim = x.shape
    lx, ly = lengths[0], lengths[1]
    for i in range(n):
        ny = np.floor(x[i, 1] / ly)
        if ny != 0.0:
            x[i, 1] -= ny * ly
            x[i, 0] -= ny * offset
        x[i, 0] -= np.floor(x[i, 0] / lx) * lx
        for k in range(2, dim):
            x[i, k] -= np.floor(x[i, k] / lengths[k]) * lengths[k]
        # guard against x == L after the subtraction of a tiny negative value
        for k in range(dim):
            if x[i, k] >= lengths[k]:
                x[i, k] -= lengths[k]


def wrap(positions: np.ndarray, box: Box) -> np.ndarray:
    """Return positions (N, D) mapped into the primary box [0, L) (a copy)."""
    x = np.array(positions, dtype=np.float64, copy=True)
    _wrap_inplace(x, box.lengths, box.le_offset)
    return x


@nb.njit(cache=True)
def _image_xy(d0, d1, lx, ly, offset):
    """Minimum image (dx, dy) of the in-plane separation (d0, d1) under the
    Lees–Edwards shift ``offset`` (scalars only: array arguments would cost a
    reference count per call in the hot loops).

    Tries the nearest y image and its two neighbours; exact for boxes with
    aspect ratio L_x / L_y < 2.8 (all boxes this package builds are cubic).
    The neighbours are skipped when the nearest y image is already closer than
    their y offset alone (every pair closer than L_y / 2): the same result.
    """
    n0 = np.round(d1 / ly)
    dy = d1 - n0 * ly
    dx = d0 - n0 * offset
    dx -= np.round(dx / lx) * lx
    margin = ly - abs(dy)
    if dx * dx + dy * dy < margin * margin:  # the other two y images are farther in y alone
        return dx, dy
    best_r2 = np.inf
    bx = 0.0
    by = 0.0
    for s in range(-1, 2):
        ny = n0 + s
        dy = d1 - ny * ly
        dx = d0 - ny * offset
        dx -= np.round(dx / lx) * lx
        r2 = dx * dx + dy * dy
        if r2 < best_r2:
            best_r2 = r2
            bx = dx
            by = dy
    return bx, by


@nb.njit(cache=True, inline="always")
def min_image_inplace(dr, lengths, offset):
    """Replace the separation dr (D,) by its exact minimum image under the
    Lees–Edwards shift (in place), see _image_xy."""
    for k in range(2, dr.shape[0]):
        dr[k] -= np.round(dr[k] / lengths[k]) * lengths[k]
    dr[0], dr[1] = _image_xy(dr[0], dr[1], lengths[0], lengths[1], offset)


@nb.njit(cache=True)
def _pair_separations(x, pairs, lengths, offset):
    m = pairs.shape[0]
    dim = x.shape[1]
    lx, ly = lengths[0], lengths[1]
    out = np.empty((m, dim))
    for a in range(m):
        i, j = pairs[a, 0], pairs[a, 1]
        for k in range(2, dim):
            d = x[j, k] - x[i, k]
            out[a, k] = d - np.round(d / lengths[k]) * lengths[k]
        out[a, 0], out[a, 1] = _image_xy(x[j, 0] - x[i, 0], x[j, 1] - x[i, 1], lx, ly, offset)
    return out


def separations(positions: np.ndarray, pairs: np.ndarray, box: Box) -> np.ndarray:
    """Minimum-image separations r_a = x_j - x_i, shape (P, D), for pairs (P, 2)."""
    pairs = np.ascontiguousarray(pairs, dtype=np.int64).reshape(-1, 2)
    x = np.ascontiguousarray(positions, dtype=np.float64)
    return _pair_separations(x, pairs, box.lengths, box.le_offset)


def gaps(positions: np.ndarray, radii: np.ndarray, pairs: np.ndarray, box: Box) -> np.ndarray:
    """Pair gaps h_a = |r_a| - (R_i + R_j), shape (P,); negative means overlap."""
    pairs = np.ascontiguousarray(pairs, dtype=np.int64).reshape(-1, 2)
    r = separations(positions, pairs, box)
    return np.linalg.norm(r, axis=1) - (radii[pairs[:, 0]] + radii[pairs[:, 1]])


@nb.njit(cache=True, inline="always")
def _pair_gap(x, radii, i, j, lengths, offset, dr):
    """Gap of pair (i, j) under the minimum image; dr (D,) is scratch space."""
    for k in range(x.shape[1]):
        dr[k] = x[j, k] - x[i, k]
    min_image_inplace(dr, lengths, offset)
    dist = 0.0
    for k in range(x.shape[1]):
        dist += dr[k] * dr[k]
    return np.sqrt(dist) - radii[i] - radii[j]


@nb.njit(cache=True)
def _brute_pairs(x, radii, lengths, offset, skin):
    n, dim = x.shape
    out_i = []
    out_j = []
    dr = np.empty(dim)
    for i in range(n):
        for j in range(i + 1, n):
            if _pair_gap(x, radii, i, j, lengths, offset, dr) < skin:
                out_i.append(i)
                out_j.append(j)
    res = np.empty((len(out_i), 2), dtype=np.int64)
    for a in range(len(out_i)):
        res[a, 0] = out_i[a]
        res[a, 1] = out_j[a]
    return res


@nb.njit(cache=True)
def _cell_pairs(x, radii, lengths, offset, skin, ncell):
    """Cell-list search; ncell (D,) >= 3 cells per side, cell width >= cutoff."""
    n, dim = x.shape
    width = lengths / ncell
    ncz = ncell[2] if dim == 3 else 1
    ntot = ncell[0] * ncell[1] * ncz
    cell_of = np.empty(n, dtype=np.int64)
    cidx = np.empty((n, 3), dtype=np.int64)
    for i in range(n):
        for k in range(dim):
            c = int(x[i, k] / width[k])
            if c >= ncell[k]:
                c = ncell[k] - 1
            if c < 0:
                c = 0
            cidx[i, k] = c
        if dim == 2:
            cidx[i, 2] = 0
        cell_of[i] = (cidx[i, 2] * ncell[1] + cidx[i, 1]) * ncell[0] + cidx[i, 0]
    head = -np.ones(ntot, dtype=np.int64)
    nxt = -np.ones(n, dtype=np.int64)
    for i in range(n):
        nxt[i] = head[cell_of[i]]
        head[cell_of[i]] = i
    out_i = []
    out_j = []
    dr = np.empty(dim)
    zr = 1 if dim == 3 else 0
    xcells = np.empty(3, dtype=np.int64)
    for i in range(n):
        cy0 = cidx[i, 1]
        for dy in range(-1, 2):
            cy = cy0 + dy
            shift = 0.0
            if cy >= ncell[1]:
                cy -= ncell[1]
                shift = offset  # images of the bottom rows sit above, shifted by +offset
            elif cy < 0:
                cy += ncell[1]
                shift = -offset
            # x range of partners j (in primary-box coordinates) within one cell
            xc = (x[i, 0] - shift) / width[0]
            c0 = int(np.floor(xc)) - 1
            for t in range(3):
                xcells[t] = (c0 + t) % ncell[0]
            for dz in range(-zr, zr + 1):
                cz = (cidx[i, 2] + dz) % ncz if dim == 3 else 0
                for t in range(3):
                    c = (cz * ncell[1] + cy) * ncell[0] + xcells[t]
                    j = head[c]
                    while j >= 0:
                        if j > i and _pair_gap(x, radii, i, j, lengths, offset, dr) < skin:
                            out_i.append(i)
                            out_j.append(j)
                        j = nxt[j]
    res = np.empty((len(out_i), 2), dtype=np.int64)
    for a in range(len(out_i)):
        res[a, 0] = out_i[a]
        res[a, 1] = out_j[a]
    return res


def neighbour_pairs(positions: np.ndarray, radii: np.ndarray, box: Box, skin: float) -> np.ndarray:
    """All pairs (P, 2), i < j, sorted, whose gap is below ``skin`` [d].

    Uses a cell list (numba) with cells no narrower than the cutoff
    ``2 max(R) + skin``; falls back to an exact O(N^2) scan when the box has fewer
    than three cells along a side. Positions must lie in the primary box.
    Raises GeometryError when a pair could touch through two different images
    (box side below twice the cutoff), which the pair model cannot represent.
    """
    x = np.ascontiguousarray(positions, dtype=np.float64)
    radii = np.ascontiguousarray(radii, dtype=np.float64)
    cutoff = 2.0 * float(radii.max()) + float(skin)
    if box.lengths.min() <= 2.0 * cutoff:
        raise GeometryError(
            f"box side {box.lengths.min():.4g} is not larger than twice the neighbour cutoff "
            f"{cutoff:.4g}: a pair could touch through two images; use more particles or a smaller skin"
        )
    ncell = np.floor(box.lengths / cutoff).astype(np.int64)
    if np.any(ncell < 3):
        pairs = _brute_pairs(x, radii, box.lengths, box.le_offset, float(skin))
    else:
        pairs = _cell_pairs(x, radii, box.lengths, box.le_offset, float(skin), ncell)
    if pairs.shape[0]:
        order = np.lexsort((pairs[:, 1], pairs[:, 0]))
        pairs = pairs[order]
    return pairs


def max_overlap(positions: np.ndarray, radii: np.ndarray, box: Box) -> float:
    """Largest overlap max(0, -h) over all pairs [d]."""
    pairs = neighbour_pairs(positions, radii, box, skin=0.0)
    if pairs.shape[0] == 0:
        return 0.0
    return float(max(0.0, -gaps(positions, radii, pairs, box).min()))
