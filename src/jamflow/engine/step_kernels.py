"""One engine step in a single compiled call, for the common case: the contact-force solve,
the move to the next collision and the gap projection (the fast path of Simulation.advance).

``step`` does what Simulation.forces, Simulation._python_step and Simulation._project do, with the
same floating-point operations, as long as every solve is one that contact_forces.
solve_compiled finishes (the factor cache serves it, refactorising where the general path
would) on a sparse set (more than DENSE_LIMIT contacts), and nothing unusual happens (an
overlap beyond overlap_tol, a backward error beyond its tolerance, a projection that does
not settle in PROJECTION_PASSES passes). Otherwise it returns BAIL having changed nothing
but the factor cache (row changes and refactorisations, deterministic: a seed still gives
one trajectory), and the caller makes the step in Python from the same state. Units as in
jamflow.engine.simulation (d = xi0 = gammadot = 1).

``step`` and ``window`` take and return named records (NamedTuples, typed by numba from their
fields' values): StepSettings (the settings, made from an EngineConfig by
simulation.step_settings), ShearedBox, NeighbourList, FactorCacheArgs, StepState and
WindowLimits in; StepOutcome and StepSolve out.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numba as nb
import numpy as np

from jamflow.core.contact_operator import through_T_op
from jamflow.core.geometry import _pair_separations, _wrap_inplace
from jamflow.core.keys import insert_key, lookup, member
from jamflow.core.network import _apply_T
from jamflow.engine.contact_forces import SOLVED, solve_compiled
from jamflow.engine.pair_selection import _select, gap_extremes
from jamflow.linalg import cholmod_kernels as ck
from jamflow.linalg.factor import DENSE_LIMIT, supernodal_after

DONE, BAIL = 0, 1
"""Status of ``step``: the step is made, or the caller must make it in Python."""


class StepSettings(NamedTuple):
    """The engine settings the step kernels read, made from an EngineConfig by
    jamflow.engine.simulation.step_settings (the only place that makes them)."""

    gap_tol: float  # EngineConfig.gap_tol: pairs closer than this are closed
    hold_tol: float  # EngineConfig.hold_tol: held contacts stay closed up to this gap
    overlap_tol: float  # EngineConfig.overlap_tol: a larger overlap is made in Python
    max_strain_step: float  # EngineConfig.max_strain_step
    max_displacement: float  # EngineConfig.max_displacement
    skin: float  # EngineConfig.skin: the neighbour list's Verlet skin
    resync_steps: int  # EngineConfig.resync_steps
    max_iter: int  # LCPTolerances.max_iter: active-set changes beyond 2 Nc
    force_tol: float  # LCPTolerances.force
    rate_tol: float  # LCPTolerances.rate
    cg_rtol: float  # LCPTolerances.cg_rtol of a force solve
    cg_atol: float  # LCPTolerances.cg_atol of a force solve
    backward_tol: float  # LCPTolerances.backward (inf: unchecked)
    pivot: float  # LCPTolerances.pivot
    projection_passes: int  # simulation.PROJECTION_PASSES
    projection_cg_rtol: float  # the gap projection's cg_rtol (simulation.projection_tolerances)
    projection_cg_atol: float  # the gap projection's cg_atol (simulation.projection_tolerances)
    projection_settled: float  # simulation.PROJECTION_SETTLED, a fraction of gap_tol
    projection_amplification: float  # simulation.PROJECTION_AMPLIFICATION
    kkt_floor_check: float  # simulation.KKT_FLOOR_CHECK


class ShearedBox(NamedTuple):
    """The Lees-Edwards box of a run (box_offset): its side lengths, the box strain it started
    at (Simulation._strain0) and the shear rate (+1 or -1)."""

    lengths: np.ndarray  # (D,) [d]
    strain0: float
    rate: float


class NeighbourList(NamedTuple):
    """The neighbour list the steps select contacts from, and when it is due for a rebuild."""

    pairs: np.ndarray  # (P, 2) neighbour pairs i < j
    sigma: np.ndarray  # (P,) their contact distances r_i + r_j [d]
    keys: np.ndarray  # (P,) their keys i N + j, ascending
    strain_at_build: float  # the elapsed strain it was built at
    reach: float  # 2 max radius + skin (rebuild_due)


class FactorCacheArgs(NamedTuple):
    """The factor cache as the kernels take it: FactorCache.kernel_args, then compiled_sets."""

    h: tuple  # the factor's handle
    state: np.ndarray
    fill_growth: float
    pivot_floor: float
    slot_keys: np.ndarray
    sorted_keys: np.ndarray
    sorted_slots: np.ndarray
    refactor_below: int
    supernodal: bool
    nd: tuple  # the contact ordering's state


class StepState(NamedTuple):
    """The state a step starts from (what Simulation._python_step reads)."""

    x: np.ndarray  # (N, D) positions [d]
    strain: float  # elapsed strain
    active_keys: np.ndarray  # keys of the contacts held from the last step
    pending_key: int  # the pair that collided at the end of the last step (-1: none)
    guess_keys: np.ndarray  # the last force solve's keys (empty: no warm start)
    guess_forces: np.ndarray  # and its forces
    proj_keys: np.ndarray  # the last gap projection's keys
    proj_forces: np.ndarray  # and its multipliers
    disp: float  # largest non-affine displacement since the neighbour list was built [d]


class WindowLimits(NamedTuple):
    """Where a window of steps ends (window)."""

    strain_limit: float  # no step goes beyond this strain
    until: float  # the window ends once the strain is at or above this
    every: int  # or the count of steps a multiple of this
    steps: int  # the count of steps before the window


class StepOutcome(NamedTuple):
    """What a DONE step made."""

    x: np.ndarray  # the new positions
    strain: float  # the new elapsed strain
    dt: float  # the strain increment
    which: int  # the neighbour pair that collided (-1: none, a cap ended the step)
    pending_key: int  # its key (-1: none)
    disp: float  # StepState.disp after the step
    passes: int  # gap projection passes
    fallbacks: int  # gap projections that released the held contacts
    proj_keys: np.ndarray  # the first projection solve's keys
    proj_forces: np.ndarray  # and its multipliers


class StepSolve(NamedTuple):
    """A step's force solve (Simulation.ForceSolve and its LCPResult)."""

    closed: np.ndarray  # (P,) which neighbour pairs are closed
    idx: np.ndarray  # (Nc,) their indices in the neighbour list
    pairs: np.ndarray  # (Nc, 2)
    r: np.ndarray  # (Nc, D) separations
    dist: np.ndarray  # (Nc,) their norms
    forces: np.ndarray  # (Nc,)
    active: np.ndarray  # (Nc,) the contacts that carry force
    rates: np.ndarray  # (Nc,) gap rates
    velocities: np.ndarray  # (N, D) non-affine velocities
    keys: np.ndarray  # (Nc,)
    kkt: np.ndarray  # (4,) min_f, min_w, max_fw, backward
    iterations: int
    h_min: float  # smallest gap (-: the largest overlap)
    max_gap: float  # largest |gap| closed
    r_all: np.ndarray  # (P, D) separations of every neighbour pair


