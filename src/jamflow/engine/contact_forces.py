"""Contact forces of hard frictionless particles: the linear complementarity problem

    f >= 0,   w = N f + g >= 0,   f_a w_a = 0   for every closed contact a,

with N = T^t T on the closed contacts and g the affine gap rate |gamma> (units
xi0 = gammadot = 1; w is then the gap opening rate dh/dt). Equivalently
f = argmin_{f >= 0} 1/2 |T f|^2 + g.f; the velocities V = T f are unique even when
N is singular (redundant contacts), the forces need not be.

Method: primal active set, warm-started. On the active set A (contacts held
closed with f > 0) solve N_AA f_A = -g_A with a Cholesky (L D L^t) factor,
jamflow.linalg.factor (the pivots of an SPD matrix are bounded below by its smallest
eigenvalue, so a tiny pivot flags an exactly singular N_AA). Then drop the most
negative force, or admit the most violated gap rate, until the KKT conditions hold.

A singular N_AA has a self-stress s (T_A s = 0):
* <s|g> = 0 (a redundant, finite cluster): V does not depend on it, one contact of
  its support leaves A (its gap is then held closed by the others);
* <s|g> < 0 and s >= 0: the self-stress resists shear with a diverging
  amplitude: the system is shear-jammed, s is returned as the jammed force f0;
* otherwise the most negative component of s would be driven to -infinity: that
  contact leaves A.
"""
from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np
import scipy.sparse as sp

from jamflow.core.contact_operator import ContactOperator, abs_product, subset_positions, subset_product
from jamflow.core.errors import LCPError
from jamflow.engine.settings import LCPTolerances
from jamflow.linalg import cholmod_kernels as ck
from jamflow.linalg import factor_kernels as fk
from jamflow.linalg.factor import DENSE_LIMIT, FactorCache, SPDFactor, spare_slots


@dataclass
class LCPResult:
    """Solution on the closed set (Nc contacts).

    forces (Nc,), active (Nc,) bool, rates w (Nc,) = N f + g (the velocities
    V = T f follow with ``jamflow.core.network.apply_T``).
    jammed: a feasible self-stress resisting shear was found; then null_vector
    (Nc,) is it, unit norm and non-negative (forces are then undefined: zeros).
    kkt: min_f, min_w (relative), max_fw (relative), iterations, n_redundant,
    n_excluded (contacts left out by the anti-cycling rule, CYCLE_TOGGLES),
    backward (backward_residual of the forces; NaN where not checked).
    """

    forces: np.ndarray
    active: np.ndarray
    rates: np.ndarray
    jammed: bool
    null_vector: np.ndarray | None
    kkt: dict


@nb.njit(cache=True)
def _principal_csc(indptr, indices, data, idx, n):
    """CSC arrays of the principal submatrix on the sorted indices idx (rows
    stay sorted: the renumbering is monotone), in one branch-free pass; int32
    indices, which scipy.sparse keeps without a copy (59 against 93 us for two
    passes and int64 at Nc = 2289)."""
    new = np.full(n, -1, dtype=np.int64)
    for k in range(idx.size):
        new[idx[k]] = k
    bound = 0
    for k in range(idx.size):
        bound += indptr[idx[k] + 1] - indptr[idx[k]]
    out_ptr = np.empty(idx.size + 1, dtype=np.int32)
    out_idx = np.empty(bound, dtype=np.int32)
    out_val = np.empty(bound)
    u = 0
    out_ptr[0] = 0
    for k in range(idx.size):
        for t in range(indptr[idx[k]], indptr[idx[k] + 1]):
            row = new[indices[t]]
            out_idx[u] = row  # overwritten by the next entry when row < 0 (not in idx)
            out_val[u] = data[t]
            u += row >= 0
        out_ptr[k + 1] = u
    return out_ptr, out_idx[:u], out_val[:u]


