"""Compiled kernels of ``jamflow.linalg.factor.FactorCache``: following a contact set by row
changes of the CHOLMOD factor, and the CG solve it preconditions.

The cache is passed as ``(h, state, fill_growth, pivot_floor, slot_keys, sorted_keys,
sorted_slots)`` (FactorCache.kernel_args): h the factor's handle
(jamflow.linalg.cholmod_kernels), state int64 (STATE_SIZE,) its flags and counters (indices
below), fill_growth and pivot_floor the refresh bounds of ``follow``, slot_keys int64 (S,) the
contact key of each slot (-1: an
identity slot), sorted_keys / sorted_slots int64 (S,) the occupied slots' keys in
ascending order and their slots (the first state[OCCUPIED] entries).
"""
from __future__ import annotations

import numba as nb
import numpy as np

from jamflow.core.contact_operator import subset_column, subset_lower, subset_product
from jamflow.core.keys import positions_in
from jamflow.linalg import cholmod_kernels as ck
from jamflow.linalg.ordering import ranked_order

# indices in the state array
STALE, N_PCG, PCG_ITERATIONS, N_ROWADD, N_ROWDEL, FILL0, MAX_CHANGES, REFRESH_AFTER, OCCUPIED, N_TOO_MANY = range(10)
STALE_ITERATIONS, STALE_FILL, STALE_PIVOT, STALE_NO_SLOT, STALE_BREAKDOWN = 1, 2, 3, 4, 5
STALE_REASONS = {STALE_ITERATIONS: "CG iterations", STALE_FILL: "fill growth", STALE_PIVOT: "small pivot",
                 STALE_NO_SLOT: "no spare slot", STALE_BREAKDOWN: "CG breakdown"}
STALE_COUNTS = N_TOO_MANY + 1
"""state[STALE] is 0 for a usable factor, else why it went stale (a code above);
state[STALE_COUNTS + code] counts each reason, state[N_TOO_MANY] the sets refused
for more than state[MAX_CHANGES] changes."""
N_FACTOR = STALE_COUNTS + max(STALE_REASONS) + 1
"""state[N_FACTOR] counts the factors stored (by FactorCache.store or refactorise)."""
STATE_SIZE = N_FACTOR + 1

SOLVED, REFUSED = 1, 0


@nb.njit(cache=True)
def _go_stale(state, code):
    state[STALE] = code
    state[STALE_COUNTS + code] += 1


@nb.njit(cache=True)
def index_slots(slot_keys, sorted_keys, sorted_slots, state):
    """Refresh (sorted_keys, sorted_slots) from slot_keys."""
    occupied = np.flatnonzero(slot_keys >= 0)
    keys = slot_keys[occupied]
    order = np.argsort(keys, kind="mergesort")  # numba's quicksort is quadratic on the nearly sorted keys
    m = occupied.size
    for t in range(m):
        sorted_keys[t] = keys[order[t]]
        sorted_slots[t] = occupied[order[t]]
    state[OCCUPIED] = m


@nb.njit(cache=True)
def merge_slots(slot_keys, sorted_keys, sorted_slots, state, added_keys, added_slots):
    """index_slots after row changes in O(S) instead of a sort: the current index without the
    entries whose slot no longer holds their key, merged with the added (key, slot) pairs
    (keys absent from the index before). The same arrays as index_slots."""
    m_old = state[OCCUPIED]
    old_keys = sorted_keys[:m_old].copy()
    old_slots = sorted_slots[:m_old].copy()
    order = np.argsort(added_keys, kind="mergesort")
    t = u = w = 0
    while t < m_old or u < order.size:
        if t < m_old and slot_keys[old_slots[t]] != old_keys[t]:
            t += 1  # that contact left
            continue
        if u < order.size and (t == m_old or added_keys[order[u]] < old_keys[t]):
            sorted_keys[w], sorted_slots[w] = added_keys[order[u]], added_slots[order[u]]
            u += 1
        else:
            sorted_keys[w], sorted_slots[w] = old_keys[t], old_slots[t]
            t += 1
        w += 1
    state[OCCUPIED] = w