@nb.njit(cache=True)
def le_offset(box_strain, lengths):
    """Box.le_offset of the box at ``box_strain``: np.mod(box_strain L_y, L_x) with NumPy's
    floating-point remainder (fmod, then the sign of the divisor)."""
    a = box_strain * lengths[1]
    b = lengths[0]
    mod = np.fmod(a, b)
    if mod != 0.0:
        if (b < 0) != (mod < 0):
            mod += b
    else:
        mod = math.copysign(0.0, b)
    return mod


@nb.njit(cache=True)
def row_norms(a):
    """|a_i| (M,) of a (M, D), D = 2 or 3, summed as numpy.einsum('ij,ij->i') sums them
    (x^2 + z^2, then + y^2, in 3D), so that compiled and NumPy norms agree bit for bit."""
    out = np.empty(a.shape[0])
    for i in range(a.shape[0]):
        if a.shape[1] == 3:
            out[i] = np.sqrt((a[i, 0] * a[i, 0] + a[i, 2] * a[i, 2]) + a[i, 1] * a[i, 1])
        else:
            out[i] = np.sqrt(a[i, 0] * a[i, 0] + a[i, 1] * a[i, 1])
    return out


@nb.njit(cache=True)
def box_offset(strain, box):
    """The Lees-Edwards offset of ``box`` (ShearedBox) at elapsed strain ``strain`` (Simulation.box_at)."""
    return le_offset(strain if box.rate > 0 else 2.0 * box.strain0 - strain, box.lengths)