CYCLE_TOGGLES = 3
"""Anti-cycling, in two stages. Once a contact has been released this many times in one
solve (re-admitted in between) the active set is cycling: with CG solutions the sign
decisions are only as good as cg_rtol, so the rest of the solve uses exact
factorisations. In a degenerate (singular) set the most-violated rule itself can
cycle: once a contact has been released this many times more with exact solves, the
rest of the solve also takes least-index choices (Bland's rule), which end the cycle
but can take many more changes (a 3D N = 512 gap projection needed 1,476 with the
most-violated rule and did not finish in 3,364 with Bland's). In a problem with
equalities (a gap projection) a contact released twice as often is left out of
the rest of the solve: admitting it creates a self-stress with the held contacts
that only its own release removes. Its w < 0 stays in the result (kkt min_w,
n_excluded); the force solve never excludes and raises LCPError instead."""


class _ActiveSetChoices:
    """Which contact enters or leaves the active set, with the anti-cycling rule."""

    def __init__(self, nc: int, may_exclude: bool, exact: bool):
        self.releases = np.zeros(nc, dtype=np.int64)
        self.exact_releases = np.zeros(nc, dtype=np.int64)  # those made with exact solves
        self.may_exclude = may_exclude
        self.exact = exact  # exact factorisations from now on (no factor cache, no CG)
        self.cycling = False  # least-index choices from now on
        self.n_excluded = 0

    def after_inexact(self, releases: np.ndarray) -> None:
        """Take the release counts of the compiled iterations (CG solves): exact solves
        from now on if a contact reached CYCLE_TOGGLES."""
        self.releases = releases
        self.exact |= bool((releases >= CYCLE_TOGGLES).any())

    def pick(self, candidates: np.ndarray, score: np.ndarray) -> int:
        """Among sorted contact indices, the one of lowest score (lowest index once cycling)."""
        return int(candidates[0] if self.cycling else candidates[np.argmin(score)])

    def release(self, a: int, active: np.ndarray, excluded: np.ndarray) -> None:
        active[a] = False
        self.releases[a] += 1
        if self.exact:
            self.exact_releases[a] += 1
            self.cycling |= bool(self.exact_releases[a] >= CYCLE_TOGGLES)
        else:
            self.exact |= bool(self.releases[a] >= CYCLE_TOGGLES)
        if self.may_exclude and self.releases[a] >= 2 * CYCLE_TOGGLES:
            excluded[a] = True
            self.n_excluded += 1


def _covers_all(idx: np.ndarray, n: int) -> bool:
    """Whether idx (unique indices) is 0..n-1 in order."""
    return idx.size == n and (n == 0 or (idx[0] == 0 and idx[-1] == n - 1 and bool((np.diff(idx) == 1).all())))


def restrict(matrix, idx: np.ndarray):
    """Principal submatrix matrix[idx][:, idx] for unique idx (sorted idx keep the
    rows of a sparse result sorted); dense below DENSE_LIMIT. Sorted idx covering
    every row (most active sets: every closed contact) return the matrix itself,
    not a copy (a sparse one as CSC with sorted rows)."""
    if isinstance(matrix, np.ndarray):
        if _covers_all(idx, matrix.shape[0]):
            return matrix
        return matrix.take(idx, axis=0).take(idx, axis=1)
    csc = matrix if sp.isspmatrix_csc(matrix) else sp.csc_matrix(matrix)
    csc.sort_indices()
    if _covers_all(idx, csc.shape[0]) and idx.size > DENSE_LIMIT:
        return csc
    ptr, rows, vals = _principal_csc(csc.indptr, csc.indices, csc.data, np.asarray(idx, dtype=np.int64), csc.shape[0])
    sub = sp.csc_matrix((vals, rows, ptr), shape=(idx.size, idx.size))
    return sub.toarray() if idx.size <= DENSE_LIMIT else sub