@nb.njit(cache=True)
def slots_of(keys, sorted_keys, sorted_slots, state):
    """Slot of each of keys (n,), -1 where it has none."""
    pos = positions_in(keys, sorted_keys[:state[OCCUPIED]])
    out = np.full(keys.size, -1, dtype=np.int64)
    for t in range(keys.size):
        if pos[t] >= 0:
            out[t] = sorted_slots[pos[t]]
    return out


@nb.njit(cache=True)
def follow(h, state, fill_growth, pivot_floor, slot_keys, sorted_keys, sorted_slots, op, idx, loc, keys):
    """Change the factor's rows to the contact set ``keys`` (n,) (the subset idx, loc of the
    operator op, jamflow.core.contact_operator): one row deletion per contact that left, one addition per
    contact that joined (into the first free slot after its neighbours in the
    elimination order). Returns the slot of each contact,
    or an empty array when the set is not followed (more than state[MAX_CHANGES]
    changes, no free slot, or a pivot below pivot_floor times the largest after the
    additions: a new self-stress); the last two mark the factor stale, as does fill
    grown past fill_growth times state[FILL0] (this set is still followed)."""
    slot = slots_of(keys, sorted_keys, sorted_slots, state)
    size = slot_keys.size
    present = np.zeros(size, dtype=np.bool_)
    n_new = 0
    for a in range(keys.size):
        if slot[a] >= 0:
            present[slot[a]] = True
        else:
            n_new += 1
    n_gone = 0
    for s in range(size):
        if slot_keys[s] >= 0 and not present[s]:
            n_gone += 1
    if n_gone + n_new > state[MAX_CHANGES]:
        state[N_TOO_MANY] += 1
        return np.zeros(0, dtype=np.int64)
    if n_gone + n_new == 0:
        return slot
    for s in range(size):
        if slot_keys[s] >= 0 and not present[s]:
            if not ck.rowdel(h, s):
                raise RuntimeError("cholmod_rowdel failed")
            slot_keys[s] = -1
            state[N_ROWDEL] += 1
    iperm, perm = h[4], h[9]
    added_keys = np.empty(n_new, dtype=np.int64)
    added_slots = np.empty(n_new, dtype=np.int64)
    n_added = 0
    for a in range(keys.size):
        if slot[a] >= 0:
            continue
        # the first free slot after the contact's neighbours in the elimination order (else the
        # last free one before them): eliminated after them, it adds little fill
        rows_a, vals_a = subset_column(op, idx, loc, a)
        after = -1
        for r in rows_a:
            if slot[r] >= 0:
                after = max(after, iperm[slot[r]])
        free = -1
        for pos in range(after + 1, size):
            if slot_keys[perm[pos]] < 0:
                free = perm[pos]
                break
        if free < 0:
            for pos in range(after, -1, -1):
                if slot_keys[perm[pos]] < 0:
                    free = perm[pos]
                    break
        if free < 0:
            _go_stale(state, STALE_NO_SLOT)
            index_slots(slot_keys, sorted_keys, sorted_slots, state)
            return np.zeros(0, dtype=np.int64)
        slot[a] = free
        m = 0
        for r in rows_a:
            m += slot[r] >= 0
        rows = np.empty(m, dtype=np.int64)
        vals = np.empty(m)
        u = 0
        for t in range(rows_a.size):
            if slot[rows_a[t]] >= 0:  # rows already in the factor, and this contact's own diagonal
                rows[u] = slot[rows_a[t]]
                vals[u] = vals_a[t]
                u += 1
        if not ck.rowadd(h, free, rows, vals):
            raise RuntimeError("cholmod_rowadd failed")
        slot_keys[free] = keys[a]
        added_keys[n_added], added_slots[n_added] = keys[a], free
        n_added += 1
        state[N_ROWADD] += 1
    merge_slots(slot_keys, sorted_keys, sorted_slots, state, added_keys, added_slots)
    if n_new:
        piv = ck.pivots(h)
        lo_p, hi_p = np.inf, 0.0
        for s in range(size):
            if slot_keys[s] >= 0:
                lo_p = min(lo_p, piv[s])
                hi_p = max(hi_p, piv[s])
        if not lo_p >= pivot_floor * hi_p:
            _go_stale(state, STALE_PIVOT)
            return np.zeros(0, dtype=np.int64)
    if ck.fill(h) > fill_growth * state[FILL0]:
        _go_stale(state, STALE_FILL)
    return slot