@nb.njit(cache=True)
def max_speeds(vel, r, pairs, rate):
    """(largest |V_i| over particles, largest relative speed |rate r_y e_x + V_j - V_i|
    over contacts): vel (N, D) velocities, r (Nc, D) and pairs (Nc, 2) the contacts."""
    vmax2 = 0.0
    for i in range(vel.shape[0]):
        v2 = 0.0
        for k in range(vel.shape[1]):
            v2 += vel[i, k] * vel[i, k]
        vmax2 = max(vmax2, v2)
    umax2 = 0.0
    for a in range(pairs.shape[0]):
        i, j = pairs[a, 0], pairs[a, 1]
        u2 = 0.0
        for k in range(vel.shape[1]):
            u = vel[j, k] - vel[i, k]
            if k == 0:
                u += rate * r[a, 1]
            u2 += u * u
        umax2 = max(umax2, u2)
    return np.sqrt(vmax2), np.sqrt(umax2)


@nb.njit(cache=True)
def collision_time(r, vel, pairs, sigma, skip, t_max, rate):
    """Smallest t in (0, t_max] with |r_a + u_a t| = sigma_a over pairs not skipped.

    r: (P, D) separations, vel: (N, D) non-affine velocities, rate: the shear
    rate (+1 or -1), u_a = rate r_a,y e_x + V_j - V_i.
    Returns (t, index) with index -1 when no collision happens before t_max.
    """
    best = t_max
    which = -1
    dim = r.shape[1]
    for a in range(r.shape[0]):
        if skip[a]:
            continue
        i, j = pairs[a, 0], pairs[a, 1]
        aa = 0.0
        bb = 0.0
        cc = -sigma[a] * sigma[a]
        for k in range(dim):
            u = vel[j, k] - vel[i, k]
            if k == 0:
                u += rate * r[a, 1]
            aa += u * u
            bb += r[a, k] * u
            cc += r[a, k] * r[a, k]
        if bb >= 0.0 or aa == 0.0:
            continue
        disc = bb * bb - aa * cc
        if disc <= 0.0:
            continue
        t = cc / (-bb + np.sqrt(disc))  # smaller root, cancellation-free
        if t < 0.0:
            t = 0.0
        if t <= best:  # a collision exactly at the cap still counts as an event
            best = t
            which = a
    return best, which


@nb.njit(cache=True)
def rebuild_due(reach, strain, strain_at_build, disp, skin):
    """Whether the neighbour list built at strain_at_build must be rebuilt: its pairs can have
    moved together by reach |strain - strain_at_build| (affine) + 2 disp (the largest
    non-affine displacement since, twice) beyond 0.9 of the skin. reach: 2 max radius + skin."""
    return reach * abs(strain - strain_at_build) + 2.0 * disp > 0.9 * skin


@nb.njit(cache=True)
def _max_abs(a):
    out = 0.0
    for v in a.ravel():
        out = max(out, abs(v))
    return out