def solve_contact_forces(N, g: np.ndarray, warm: np.ndarray | None = None,
                         tol: LCPTolerances = LCPTolerances(), fixed: np.ndarray | None = None,
                         apply_T=None, keys: np.ndarray | None = None, cache: FactorCache | None = None,
                         guess: np.ndarray | None = None) -> LCPResult:
    """Solve the LCP on the closed contacts.

    N: (Nc, Nc) operator T^t T of the closed contacts, dense, sparse or a ContactOperator
    (jamflow.core.contact_operator; with a cache, a sparse N is wrapped in one). g: (Nc,)
    affine gap rates (or gaps, for a position projection). warm: (Nc,) bool
    initial active set. fixed: (Nc,) bool contacts held as equalities (w_a = 0,
    f_a of any sign); they stay active unless they are redundant. apply_T:
    optional callable f (Nc,) -> T f, used to confirm a self-stress by |T s|
    directly (sqrt(s.N s) loses half the digits). keys (Nc,) and cache: reuse
    a factorisation from earlier solves (see FactorCache); a fresh one, with
    the exact singularity analysis, is made whenever the cached one fails.
    guess: (Nc,) forces of the last step: the first feasible iterate (clipped
    to f >= 0 on the warm set) and the start of the first CG solve.

    The iterate f stays feasible (f >= 0 on the free contacts, zero off the
    active set) and the energy 1/2 |T f|^2 + g.f never increases: a contact
    leaves the active set only where the step towards the solution on the set
    (or along a self-stress) first drives its force to zero (ratio test).
    """
    nc = N.shape[0]
    fixed = np.zeros(nc, dtype=bool) if fixed is None else np.asarray(fixed, dtype=bool).copy()
    active = np.zeros(nc, dtype=bool) if warm is None else np.asarray(warm, dtype=bool).copy()
    limit = tol.max_iter + 2 * nc
    compiled = cache is not None and not isinstance(N, np.ndarray)
    g = np.ascontiguousarray(g, dtype=np.float64)
    guess = np.zeros(0) if guess is None else np.ascontiguousarray(guess, dtype=np.float64)
    if compiled:
        N = N if isinstance(N, ContactOperator) else ContactOperator.assembled(N)
        keys = np.ascontiguousarray(keys, dtype=np.int64)
        if cache.sparse():  # the common case: the whole solve in one compiled call
            out = solve_compiled(limit, N.op, g, keys, fixed, active, guess, tol.force, tol.rate, tol.cg_rtol,
                                 tol.cg_atol, tol.pivot, bool(np.isfinite(tol.backward)), *cache.compiled_sets(),
                                 *cache.kernel_args())
            status, iteration, f, start, releases, excluded, w, active, kkt, made, refactorised = out
            if refactorised:
                cache.adopt(*made)
            if status == SOLVED:
                res = LCPResult(forces=f, active=active, rates=w, jammed=False, null_vector=None,
                                kkt=kkt_dict(kkt, iteration))
                check_backward(res, g, fixed, tol, kkt[3])
                return res
            choices = _ActiveSetChoices(nc, may_exclude=bool(fixed.any()), exact=False)
            choices.after_inexact(releases)
            return _general_path(N, g, f, start, active, excluded, fixed, choices, iteration, limit, tol, apply_T,
                                 keys, cache, compiled, resume=True)
    active |= fixed
    excluded = np.zeros(nc, dtype=bool)
    f = np.zeros(nc)
    _warm_forces(f, active, fixed, guess)
    start = f.copy()  # CG start: the last solution on a nearby set
    choices = _ActiveSetChoices(nc, may_exclude=bool(fixed.any()), exact=cache is None)
    return _general_path(N, g, f, start, active, excluded, fixed, choices, -1, limit, tol, apply_T, keys, cache,
                         compiled)