@nb.njit(cache=True)
def _precondition(h, slot, r, work, out_slots, z):
    """z = (A^-1 scattered r)[slot]: work (S,) is zero outside the slots."""
    for a in range(slot.size):
        work[slot[a]] = r[a]
    if not ck.solve_into(h, work, out_slots):
        raise RuntimeError("cholmod_solve2 failed")
    for a in range(slot.size):
        z[a] = out_slots[slot[a]]


@nb.njit(cache=True)
def pcg(h, slot, op, idx, loc, x, res, target, max_iter) -> int:
    """Preconditioned CG on N_SS (op, idx, loc: jamflow.core.contact_operator), continuing from x with residual
    res (both updated in place) until |res| <= target; returns the iterations, or -1
    on a breakdown (non-positive curvature) or after max_iter."""
    n = x.size
    size = h[4].size
    work = np.zeros(size)
    out_slots = np.empty(size)
    z = np.empty(n)
    q = np.empty(n)
    _precondition(h, slot, res, work, out_slots, z)
    p = z.copy()
    rz = res @ z
    for it in range(1, max_iter + 1):
        subset_product(op, idx, loc, p, q)
        pq = p @ q
        if pq <= 0.0 or rz <= 0.0:
            return -1
        alpha = rz / pq
        rr = 0.0
        for i in range(n):
            x[i] += alpha * p[i]
            res[i] -= alpha * q[i]
            rr += res[i] * res[i]
        if np.sqrt(rr) <= target:
            return it
        _precondition(h, slot, res, work, out_slots, z)
        rz_new = res @ z
        beta = rz_new / rz
        for i in range(n):
            p[i] = z[i] + beta * p[i]
        rz = rz_new
    return -1


@nb.njit(cache=True)
def cache_solve(h, state, fill_growth, pivot_floor, slot_keys, sorted_keys, sorted_slots,
                op, idx, loc, rhs, keys, rtol, atol, x0, out) -> int:
    """out (n,) = the CG solution of A x = rhs (A: N_SS on the contacts keys (n,), the
    subset idx, loc of the operator op) to relative residual rtol or absolute 2-norm residual atol (the larger),
    started from the multiple of x0 closest to it in the energy norm, after row
    changes to this set (follow). Returns SOLVED, or REFUSED (the caller factorises;
    out is then undefined). Counts CG solves and iterations in state; a solve of more
    than state[REFRESH_AFTER] iterations, or one that breaks down, marks the factor
    stale."""
    if state[STALE]:
        return REFUSED
    n = rhs.size
    if not np.any(rhs != 0.0):
        out[:] = 0.0
        return SOLVED
    slot = follow(h, state, fill_growth, pivot_floor, slot_keys, sorted_keys, sorted_slots, op, idx, loc, keys)
    if slot.size != n:
        return REFUSED
    target = max(rtol * np.sqrt(rhs @ rhs), atol)
    res = rhs.copy()
    out[:] = 0.0
    if np.any(x0 != 0.0):
        m0 = np.empty(n)
        subset_product(op, idx, loc, x0, m0)
        curvature = x0 @ m0
        scale = (x0 @ rhs) / curvature if curvature > 0 else 0.0
        for i in range(n):
            out[i] = scale * x0[i]
            res[i] = rhs[i] - scale * m0[i]
    if np.sqrt(res @ res) <= target:
        return SOLVED
    iterations = pcg(h, slot, op, idx, loc, out, res, target, 2 * state[REFRESH_AFTER] + 10)
    if iterations < 0:
        _go_stale(state, STALE_BREAKDOWN)
        return REFUSED
    state[N_PCG] += 1
    state[PCG_ITERATIONS] += iterations
    if iterations > state[REFRESH_AFTER]:
        _go_stale(state, STALE_ITERATIONS)
    return SOLVED