@nb.njit(cache=True)
def step(state, settings, box, neighbours, factor, strain_limit, carried):
    """One step from ``state`` (StepState: the state Simulation._python_step reads) with the
    engine's ``settings`` (StepSettings), in ``box`` (ShearedBox) with ``neighbours``
    (NeighbourList) and the factor cache ``factor`` (FactorCacheArgs), no further than
    ``strain_limit``. ``carried``: the last DONE step's (r_all, dist_all, was_active) of this state
    and neighbour list, to start from (empty arrays: computed here).
    Returns (status, made, refactorised, out, solve, carried): made / refactorised as
    solve_compiled's (for FactorCache.adopt), and when DONE out the StepOutcome, solve the
    StepSolve (the force solve), and carried the next step's: the separations and norms of the
    last projection check (the new positions' own) and the pairs of the new active keys."""
    x, strain, disp = state.x, state.strain, state.disp
    proj_keys, proj_forces = state.proj_keys, state.proj_forces
    lengths, rate = box.lengths, box.rate
    nbr, sigma, nbr_keys = neighbours.pairs, neighbours.sigma, neighbours.keys
    h, cache_state, fill_growth, pivot_floor = factor.h, factor.state, factor.fill_growth, factor.pivot_floor
    slot_keys, sorted_keys, sorted_slots = factor.slot_keys, factor.sorted_keys, factor.sorted_slots
    refactor_below, supernodal, nd = factor.refactor_below, factor.supernodal, factor.nd
    gap_tol, max_iter = settings.gap_tol, settings.max_iter
    force_tol, rate_tol = settings.force_tol, settings.rate_tol
    n, dim = x.shape
    if carried[2].size:
        r_all, dist_all, was_active = carried
    else:
        r_all = _pair_separations(x, nbr, lengths, box_offset(strain, box))
        dist_all = row_norms(r_all)
        was_active = member(nbr_keys, state.active_keys)
    held = was_active.copy()
    for a in range(nbr_keys.size):
        held[a] |= nbr_keys[a] == state.pending_key
    mask, idx, pairs, r, dist, normals, gamma, keys, gaps, _, h_min, _ = _select(
        r_all, dist_all, sigma, nbr, nbr_keys, held, settings.hold_tol, -1, gap_tol, rate)
    nc = idx.size
    warm = np.empty(nc, dtype=np.bool_)
    for t in range(nc):
        warm[t] = was_active[idx[t]]
    guess = lookup(keys, state.guess_keys, state.guess_forces) if state.guess_forces.size else np.zeros(0)
    made = (h, slot_keys, sorted_keys, sorted_slots, 0, 0.0, nd)
    refactorised = False
    vel = np.zeros((n, dim))
    out = StepOutcome(x=x, strain=strain, dt=0.0, which=-1, pending_key=state.pending_key, disp=disp, passes=0,
                      fallbacks=0, proj_keys=proj_keys, proj_forces=proj_forces)
    solve = StepSolve(closed=mask, idx=idx, pairs=pairs, r=r, dist=dist, forces=np.zeros(nc), active=warm,
                      rates=np.zeros(nc), velocities=vel, keys=keys, kkt=np.zeros(4), iterations=0, h_min=h_min,
                      max_gap=0.0, r_all=r_all)
    if nbr_keys.size == 0 or -h_min > settings.overlap_tol or nc <= DENSE_LIMIT:
        return BAIL, made, refactorised, out, solve, carried
    status, iterations, forces, _, _, _, rates, active, kkt, made, refactorised = solve_compiled(
        max_iter + 2 * nc, through_T_op(pairs, normals, n), gamma, keys, np.zeros(nc, dtype=np.bool_), warm, guess,
        force_tol, rate_tol, settings.cg_rtol, settings.cg_atol, settings.pivot, True, refactor_below, supernodal, nd,
        h, cache_state, fill_growth, pivot_floor, slot_keys, sorted_keys, sorted_slots)
    if status != SOLVED or not kkt[3] <= settings.backward_tol:
        return BAIL, made, refactorised, out, solve, carried
    h, slot_keys, sorted_keys, sorted_slots, nd = made[0], made[1], made[2], made[3], made[6]
    vel = _apply_T(pairs, normals, forces, n).reshape(n, dim)
    solve = StepSolve(closed=mask, idx=idx, pairs=pairs, r=r, dist=dist, forces=forces, active=active, rates=rates,
                      velocities=vel, keys=keys, kkt=kkt, iterations=iterations, h_min=h_min,
                      max_gap=_max_abs(gaps), r_all=r_all)
    # the move: to the next collision, or a cap
    vmax, urel = max_speeds(vel, r, pairs, rate)
    t_cap = min(settings.max_strain_step, strain_limit - strain)
    umax = max(vmax, urel)
    if umax > 0:
        t_cap = min(t_cap, settings.max_displacement / umax)
    dt, which = collision_time(r_all, vel, nbr, sigma, mask, t_cap, rate)
    moved = np.empty_like(x)
    for i in range(n):
        for k in range(dim):
            d = vel[i, k] * dt
            if k == 0:
                d += rate * x[i, 1] * dt
            moved[i, k] = x[i, k] + d
    new_strain = strain + dt
    offset = box_offset(new_strain, box)
    _wrap_inplace(moved, lengths, offset)
    disp += vmax * dt
    new_pending = nbr_keys[which] if which >= 0 else -1
    # the gap projection (Simulation._project): the contacts active in the force solve are held
    proj = np.zeros(nbr_keys.size, dtype=np.bool_)
    for t in range(nc):
        if active[t]:
            proj[idx[t]] = True
    for a in range(nbr_keys.size):
        proj[a] |= nbr_keys[a] == new_pending
    next_active = proj.copy()  # the window's next active keys: the held ones and the pair that collided
    settled = settings.projection_settled * gap_tol
    new_proj_keys, new_proj_forces = proj_keys, proj_forces
    passes = 0
    fallbacks = 0
    passes_max = settings.projection_passes
    for attempt in range(passes_max + 1):
        p_r = _pair_separations(moved, nbr, lengths, offset)
        p_dist = row_norms(p_r)
        p_min, p_held_max = gap_extremes(p_dist, sigma, proj)
        if p_held_max < settled and p_min > -settled:
            out = StepOutcome(x=moved, strain=new_strain, dt=dt, which=which, pending_key=new_pending, disp=disp,
                              passes=passes, fallbacks=fallbacks, proj_keys=new_proj_keys,
                              proj_forces=new_proj_forces)
            return DONE, made, refactorised, out, solve, (p_r, p_dist, next_active)
        if attempt == passes_max:
            break
        sel = _select(p_r, p_dist, sigma, nbr, nbr_keys, proj, np.inf, new_pending, gap_tol, rate)
        if attempt >= 2 and proj.any():
            proj[:] = False
            sel = _select(p_r, p_dist, sigma, nbr, nbr_keys, proj, np.inf, new_pending, gap_tol, rate)
        p_pairs, p_normals, p_keys, p_h, fixed = sel[2], sel[5], sel[7], sel[8], sel[9]
        m = p_keys.size
        if m <= DENSE_LIMIT:
            break
        p_warm = np.empty(m, dtype=np.bool_)
        for t in range(m):
            p_warm[t] = fixed[t] or p_h[t] < 0
        p_guess = lookup(p_keys, proj_keys, proj_forces) if attempt == 0 else np.zeros(0)
        status, _, lam, _, _, _, _, _, _, latest, again = solve_compiled(
            max_iter + 2 * m, through_T_op(p_pairs, p_normals, n), p_h, p_keys, fixed, p_warm, p_guess, force_tol,
            rate_tol, settings.projection_cg_rtol, settings.projection_cg_atol, settings.pivot, False,
            refactor_below, supernodal, nd, h, cache_state, fill_growth, pivot_floor, slot_keys, sorted_keys,
            sorted_slots)  # the gaps' solve: no certificate
        if again:
            made, refactorised = latest, True
        h, slot_keys, sorted_keys, sorted_slots, nd = latest[0], latest[1], latest[2], latest[3], latest[6]
        if status != SOLVED:
            break
        if attempt == 0:
            new_proj_keys, new_proj_forces = p_keys, lam
        dx = _apply_T(p_pairs, p_normals, lam, n).reshape(n, dim)
        if fixed.any() and _max_abs(dx) > settings.projection_amplification * _max_abs(p_h):
            proj[:] = False  # nearly redundant held contacts: release them, only remove overlaps
            fallbacks += 1
            continue
        for i in range(n):
            for k in range(dim):
                moved[i, k] += dx[i, k]
        _wrap_inplace(moved, lengths, offset)
        disp += row_norms(dx).max()
        passes += 1
    return BAIL, made, refactorised, out, solve, carried