def _general_path(N, g, f, start, active, excluded, fixed, choices, iteration, limit, tol, apply_T, keys, cache,
                  compiled, resume: bool = False) -> LCPResult:
    """The active-set loop of solve_contact_forces after ``iteration`` (its state: the
    iterate f, the CG starts, the active and excluded sets, the anti-cycling choices), with
    fresh factorisations and the exact singular analysis where the factor cache cannot serve;
    ``resume``: at ``iteration`` itself, which solve_compiled handed over."""
    nc = g.size
    gscale = float(np.abs(g).max()) if nc and np.abs(g).max() > 0 else 1.0
    n_redundant = 0
    while True:
        resumed, resume = resume, False
        if not resumed:
            iteration += 1
        if not resumed and compiled and not choices.exact and cache.usable():
            # the iterations that need no new factorisation run compiled (_iterate); the others,
            # and all once the set cycles, take the general path below
            iteration, w = _iterate(iteration, limit, N.op, g, keys, fixed, active, excluded, f, start,
                                    choices.releases, tol.force, tol.rate * gscale, tol.cg_rtol, tol.cg_atol,
                                    *cache.kernel_args(), np.zeros(0))
            choices.after_inexact(choices.releases)
            if w.size:
                res = _result(N, g, f, active, False, None, iteration, n_redundant, fixed, choices.n_excluded, w)
                _check_backward(res, N, g, fixed, tol)
                return res
        if iteration >= limit:
            break
        idx = np.flatnonzero(active)
        free = ~fixed[idx]
        if choices.exact:
            cache, compiled = None, False  # exact solves from now on
        if idx.size:
            z = (cache.solve(N, -g[idx], keys[idx], tol.cg_rtol, start[idx], tol.cg_atol, idx=idx)
                 if cache is not None and idx.size > DENSE_LIMIT else None)  # dense sets: a fresh factor
            if z is None:
                if cache is not None and isinstance(N, ContactOperator):
                    fac = cache.factorise_subset(N, idx, keys[idx], lambda N=N, idx=idx: restrict(N.matrix(), idx))
                else:
                    sub = restrict(N.matrix() if isinstance(N, ContactOperator) else N, idx)
                    fac = cache.factorise(sub, keys[idx]) if cache is not None else SPDFactor(sub)
                if cache is not None and fac.pivot_ratio >= tol.pivot:
                    cache.store(keys[idx], fac)
            if z is None and fac.pivot_ratio < tol.pivot:
                s, resid = fac.null_vector()
                if apply_T is not None:
                    full = np.zeros(nc)
                    full[idx] = s
                    resid = float(np.linalg.norm(apply_T(full)))
                # a tiny pivot makes the solve meaningless (the sign of the lowest eigenvalue is
                # rounding), so s decides what leaves; only a jammed verdict needs |T s| < null
                confirmed = resid < tol.null or fac.pivot_ratio == 0.0  # a broken-down Cholesky is singular
                work = float(s @ g[idx])
                if work > 0:
                    s, work = -s, -work
                if abs(work) <= tol.redundant * np.linalg.norm(g[idx]):
                    # no work along s: T f and the energy do not change on it, one contact goes
                    if not (free & (s < 0)).any():
                        s = -s
                    _leave_along(f, idx, s, free & (s < 0), fixed, active, excluded, choices, redundant=True)
                    n_redundant += 1
                    continue
                loose = free & (s < -tol.force * np.abs(s).max())
                if loose.any():
                    # the energy falls without bound along s until a free force reaches zero
                    _leave_along(f, idx, s, loose, fixed, active, excluded, choices, redundant=False)
                    continue
                if confirmed:
                    f0 = np.zeros(nc)
                    f0[idx] = np.clip(s, 0.0, None)
                    norm = np.linalg.norm(f0)
                    f0 = f0 / norm if norm > 0 else f0  # zero only for an inconsistent set of equalities
                    return _result(N, g, np.zeros(nc), active, True, f0, iteration, n_redundant, fixed,
                                   choices.n_excluded)
            if z is None:
                z = fac.solve(-g[idx])
            start[idx] = z
            pulling = free & (z < -tol.force * np.abs(z).max())
            if pulling.any():
                _step_to_first_release(f, idx, z, pulling, active, excluded, choices)
                continue
            f[:] = 0.0
            f[idx] = z
        w = N @ f + g
        cand = np.flatnonzero(~active & ~excluded & (w < -tol.rate * gscale))
        if cand.size == 0:
            res = _result(N, g, f, active, False, None, iteration, n_redundant, fixed, choices.n_excluded, w)
            _check_backward(res, N, g, fixed, tol)
            return res
        active[choices.pick(cand, w[cand])] = True
    raise LCPError(f"contact-force active set did not converge in {limit} changes (Nc = {nc})")


@nb.njit(cache=True)
def _warm_forces(f, active, fixed, guess):
    """The first feasible iterate: f_a = guess_a on the active set (clipped to >= 0 where
    free; NaN stays NaN, as np.clip), f unchanged elsewhere; an empty guess (none) leaves f."""
    if guess.size == 0:
        return
    for a in range(f.size):
        if active[a]:
            f[a] = guess[a] if fixed[a] or not guess[a] < 0.0 else 0.0