@nb.njit(cache=True)
def interleave(order, spare, starts):
    """factor.interleave_spares: the elimination order (n + spare,) of the n contacts
    ``order`` and ``spare`` identity slots (rows n..). With supernode ``starts`` (the first
    position of each supernode in order, and n) a spare goes at the first supernode boundary
    at least n // spare contacts after the last; with empty starts, after every n // spare
    contacts. Spares that do not fit go last."""
    n = order.size
    out = np.empty(n + spare, dtype=np.int64)
    if spare == 0:
        out[:] = order
        return out
    every = max(1, n // spare)
    cuts = np.empty(spare, dtype=np.int64)
    count = 0
    if starts.size == 0:
        count = min(spare, n // every)
        for s in range(count):
            cuts[s] = every * (s + 1)
    else:
        last = 0
        for q in range(1, starts.size):
            if starts[q] - last >= every and count < spare:
                cuts[count] = starts[q]
                last = starts[q]
                count += 1
    u = 0  # cuts at or before position i
    for i in range(n):
        while u < count and cuts[u] <= i:
            u += 1
        out[i + u] = order[i]
    for s in range(spare):
        out[n + s if s >= count else cuts[s] + s] = n + s
    return out


@nb.njit(cache=True)
def refactorise(h, state, op, idx, keys, spare, pivot_tol, supernodal, nd):
    """A fresh factor of N_SS (S: the contacts idx (m,) ascending of the operator op, keys
    (m,)) with ``spare`` identity slots, as SPDFactor makes it (``supernodal``: factorised in
    supernodes, the order postordered and the spares at supernode boundaries), made the
    cache's current one as FactorCache.store does (slot s < m holds contact idx[s]; the old
    factor h is freed). Ordered as FactorCache.factorise orders it: by the contact ordering
    nd (ContactOrdering.compiled, ordering.ranked_order) for sets of at least nd[0]
    contacts, else by AMD. (True, h, slot_keys, sorted_keys, sorted_slots, pivot_ratio, nd
    after the ordering). (False, h, ..., nd) with the old h and nd untouched when the set is
    not positive definite to a pivot ratio pivot_tol (the caller's exact singular analysis
    decides then) or a CHOLMOD or METIS call failed."""
    m = idx.size
    size = m + spare
    ptr, rows, vals = subset_lower(op, idx, spare)
    fns = h[0][2:ck.ALIVE].copy()
    slot_keys = np.full(size, -1, dtype=np.int64)
    sorted_keys = np.zeros(size, dtype=np.int64)
    sorted_slots = np.zeros(size, dtype=np.int64)
    ordered = nd
    if m >= nd[0]:
        _, order, ordered = ranked_order(nd, op, idx, keys, ptr[:m + 1], rows[:ptr[m]])  # empty order: METIS failed
    else:
        order = ck.amd(fns, h[10], m, ptr[:m + 1], rows[:ptr[m]])
    if order.size != m:
        return False, h, slot_keys, sorted_keys, sorted_slots, 0.0, nd
    starts = np.zeros(0, dtype=np.int64)
    if supernodal:
        ok, order, starts = ck.supernodes(fns, m, ptr[:m + 1], rows[:ptr[m]], order)
        if not ok:
            return False, h, slot_keys, sorted_keys, sorted_slots, 0.0, nd
    ok, new = ck.new_factor(fns, size, ptr, rows, vals, interleave(order, spare, starts).astype(np.int32), supernodal)
    if not ok:
        return False, h, slot_keys, sorted_keys, sorted_slots, 0.0, nd
    lo, hi = np.inf, 0.0
    if ck.factor_words(new)[1] < size:  # broke down: not positive definite
        lo = 0.0
    else:
        piv = ck.pivots(new)
        for s in range(m):
            lo = min(lo, piv[s])
            hi = max(hi, piv[s])
    ratio = lo / hi if m and hi > 0 else (1.0 if m == 0 else 0.0)
    if not ratio >= pivot_tol:
        ck.free(new)
        return False, h, slot_keys, sorted_keys, sorted_slots, ratio, nd
    ck.free(h)
    for s in range(m):
        slot_keys[s] = keys[s]
    index_slots(slot_keys, sorted_keys, sorted_slots, state)
    state[STALE] = 0
    state[FILL0] = ck.fill(new)
    state[N_FACTOR] += 1
    return True, new, slot_keys, sorted_keys, sorted_slots, ratio, ordered