@nb.njit(cache=True)
def window(state, settings, box, neighbours, factor, limits, extremes):
    """Steps of ``step`` (arguments as there) from one state, each continuing from the last as
    step-by-step calls would, until one of them is not DONE (it changed nothing but the factor
    cache), or (``limits``: WindowLimits) leaves the count of steps (``limits.steps`` before the
    first) a multiple of ``limits.every`` or of ``settings.resync_steps``, the strain at or above
    ``limits.until``, or the neighbour list due for a rebuild (rebuild_due). A step that
    refactorises hands its factor and the contact ordering after it (nd) to the next, which
    factorises in supernodes or not as FactorCache would after adopting it.

    ``extremes`` float64 (6,): the run's min_f, min_w, max_fw (folded only up to
    ``settings.kkt_floor_check``: a step whose max_fw exceeds it ends the window, for Simulation
    to classify its solve), backward (folded only when ``settings.backward_tol`` is finite),
    largest overlap and largest closed gap, folded in place over the steps made as Simulation
    folds them. Returns (status of the last attempt, steps made, events among them, projection
    passes, projection fallbacks, active keys after them, and made, refactorised: the last
    factor made in the window and whether there was one, for FactorCache.adopt; and out, solve
    (StepOutcome, StepSolve), the positions and the strain it started from of the last step
    made; those four are undefined when no step was made)."""
    x, strain, active_keys, pending_key = state.x, state.strain, state.active_keys, state.pending_key
    guess_keys, guess_forces, proj_keys, proj_forces = (state.guess_keys, state.guess_forces, state.proj_keys,
                                                        state.proj_forces)
    disp = state.disp
    h, slot_keys, sorted_keys, sorted_slots = factor.h, factor.slot_keys, factor.sorted_keys, factor.sorted_slots
    supernodal, nd = factor.supernodal, factor.nd
    check_backward = np.isfinite(settings.backward_tol)
    made_steps = 0
    events = 0
    passes = 0
    fallbacks = 0
    carried = (np.zeros((0, x.shape[1])), np.zeros(0), np.zeros(0, dtype=np.bool_))
    first = True
    while True:
        status, made, refactorised, out, solve, carried = step(
            StepState(x=x, strain=strain, active_keys=active_keys, pending_key=pending_key, guess_keys=guess_keys,
                      guess_forces=guess_forces, proj_keys=proj_keys, proj_forces=proj_forces, disp=disp),
            settings, box, neighbours,
            FactorCacheArgs(h=h, state=factor.state, fill_growth=factor.fill_growth, pivot_floor=factor.pivot_floor,
                            slot_keys=slot_keys, sorted_keys=sorted_keys, sorted_slots=sorted_slots,
                            refactor_below=factor.refactor_below, supernodal=supernodal, nd=nd),
            limits.strain_limit, carried)
        if first:  # the window's first attempt: what it returns if it is not made
            last_made, any_refactorised = made, refactorised
            last_out, last_solve, x_before, strain_before = out, solve, x, strain
            first = False
        elif refactorised:
            last_made, any_refactorised = made, True
        if status != DONE:
            break
        last_out, last_solve, x_before, strain_before = out, solve, x, strain
        x, strain, which, pending_key, disp = out.x, out.strain, out.which, out.pending_key, out.disp
        proj_keys, proj_forces = out.proj_keys, out.proj_forces
        keys, forces, active, kkt = solve.keys, solve.forces, solve.active, solve.kkt
        floor_check = not kkt[2] <= settings.kkt_floor_check
        for k in range(2 if floor_check else 3):  # min_f, min_w: the smaller; max_fw: the larger (as Simulation)
            if (kkt[k] < extremes[k]) if k < 2 else (kkt[k] > extremes[k]):
                extremes[k] = kkt[k]
        if check_backward and np.isfinite(kkt[3]) and kkt[3] > extremes[3]:
            extremes[3] = kkt[3]
        if -solve.h_min > extremes[4]:
            extremes[4] = -solve.h_min
        if solve.max_gap > extremes[5]:
            extremes[5] = solve.max_gap
        passes += out.passes
        fallbacks += out.fallbacks
        held = keys[active]
        if which >= 0:
            events += 1
            active_keys = insert_key(held, pending_key)
        else:
            active_keys = held
        made_steps += 1
        if refactorised:  # the next step uses this factor, as the cache would after adopting it
            h, slot_keys, sorted_keys, sorted_slots, nd = made[0], made[1], made[2], made[3], made[6]
            supernodal = adopted_supernodal(h, made[4])
        count = limits.steps + made_steps
        if (floor_check or count % limits.every == 0 or count % settings.resync_steps == 0
                or not strain < limits.until
                or rebuild_due(neighbours.reach, strain, neighbours.strain_at_build, disp, settings.skin)):
            break
        guess_keys, guess_forces = keys, forces
    return (status, made_steps, events, passes, fallbacks, active_keys, last_made, any_refactorised, last_out,
            last_solve, x_before, strain_before)


@nb.njit(cache=True)
def adopted_supernodal(h, n):
    """Whether the factor after h (of n contacts, its other slots spare) is made in supernodes,
    as FactorCache decides once it adopted h (its fill per contact, supernodal_after)."""
    fill = ck.fill(h) - (h[4].size - n)
    return supernodal_after(fill / max(n, 1))