SOLVED, GENERAL = 0, 1
"""Status of solve_compiled: the forces are found, or the general path must go on."""


def kkt_dict(kkt, iterations: int) -> dict:
    """LCPResult.kkt of a compiled solve from (min_f, min_w, max_fw, ...): no redundant or
    excluded contacts there; backward NaN until check_backward stores it."""
    return {"min_f": float(kkt[0]), "min_w": float(kkt[1]), "max_fw": float(kkt[2]), "iterations": iterations,
            "n_redundant": 0, "n_excluded": 0, "backward": float("nan")}


@nb.njit(cache=True)
def solve_compiled(limit, op, g, keys, fixed, warm, guess, force_tol, rate_tol, rtol, atol, pivot_tol, certify,
                   refactor_below, supernodal, nd, h, state, fill_growth, pivot_floor, slot_keys, sorted_keys,
                   sorted_slots):
    """solve_contact_forces with a sparse factor cache (its kernel_args last), as far as no
    exact singular analysis is needed and the set does not cycle. Where the cache refuses a
    set of more than DENSE_LIMIT and fewer than ``refactor_below`` contacts it is
    refactorised here (factor_kernels.refactorise, in supernodes if ``supernodal``, ordered
    by the contact ordering nd where it orders the set; the old factor freed) and solved
    exactly, as the general path does (FactorCache.compiled_sets gives the three). Returns
    (status, iteration, f, start, releases, excluded, w, active, kkt, made, refactorised).
    SOLVED: f the forces (tolerated small negative ones zeroed), w = N f + g, active the
    contacts carrying force or fixed, kkt (min_f, min_w, max_fw, backward_residual: NaN unless
    ``certify``, which a tolerance that is never checked does not ask for). GENERAL:
    the state (iterate f, CG starts, releases, excluded, active) from which the general path
    goes on at ``iteration`` itself; w and kkt are then empty. made: (h, slot_keys,
    sorted_keys, sorted_slots, n, pivot_ratio, nd) of the last factor made here and the
    contact ordering after it, for FactorCache.adopt when ``refactorised`` (else the cache's
    own, nd unchanged)."""
    nc = g.size
    active = warm.copy()
    for a in range(nc):
        active[a] |= fixed[a]
    excluded = np.zeros(nc, dtype=np.bool_)
    gmax = 0.0
    for a in range(nc):
        gmax = _nan_max(gmax, abs(g[a]))
    rate_floor = rate_tol * (gmax if gmax > 0 else 1.0)
    f = np.zeros(nc)
    _warm_forces(f, active, fixed, guess)
    start = f.copy()
    releases = np.zeros(nc, dtype=np.int64)
    refactorised = False
    made_n, made_ratio = 0, 0.0
    iteration = 0
    z_first = np.zeros(0)
    while True:
        iteration, w = _iterate(iteration, limit, op, g, keys, fixed, active, excluded, f, start, releases, force_tol,
                                rate_floor, rtol, atol, h, state, fill_growth, pivot_floor, slot_keys, sorted_keys,
                                sorted_slots, z_first)
        if w.size or nc == 0:
            break
        made = (h, slot_keys, sorted_keys, sorted_slots, made_n, made_ratio, nd)
        idx = np.flatnonzero(active)
        m = idx.size
        ok = iteration < limit and not (releases >= CYCLE_TOGGLES).any() and DENSE_LIMIT < m < refactor_below
        if ok:  # the cache refused this set: a fresh factor and its exact solution, as the general path
            ok, h2, sk, so, ss, ratio, nd2 = fk.refactorise(h, state, op, idx, keys[idx], spare_slots(m), pivot_tol,
                                                         supernodal, nd)
        if not ok:  # the general path's exact analysis decides
            return GENERAL, iteration, f, start, releases, excluded, w, active, np.empty(0), made, refactorised
        h, slot_keys, sorted_keys, sorted_slots, nd = h2, sk, so, ss, nd2
        refactorised, made_n, made_ratio = True, m, ratio
        b = np.zeros(slot_keys.size)
        for t in range(m):
            b[t] = -g[idx[t]]
        x = np.empty(slot_keys.size)
        if not ck.solve_into(h, b, x):
            raise RuntimeError("cholmod_solve2 failed")
        z_first = x[:m].copy()
    made = (h, slot_keys, sorted_keys, sorted_slots, made_n, made_ratio, nd)
    forces, changed, min_free = _tolerated(f, fixed)
    if changed:
        every = np.arange(nc)
        subset_product(op, every, every, forces, w)
        for a in range(nc):
            w[a] += g[a]
    kkt = np.empty(4)
    kkt[0], kkt[1], kkt[2] = _kkt_residuals(forces, w, g, fixed, min_free)
    on = np.empty(nc, dtype=np.bool_)
    for a in range(nc):
        on[a] = forces[a] > 0 or fixed[a]
        active[a] &= on[a]
    kkt[3] = _backward_compiled(op, g, forces, w, on, gmax) if certify else np.nan
    return SOLVED, iteration, forces, start, releases, excluded, w, active, kkt, made, refactorised


