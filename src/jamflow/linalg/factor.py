"""Factorisations of the contact operator N on a set of contacts, and the factor that
the engine keeps current from one solve to the next.

``SPDFactor``: a dense set (at most ``DENSE_LIMIT`` contacts) by LAPACK Cholesky; a
sparse one by CHOLMOD (``jamflow.linalg.cholmod``) in a fill-reducing order, as L D L^t with
spare identity slots for contacts that join later.

``FactorCache``: one CHOLMOD factor of N on the current set, changed by one row
addition or deletion per contact that joins or leaves it (the active-set changes of
the force solve and the gap projection). Its rows hold N's entries at the positions
where each was added or last factorised, so each solve is a CG on the current N with
that factor as preconditioner, started from the last solution; the factor is
refreshed when a solve needs more than ``REFRESH_AFTER`` iterations, when the fill has
grown by ``FILL_GROWTH``, or when a set changes by more than ``MAX_CHANGES`` contacts.
Every decision counts iterations and entries, never time, so a seed gives the same
trajectory on every run.
"""
from __future__ import annotations

import numba as nb
import numpy as np
import scipy.sparse as sp
from scipy.linalg.lapack import dpotrf, dpotrs

from jamflow.core.contact_operator import ContactOperator, subset_lower, subset_positions
from jamflow.linalg import factor_kernels as fk
from jamflow.linalg.cholmod import SlotFactor, amd_order, supernodes
from jamflow.linalg.ordering import ND_GAIN, ContactOrdering

DENSE_LIMIT = 24
"""Sets up to this size are factorised densely (LAPACK Cholesky) at every solve, larger ones by the
CHOLMOD factor cache, whose solves and refactorisations run compiled (32fe7f2, 2026-12-21:
with the compiled step, a limit of 24 against 100 takes 48 % of the
instructions per event off 3D N = 32 (closed sets of 60-90) and 59 % off 2D N = 32, and leaves
3D N = 64 unchanged; b6fcddc's limit of 100 was measured with Python around every solve)."""

SINGULAR_SHIFT = 1e-10
"""A sparse matrix whose Cholesky factorisation breaks down (an exactly singular or
indefinite set) is refactorised with this multiple of its largest diagonal entry
added to the diagonal; inverse iteration with that factor still converges to its
null vector."""

MAX_CHANGES = 12
"""A set that differs from the factor's by more than this many contacts is
refactorised rather than followed by row changes."""

REFRESH_AFTER = 5
"""A CG solve that needs more iterations marks the factor stale (5f680df, 2026-12-16: the modelled optimum of 3-6)."""

FILL_GROWTH = 1.25
"""The factor is refreshed once row changes have grown its entries by this factor
(a deleted row leaves its structure behind)."""

ROWADD_PIVOT = 1e-8
"""After row additions, a pivot below this fraction of the largest (a new contact
nearly a combination of the set's rows: a self-stress) stops the cache from
following the set: the caller then factorises it afresh and analyses it exactly."""


SUPERNODAL_FILL = 50
"""A factor whose last refresh had at least this many entries of L per contact is factorised in
supernodes (then converted to the simplicial form the row changes need), with its spare slots
at supernode boundaries; sparser ones (2D, and 3D up to N ~ 128) directly in simplicial form,
which skips the supernodal analysis. CPU ms per factorisation, supernodal / simplicial
(214b030, 2026-12-21): 3D N = 64 (23 per contact) 0.78 / 0.57, 3D N = 128 (31) 1.28 / 1.22, 3D N = 256
(61) 3.3 / 6.3, 3D N = 1000 (95) 15 / 60, 2D N = 256 (12) 1.27 / 0.78, 2D N = 1000 (11) 3.8 / 2.3."""

SPARE_EVERY = 16
"""A factor keeps one spare identity slot per this many contacts, interleaved with them
in the elimination order (see interleave_spares)."""


@nb.njit(cache=True)
def supernodal_after(fill_per_contact: float) -> bool:
    """Whether the factor made after one with ``fill_per_contact`` entries of L per contact is
    factorised in supernodes (SUPERNODAL_FILL): FactorCache's rule, and the compiled window's."""
    return fill_per_contact >= SUPERNODAL_FILL