@nb.njit(cache=True)
def _backward_compiled(op, g, f, w, on, gmax):
    """backward_residual of an operator tuple (gmax = max |g|, NaN propagating)."""
    found = False
    resid = 0.0
    for a in range(f.size):
        if on[a]:
            resid = _nan_max(resid, abs(w[a])) if found else abs(w[a])
            found = True
    if not found:
        return 0.0
    scale = abs_product(op, f)
    smax = scale[0]
    for a in range(1, scale.size):
        smax = _nan_max(smax, scale[a])
    denom = smax + gmax
    if denom > 0:
        return resid / denom
    return np.inf if resid > 0 else 0.0


@nb.njit(cache=True)
def _iterate(iteration, limit, op, g, keys, fixed, active, excluded, f, start, releases, force_tol, rate_floor,
             rtol, atol, h, state, fill_growth, pivot_floor, slot_keys, sorted_keys, sorted_slots, z_first):
    """Active-set iterations of solve_contact_forces from ``iteration`` on, with the
    factor cache's compiled solves, as long as no factorisation is needed and the set
    does not cycle; z_first (|active|,), when not empty, is the solution on the active set
    at ``iteration`` (from a fresh factor: solve_compiled). Updates active, f, start and
    releases in place and returns (iteration, w): w (Nc,) = N f + g once the KKT
    conditions hold at that iteration, else an empty w and the iteration that needs a
    new factor or the general path (the cache refused, a contact reached CYCLE_TOGGLES
    releases, or limit was reached).
    op: N of the closed set (jamflow.core.contact_operator); rate_floor: tol.rate * max|g|."""
    nc = g.size
    w = np.empty(nc)
    every = np.arange(nc)
    given = z_first.size > 0
    while iteration < limit:
        idx = np.flatnonzero(active)
        m = idx.size
        if m:
            if given:
                z = z_first.copy()
                given = False
            else:
                rhs = np.empty(m)
                x0 = np.empty(m)
                for t in range(m):
                    rhs[t] = -g[idx[t]]
                    x0[t] = start[idx[t]]
                z = np.empty(m)
                if fk.cache_solve(h, state, fill_growth, pivot_floor, slot_keys, sorted_keys, sorted_slots, op, idx,
                                  subset_positions(idx, nc), rhs, keys[idx], rtol, atol, x0, z) != fk.SOLVED:
                    return iteration, np.empty(0)
            zmax = 0.0
            for t in range(m):
                start[idx[t]] = z[t]
                zmax = max(zmax, abs(z[t]))
            pulling = np.zeros(m, dtype=np.bool_)
            for t in range(m):
                pulling[t] = not fixed[idx[t]] and z[t] < -force_tol * zmax
            if pulling.any():
                iteration += 1
                cycling = False
                for a in _step_towards(f, idx, z, pulling, False):
                    active[a] = False
                    releases[a] += 1
                    cycling |= releases[a] >= CYCLE_TOGGLES
                if cycling:
                    return iteration, np.empty(0)
                continue
            f[:] = 0.0
            for t in range(m):
                f[idx[t]] = z[t]
        subset_product(op, every, every, f, w)
        best = -1
        for a in range(nc):
            w[a] += g[a]
            if not active[a] and not excluded[a] and w[a] < -rate_floor and (best < 0 or w[a] < w[best]):
                best = a
        if best < 0:
            return iteration, w
        active[best] = True
        iteration += 1
    return iteration, np.empty(0)


def _check_backward(res: LCPResult, N, g: np.ndarray, fixed: np.ndarray, tol: LCPTolerances) -> None:
    """check_backward with the backward error computed here."""
    if np.isfinite(tol.backward):
        check_backward(res, g, fixed, tol, backward_residual(N, g, res.forces, res.rates, (res.forces > 0) | fixed))


def check_backward(res: LCPResult, g: np.ndarray, fixed: np.ndarray, tol: LCPTolerances, backward: float) -> None:
    """Store the backward error ``backward`` of the forces (backward_residual) in res.kkt
    (unless tol.backward is infinite) and raise LCPError beyond tol.backward: fail loudly,
    never return wrong forces."""
    if not np.isfinite(tol.backward):
        return
    on = (res.forces > 0) | fixed
    res.kkt["backward"] = float(backward)
    if not res.kkt["backward"] <= tol.backward:
        raise LCPError(f"contact forces leave a backward error {res.kkt['backward']:.2e} above the tolerance "
                       f"{tol.backward:.0e} ({g.size} closed contacts, {int(on.sum())} carrying force)")


def _step_to_first_release(f, idx, z, pulling, active, excluded, choices) -> None:
    """Ratio test towards the solution z (|idx|,) on the active set (_step_towards),
    then release the contacts that block it (the first only once cycling, or when
    t > 0)."""
    for a in _step_towards(f, idx, z, pulling, choices.cycling):
        choices.release(int(a), active, excluded)


@nb.njit(cache=True)
def _step_towards(f, idx, z, pulling, first_only):
    """Move the feasible iterate f (Nc,) to f + t (z - f) with the largest t in [0, 1)
    that keeps the pulling (free, z < 0) forces on the active set idx (|idx|,)
    non-negative, and zero the forces of the contacts that block it: the lowest-index
    one when ``first_only`` or t > 0, else (t = 0: pulling contacts whose force is
    already zero, as in a warm start) all of them. Returns those contacts (indices
    into f), ascending."""
    m = idx.size
    ratio = np.full(m, np.inf)
    for t in range(m):
        if pulling[t]:
            ratio[t] = f[idx[t]] / (f[idx[t]] - z[t])
    t_min = ratio.min()
    for t in range(m):
        f[idx[t]] += t_min * (z[t] - f[idx[t]])
    blocking = np.flatnonzero(ratio <= t_min)
    if first_only or t_min > 0:
        blocking = blocking[:1]
    released = idx[blocking]
    for a in released:
        f[a] = 0.0
    return released


def _leave_along(f, idx, s, loose, fixed, active, excluded, choices, redundant: bool) -> None:
    """Move the iterate f (Nc,) along the self-stress s (|idx|,), which changes
    neither T f nor, when redundant, the energy, until the first loose (free,
    negative) component reaches zero force, and release that contact. A
    redundant contact leaves for good (its gap is held by the others); with no
    loose component, the contact of largest |s| (an equality) is dropped."""
    if loose.any():
        ratio = np.where(loose, f[idx] / np.where(loose, -s, 1.0), np.inf)
        blocking = np.flatnonzero(ratio <= ratio.min())
        k = int(blocking[0] if choices.cycling else blocking[np.argmin(s[blocking])])
    else:
        k = int(np.argmax(np.abs(s)))
    f[idx] -= (f[idx[k]] / s[k]) * s
    drop = idx[k]
    f[drop] = 0.0
    if redundant:
        active[drop] = fixed[drop] = False
        excluded[drop] = True
    else:
        choices.release(drop, active, excluded)