@nb.njit(cache=True)
def spare_slots(n: int) -> int:
    """Identity slots a factor of n contacts keeps for contacts that join later."""
    return max(32, n // SPARE_EVERY)


def interleave_spares(order: np.ndarray, spare: int, starts: np.ndarray | None = None) -> np.ndarray:
    """Elimination order (n + spare,) of n contacts (``order``, rows 0..n-1) and
    ``spare`` identity slots (rows n..n+spare-1), spread through the order: a contact
    that joins takes the first free slot after its neighbours (factor_kernels.follow),
    where it adds little fill. With ``starts`` (the first position of each supernode in
    ``order``, and n) a spare goes at the first supernode boundary after every
    n // spare contacts, so that no supernode is split; without, after every n // spare
    contacts. Spares that do not fit go last."""
    order = np.ascontiguousarray(order, dtype=np.int64)
    if spare == 0:
        return order
    starts = np.zeros(0, dtype=np.int64) if starts is None else np.ascontiguousarray(starts, dtype=np.int64)
    return fk.interleave(order, int(spare), starts)


class SPDFactor:
    """Factorisation of a symmetric positive (semi-)definite matrix (dense ndarray or
    sparse), with ``pivot_ratio`` = smallest / largest pivot (0 when the Cholesky
    factorisation broke down): the pivots of an SPD matrix are bounded below by its
    smallest eigenvalue, so a tiny ratio flags an (exactly) singular matrix; ``solve``
    is then meaningless, ``null_vector`` is not.

    Sparse: ``order`` (n,) an elimination order (jamflow.linalg.ordering), None for CHOLMOD's
    own (AMD), which ``order`` then holds; ``spare`` identity slots after the n rows
    (FactorCache adds contacts there); ``supernodal``: factorise in supernodes, the order
    postordered and the spares at supernode boundaries (else simplicial, the spares every
    n // spare contacts of the order); ``slots`` the CHOLMOD factor, ``fill`` its entries on
    the n rows. ``lower``: the CHOLMOD input already made (the CSC arrays of the lower
    triangle with the spare slots, jamflow.core.contact_operator.subset_lower); ``matrix``
    may then be a callable that assembles it, called only when it is asked for.
    ``method``: "lapack" or "cholmod"."""

    def __init__(self, matrix, order: np.ndarray | None = None, spare: int = 0, supernodal: bool = True,
                 lower: tuple | None = None):
        self._matrix = matrix
        self.dense = isinstance(matrix, np.ndarray)
        self.n = matrix.shape[0] if lower is None else lower[0].size - 1 - int(spare)
        self.slots = None
        if self.dense:
            self.method = "lapack"
            # LAPACK directly: the scipy.linalg wrappers cost more than the factorisation at small n
            self._chol, info = dpotrf(matrix, lower=1, clean=0)
            if info == 0:
                piv = np.diag(self._chol) ** 2
                self.pivot_ratio = float(piv.min() / piv.max()) if piv.size else 1.0
            else:  # not positive definite: the factorisation broke down
                self._chol = None
                self.pivot_ratio = 0.0
            return
        self.method = "cholmod"
        self.spare = int(spare)
        size = self.n + self.spare
        indptr, indices, data = _slot_lower(matrix, self.spare) if lower is None else lower
        active = (indptr[:self.n + 1], indices[:indptr[self.n]])
        if order is None:
            order = amd_order(self.n, *active)
        if self.spare and supernodal:  # postordered (the same fill, whole supernodes), spares between supernodes
            self.order, starts = supernodes(self.n, *active, order)
        else:
            self.order, starts = np.asarray(order, dtype=np.int64), None
        perm = interleave_spares(self.order, self.spare, starts)
        fac = SlotFactor(size, indptr, indices, data, perm=perm, supernodal=supernodal)
        if fac.minor < size:  # not positive definite: keep a factor of M + shift for null_vector
            lower = sp.csc_matrix((data, indices, indptr), shape=(size, size))
            lower = (lower + SINGULAR_SHIFT * float(np.abs(lower.diagonal()).max()) * sp.identity(size)).tocsc()
            lower.sort_indices()
            fac = SlotFactor(size, lower.indptr, lower.indices, lower.data, perm=perm, supernodal=supernodal)
            self.pivot_ratio = 0.0
        else:
            piv = fac.pivots()[:self.n]
            self.pivot_ratio = float(piv.min() / piv.max()) if piv.size else 1.0
        self.slots = fac
        self.fill = fac.fill() - self.spare

    @classmethod
    def adopted(cls, slots: SlotFactor, n: int, pivot_ratio: float) -> "SPDFactor":
        """The SPDFactor of a factor made by compiled code for n contacts (slots 0..n-1, the
        rest spare): its matrix is rebuilt from L D L^t when asked for."""
        fac = cls.__new__(cls)
        fac.dense, fac.method, fac.slots, fac.n = False, "cholmod", slots, int(n)
        fac.spare = slots.n - fac.n
        fac.order = slots.perm[slots.perm < fac.n]
        fac.pivot_ratio = float(pivot_ratio)
        fac.fill = slots.fill() - fac.spare
        fac._matrix = fac._factored_matrix
        return fac

    def _factored_matrix(self) -> sp.csc_matrix:
        """L D L^t on the n contact slots (the factorised matrix, to rounding)."""
        L, d = self.slots.lower_factor()
        product = (L @ sp.diags(d) @ L.T).tocsr()
        iperm = self.slots.iperm[:self.n]
        return product[iperm][:, iperm].tocsc()

    @property
    def matrix(self):
        """The factorised matrix (n, n), assembled on first use when it was given as a callable."""
        if callable(self._matrix):
            self._matrix = self._matrix()
        return self._matrix

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """x (n,) with matrix x = rhs."""
        if self.dense:
            return dpotrs(self._chol, rhs, lower=1)[0]
        b = np.zeros(self.n + self.spare)
        b[:self.n] = rhs
        return self.slots.solve(b)[:self.n]

    def null_vector(self) -> tuple[np.ndarray, float]:
        """Lowest eigenvector s of the matrix and sqrt(s^t M s) = |T s| for |s| = 1
        (dense: eigh; sparse: three steps of inverse iteration with the factor)."""
        if self.dense:
            vals, vecs = np.linalg.eigh(self.matrix)
            s = vecs[:, 0]
        else:
            s = 1.0 + 0.5 * np.cos(np.arange(self.n) * 1.2345)  # fixed start: runs are reproducible
            for _ in range(3):
                s = self.solve(s)
                s /= np.linalg.norm(s)
        return s, float(np.sqrt(max(s @ (self.matrix @ s), 0.0)))


def _slot_lower(matrix, spare: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """CSC arrays (indptr, indices, data) of the lower triangle (diagonal included, rows
    sorted) of the sparse symmetric ``matrix`` followed by ``spare`` identity rows and
    columns. Stored zeros (N_ab = 0 for orthogonal normals, as on a lattice) are dropped:
    the factor's structure is that of the nonzero pattern."""
    csc = matrix if sp.isspmatrix_csc(matrix) else sp.csc_matrix(matrix)
    if not csc.has_canonical_format:  # sorted rows, no duplicate entries (summed)
        csc = csc.copy()
        csc.sum_duplicates()
    return subset_lower(ContactOperator.assembled(csc).op, np.arange(csc.shape[0]), int(spare))


class FactorCache:
    """A CHOLMOD factor of N kept current by row changes (see the module docstring; the
    compiled work is jamflow.linalg.factor_kernels).

    Contacts carry integer keys, stable from step to step; slot s of the factor holds
    the contact ``slot_keys[s]`` (-1: an identity slot). Counters: n_factor (factors
    stored), n_pcg and pcg_iterations (CG solves and their iterations = factor
    solves), n_rowadd, n_rowdel."""

    def __init__(self, max_changes: int = MAX_CHANGES, refresh_after: int = REFRESH_AFTER,
                 fill_growth: float = FILL_GROWTH):
        self.fill_growth = fill_growth
        self.state = np.zeros(fk.STATE_SIZE, dtype=np.int64)
        self.state[fk.MAX_CHANGES], self.state[fk.REFRESH_AFTER] = max_changes, refresh_after
        self.factor: SPDFactor | None = None
        self.ordering = ContactOrdering()
        self.fill_per_contact: float | None = None  # of the last sparse factor stored (SUPERNODAL_FILL)

    max_changes = property(lambda self: int(self.state[fk.MAX_CHANGES]))
    refresh_after = property(lambda self: int(self.state[fk.REFRESH_AFTER]))
    n_pcg = property(lambda self: int(self.state[fk.N_PCG]))
    pcg_iterations = property(lambda self: int(self.state[fk.PCG_ITERATIONS]))
    n_rowadd = property(lambda self: int(self.state[fk.N_ROWADD]))
    n_rowdel = property(lambda self: int(self.state[fk.N_ROWDEL]))
    n_factor = property(lambda self: int(self.state[fk.N_FACTOR]))

    @property
    def stale(self) -> bool:
        """The factor must be replaced before the next solve."""
        return bool(self.state[fk.STALE])

    @stale.setter
    def stale(self, value: bool) -> None:
        self.state[fk.STALE] = int(bool(value))

    def refusals(self) -> dict:
        """How often the factor went stale, by reason, and how many sets were refused for
        too many changes."""
        out = {name: int(self.state[fk.STALE_COUNTS + code]) for code, name in fk.STALE_REASONS.items()}
        out["too many changes"] = int(self.state[fk.N_TOO_MANY])
        return out

    def factorise(self, matrix, keys: np.ndarray) -> SPDFactor:
        """Factor of ``matrix`` (N on the contacts ``keys``), with spare slots when
        sparse, in the nested-dissection order of ``self.ordering`` when that pays. On
        the first set large enough for it both orders are factorised, and nested
        dissection is kept for the run only if it leaves less than ND_GAIN of AMD's
        fill (it does in 3D, not in 2D)."""
        if isinstance(matrix, np.ndarray):
            return SPDFactor(matrix)
        spare = spare_slots(matrix.shape[0])
        supernodal = self._supernodal()
        order = self.ordering.order(matrix, keys)
        if order is None:
            return SPDFactor(matrix, spare=spare, supernodal=supernodal)
        fac = SPDFactor(matrix, order, spare=spare, supernodal=supernodal)
        if self.ordering.pays is None:
            amd = SPDFactor(matrix, spare=spare, supernodal=supernodal)
            self.ordering.pays = fac.fill < ND_GAIN * amd.fill
            return fac if self.ordering.pays else amd
        return fac

    def factorise_subset(self, operator: ContactOperator, idx: np.ndarray, keys: np.ndarray, matrix) -> SPDFactor:
        """Factor of N_SS, S the contacts idx (m,) ascending of ``operator``'s set, with keys
        (m,): as ``factorise(matrix(), keys)`` (``matrix``: a callable assembling N_SS), but
        for a sparse set in AMD order without assembling N_SS (the CHOLMOD input is made in one
        compiled pass from the operator)."""
        m = idx.size
        if m <= DENSE_LIMIT or self.ordering.order_needs_matrix(m):
            return self.factorise(matrix(), keys)
        spare = spare_slots(m)
        lower = subset_lower(operator.op, np.ascontiguousarray(idx, dtype=np.int64), spare)
        return SPDFactor(matrix, spare=spare, supernodal=self._supernodal(), lower=lower)

    def _supernodal(self) -> bool:
        """Whether the next sparse factor is made in supernodes: the first one, and those after
        a factor of at least SUPERNODAL_FILL entries of L per contact."""
        return self.fill_per_contact is None or supernodal_after(self.fill_per_contact)

    def store(self, keys: np.ndarray, factor: SPDFactor) -> None:
        """Make ``factor`` (of N on contacts ``keys``, in that order) the current one."""
        self.factor = factor
        self.stale = False
        self.state[fk.N_FACTOR] += 1
        if factor.dense:
            return
        size = factor.n + factor.spare
        self.slot_keys = np.full(size, -1, dtype=np.int64)
        self.slot_keys[:factor.n] = keys
        self._sorted_keys = np.zeros(size, dtype=np.int64)
        self._sorted_slots = np.zeros(size, dtype=np.int64)
        fk.index_slots(self.slot_keys, self._sorted_keys, self._sorted_slots, self.state)
        self.state[fk.FILL0] = factor.slots.fill()
        self.fill_per_contact = factor.fill / max(factor.n, 1)

    def compiled_sets(self) -> tuple[int, bool, tuple]:
        """(limit, supernodal, nd): sets of fewer contacts than limit (and more than
        DENSE_LIMIT) may be refactorised by compiled code (factor_kernels.refactorise), in
        supernodes or not and in the order ``factorise`` would choose (nd: the contact
        ordering's state, ContactOrdering.compiled); limit 0 while there is no sparse factor,
        the size where nested dissection may pay while that is not yet decided, else every set."""
        nd = self.ordering.compiled()
        if self.factor is None or self.factor.dense or self.fill_per_contact is None:
            return 0, False, nd
        limit = self.ordering.min_contacts if self.ordering.pays is None else np.iinfo(np.int64).max
        return limit, self._supernodal(), nd

    def adopt(self, h: tuple, slot_keys: np.ndarray, sorted_keys: np.ndarray, sorted_slots: np.ndarray,
              n: int, pivot_ratio: float, nd: tuple) -> None:
        """Make the factor that compiled code refactorised (factor_kernels.refactorise, which
        stored it in the state) the current one: handle h, n contacts, its slot arrays, and
        the contact ordering's state nd after it."""
        self.factor = SPDFactor.adopted(SlotFactor.adopt(h), n, pivot_ratio)
        self.slot_keys, self._sorted_keys, self._sorted_slots = slot_keys, sorted_keys, sorted_slots
        self.fill_per_contact = self.factor.fill / max(n, 1)
        self.ordering.adopt(nd)

    def sparse(self) -> bool:
        """Whether the current factor is a sparse one (stale or not)."""
        return self.factor is not None and not self.factor.dense

    def usable(self) -> bool:
        """Whether the next sparse solve can try the current factor (a sparse one, not stale)."""
        return self.factor is not None and not self.factor.dense and not self.stale

    def kernel_args(self) -> tuple:
        """(h, state, fill_growth, pivot_floor, slot_keys, sorted_keys, sorted_slots): the
        cache as jamflow.linalg.factor_kernels takes it (valid until the next store)."""
        return (self.factor.slots.handle, self.state, self.fill_growth, ROWADD_PIVOT, self.slot_keys,
                self._sorted_keys, self._sorted_slots)

    def solve(self, operator, rhs: np.ndarray, keys: np.ndarray, rtol: float,
              x0: np.ndarray | None = None, atol: float = 0.0, idx: np.ndarray | None = None) -> np.ndarray | None:
        """CG solution of N_SS x = rhs (operator: a jamflow.core.contact_operator.ContactOperator
        of a closed set and idx (n,) ascending the contacts S of the solve, all when None; or a
        sparse CSC matrix, rows sorted, which is then N_SS itself; keys (n,) the contacts' keys)
        to relative residual rtol (or absolute 2-norm residual atol, whichever is larger),
        started from x0 (default 0), preconditioned by the current factor after row changes to
        this set; or None when the cache does not fit (the caller then factorises). Dense sets
        (at most DENSE_LIMIT contacts) are always refactorised."""
        if not self.usable() or isinstance(operator, np.ndarray):
            return None
        if not isinstance(operator, ContactOperator):
            operator = ContactOperator.assembled(operator)
        nc = operator.shape[0]
        idx = np.arange(nc) if idx is None else np.ascontiguousarray(idx, dtype=np.int64)
        out = np.empty(rhs.size)
        start = np.zeros(rhs.size) if x0 is None else np.ascontiguousarray(x0, dtype=np.float64)
        status = fk.cache_solve(*self.kernel_args(), operator.op, idx, subset_positions(idx, nc),
                                np.ascontiguousarray(rhs, dtype=np.float64), np.ascontiguousarray(keys, dtype=np.int64),
                                float(rtol), float(atol), start, out)
        return out if status == fk.SOLVED else None