def backward_residual(N, g: np.ndarray, f: np.ndarray, w: np.ndarray, on: np.ndarray) -> float:
    """Normwise backward error max_a |w_a| / (max_b (|N| |f|)_b + max_b |g_b|) of
    w = N f + g over the contacts ``on`` (bool (Nc,)): the relative change of N
    and g that would make the residual exact. Independent of the conditioning of
    N: a backward-stable solve in double precision leaves ~1e-16 however close
    to jamming, where max |f_a w_a| / (max f max |g|) grows as eps cond(N) (the
    representation floor of f); a CG solve to relative 2-norm residual rtol
    leaves at most rtol sqrt(Nc)."""
    if not on.any():
        return 0.0
    if isinstance(N, np.ndarray):
        scale = np.abs(N) @ np.abs(f)
    else:
        scale = (N if isinstance(N, ContactOperator) else ContactOperator.assembled(N)).abs_product(f)
    resid = float(np.abs(w[on]).max())
    denom = float(scale.max() + np.abs(g).max())
    return resid / denom if denom > 0 else (np.inf if resid > 0 else 0.0)


@nb.njit(cache=True)
def _tolerated(f, fixed):
    """(f with its free non-positive forces zeroed, whether one of them was nonzero, the
    smallest free force before zeroing: 0 for none, NaN if one is NaN, as NumPy's min):
    f (Nc,), fixed (Nc,) bool. A NaN free force is zeroed and counts as nonzero."""
    out = f.copy()
    changed = False
    min_free = 0.0
    n_free = 0
    for a in range(f.size):
        if fixed[a]:
            continue
        min_free = f[a] if n_free == 0 else _nan_min(min_free, f[a])
        n_free += 1
        if not f[a] > 0.0:
            changed |= f[a] != 0.0
            out[a] = 0.0
    return out, changed, min_free


@nb.njit(cache=True)
def _nan_min(a, b):
    """min(a, b), NaN if either is NaN (as NumPy's min)."""
    if a != a or b != b:
        return np.nan
    return a if a < b else b


@nb.njit(cache=True)
def _nan_max(a, b):
    """max(a, b), NaN if either is NaN (as NumPy's max)."""
    if a != a or b != b:
        return np.nan
    return a if a > b else b


@nb.njit(cache=True)
def _kkt_residuals(f, w, g, fixed, min_free):
    """(min_f, min_w, max_fw) of LCPResult.kkt: the smallest free force relative to max f, the
    smallest rate relative to max |g|, and max |f_a w_a| over free contacts relative to both.
    A NaN in w or in a free f_a w_a makes its entry NaN; a scale that is not positive (NaN
    included) is 1, as in the NumPy expressions this replaces."""
    gmax = 0.0
    for a in range(g.size):
        gmax = _nan_max(gmax, abs(g[a]))
    fmax = -np.inf
    for a in range(f.size):
        fmax = _nan_max(fmax, f[a])
    gscale = gmax if gmax > 0 else 1.0
    fscale = fmax if fmax > 0 else 1.0
    min_w = np.inf
    max_fw = 0.0
    for a in range(w.size):
        min_w = _nan_min(min_w, w[a])
        if not fixed[a]:
            max_fw = _nan_max(max_fw, abs(f[a] * w[a]))
    return min_free / fscale, (min_w / gscale if w.size else 0.0), max_fw / (fscale * gscale)


def _result(N, g, f, active, jammed, f0, iterations, n_redundant, fixed, n_excluded,
            w: np.ndarray | None = None) -> LCPResult:
    """The LCPResult of forces f (Nc,), with the tolerated small negative free
    forces zeroed; w: N f + g when already computed (reused if nothing was zeroed)."""
    fixed = np.ascontiguousarray(fixed, dtype=np.bool_)
    f, changed, min_free = _tolerated(np.ascontiguousarray(f, dtype=np.float64), fixed)
    if w is None or changed:
        w = N @ f + g
    min_f, min_w, max_fw = _kkt_residuals(f, w, np.ascontiguousarray(g, dtype=np.float64), fixed, min_free)
    kkt = {
        "min_f": min_f,
        "min_w": min_w,
        "max_fw": max_fw,
        "iterations": iterations,
        "n_redundant": n_redundant,
        "n_excluded": n_excluded,
        "backward": float("nan"),  # set where the solve is checked (LCPTolerances.backward finite)
    }
    return LCPResult(forces=f, active=active & ((f > 0) | fixed) if not jammed else active,
                     rates=w, jammed=jammed, null_vector=f0, kkt=kkt)
