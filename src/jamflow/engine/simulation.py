"""Event-driven overdamped dynamics of hard frictionless particles in the Affine
Solvent Model under Lees–Edwards simple shear (units xi0 = gammadot = d = 1, so
time = strain).

One step (docs/physics.md §8):
1. closed set C = neighbour pairs with gap below ``gap_tol``;
2. contact forces f on C from the LCP (``jamflow.engine.contact_forces``), warm-started from the
   previous active set; V = T f;
3. dt = min(next collision among open pairs, ``max_strain_step``,
   ``max_displacement`` / max|V|); every particle moves by
   (shear_rate y_i e_x + V_i) dt and the strain (elapsed time) grows by dt;
4. gap projection on the active contacts plus the colliding pair:
   dX = -T N^-1 h (minimum-norm displacement zeroing the gaps to first order).
Shear jamming is detected by the LCP: a non-negative self-stress resisting the
shear (``LCPResult.jammed``).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from jamflow.core.contact_operator import ContactOperator
from jamflow.core.errors import EngineError
from jamflow.core.geometry import Box, neighbour_pairs, separations, wrap
from jamflow.core.keys import insert_key, lookup, member, positions_in
from jamflow.core.network import apply_T, contact_operator
from jamflow.core.state_file import check_configuration
from jamflow.engine import step_kernels
from jamflow.engine.contact_forces import LCPResult, kkt_dict, solve_contact_forces
from jamflow.engine.pair_selection import select_pairs
from jamflow.engine.settings import EngineConfig, LCPTolerances
from jamflow.engine.step_kernels import (
    DONE,
    FactorCacheArgs,
    NeighbourList,
    ShearedBox,
    StepSettings,
    StepState,
    WindowLimits,
    collision_time,
    max_speeds,
    rebuild_due,
    row_norms,
)
from jamflow.linalg.cholmod import library
from jamflow.linalg.factor import DENSE_LIMIT, FactorCache, SPDFactor

PROJECTION_PASSES = 5
STEP_RETRIES = 12
"""A step whose gap projection does not converge is redone with a quarter of its
strain increment, at most this many times before the run fails."""
PROJECTION_SETTLED = 0.1
"""The projection stops once every held gap and every overlap is below this
fraction of gap_tol. With an exact solve one pass reaches it (the nonlinear
residual of a drift of <~5e-6 d is ~1e-10 d, measured at 2D N = 32); a CG
solve leaves its residual on top, so sparse sets often take a second pass."""
PROJECTION_CG_RTOL = 1e-4
"""Relative 2-norm CG residual of a projection solve: the gaps it zeroes are
<~5e-6 d each, so the gaps it leaves are ~1e-10-1e-9 d, removed by the next
pass (measured: fewer solves per event than 1e-5 or 1e-6, 3D N = 1000)."""
PROJECTION_CG_ATOL = 0.5
"""A projection solve also stops once its 2-norm residual is below this
fraction of the settled threshold (PROJECTION_SETTLED gap_tol): to first order
the residual is the gap it leaves, so no pass is spent on drifts smaller than that."""
KKT_KEYS = ("min_f", "min_w", "max_fw", "backward")
KKT_FLOOR_CHECK = 1e-6
"""A force solve whose complementarity residual max_fw exceeds this is checked against the
double-precision floor of its active set: it is at the floor when N_AA is numerically singular
(cond(N_AA) >= 1/eps) or max_fw <= eps cond(N_AA); measured, max_fw ~ 0.1 eps cond(N_AA)
on every solve of 3D N = 64 runs, 1e-9 at cond 1e8 up to 0.66 at cond 3e16 (docs/numerics.md).
Solves at the floor are kept apart from the regular ones (Simulation.kkt_floor); a compiled
window ends after such a solve, whose cond(N_AA) is then computed here."""
FLOOR_KEYS = ("max_fw", "cond", "strain")
"""Simulation.kkt_floor: the worst solve at the precision floor, its cond(N_AA), its strain."""
COND_DENSE_LIMIT = 3000
"""cond(N_AA) of active sets up to this many contacts by a dense eigvalsh (3 s at 3000), of
larger ones by Lanczos (lambda_max) and inverse iteration with a factor (lambda_min)."""
STATE_SCALARS = ("strain", "_strain0", "pending_key", "events", "steps", "max_gap_closed", "max_overlap",
                 "projection_fallbacks", "step_rejections", "projection_passes", "time_solve", "time_search")
"""The scalars of Simulation.engine_state besides its arrays."""
SCALAR_TYPES = {name: int for name in ("pending_key", "events", "steps", "projection_fallbacks", "step_rejections",
                                       "projection_passes")}
"""The integer ones among STATE_SCALARS (the others are floats)."""
JAM_CLOSE_PASSES = 4
"""Newton passes of Simulation.close_jam (each squares the gaps' residual)."""
PROJECTION_AMPLIFICATION = 1e3
"""A projection moving particles by more than this many times the largest gap it
corrects is ill-conditioned (nearly redundant held contacts) and is not applied."""
JAM_DENSE_LIMIT = 100
"""close_jam closes and analyses supports of up to this many contacts densely (LAPACK solve and
eigh, whatever DENSE_LIMIT the step uses): once per jammed state, where exactness matters more
than speed."""


@dataclass
class StepInfo:
    """What one step did: strain increment, whether it ended in a collision,
    the LCP result, the pressure p and the KKT residuals."""

    dt: float
    collision: bool
    jammed: bool
    p: float
    n_closed: int
    n_active: int
    kkt: dict


@dataclass
class ForceSolve:
    """The contact-force solve at the current positions.

    pairs (Nc, 2), r (Nc, D), dist (Nc,): the closed contacts; result: the LCP
    solution on them; closed (P,) bool: which neighbour pairs are closed;
    r_all (P, D): separations of all neighbour pairs; velocities (N, D) = T f;
    keys (Nc,): the contacts' keys; idx (Nc,): their neighbour-pair indices;
    at: (positions, strain, neighbour list) it was solved for (identities).
    """

    pairs: np.ndarray
    r: np.ndarray
    dist: np.ndarray
    result: LCPResult
    closed: np.ndarray
    r_all: np.ndarray
    velocities: np.ndarray
    keys: np.ndarray
    idx: np.ndarray
    at: tuple


def _bordered_solve(N, gamma: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """lambda with (N + gamma gamma^t) lambda = rhs, through the sparse bordered system
    [[N, gamma], [gamma^t, -1]] [lambda; mu] = [rhs; 0] (no dense rank-one term);
    N (S, S) dense or sparse, positive semi-definite with a null vector s, gamma.s != 0."""
    n = gamma.size
    if isinstance(N, np.ndarray):
        return np.linalg.solve(N + np.outer(gamma, gamma), rhs)
    border = sp.bmat([[sp.csc_matrix(N), sp.csc_matrix(gamma[:, None])],
                      [sp.csc_matrix(gamma[None, :]), sp.csc_matrix(np.array([[-1.0]]))]], format="csc")
    return spla.spsolve(border, np.append(rhs, 0.0))[:n]


def _keys(pairs: np.ndarray, n: int) -> np.ndarray:
    return pairs[:, 0] * n + pairs[:, 1]


def projection_tolerances(config: EngineConfig) -> LCPTolerances:
    """The tolerances of the gap projection's solves: the force solve's, with PROJECTION_CG_RTOL,
    an absolute residual of PROJECTION_CG_ATOL of the settled threshold, and no certificate."""
    return replace(config.lcp, cg_rtol=PROJECTION_CG_RTOL, backward=np.inf,
                   cg_atol=PROJECTION_CG_ATOL * PROJECTION_SETTLED * config.gap_tol)


def step_settings(config: EngineConfig) -> StepSettings:
    """The settings of ``config`` that the step kernels read (the only place a StepSettings is made)."""
    tol, proj = config.lcp, projection_tolerances(config)
    return StepSettings(
        gap_tol=float(config.gap_tol), hold_tol=float(config.hold_tol), overlap_tol=float(config.overlap_tol),
        max_strain_step=float(config.max_strain_step), max_displacement=float(config.max_displacement),
        skin=float(config.skin), resync_steps=int(config.resync_steps), max_iter=int(tol.max_iter),
        force_tol=float(tol.force), rate_tol=float(tol.rate), cg_rtol=float(tol.cg_rtol),
        cg_atol=float(tol.cg_atol), backward_tol=float(tol.backward), pivot=float(tol.pivot),
        projection_passes=PROJECTION_PASSES, projection_cg_rtol=float(proj.cg_rtol),
        projection_cg_atol=float(proj.cg_atol), projection_settled=PROJECTION_SETTLED,
        projection_amplification=PROJECTION_AMPLIFICATION, kkt_floor_check=KKT_FLOOR_CHECK)


class Simulation:
    """Hard-sphere ASM shear flow from a given overlap-free configuration.

    positions (N, D) [d], radii (N,) [d], box (with its initial strain). Raises
    jamflow.linalg.cholmod.CholmodUnavailable before any work when the sparse factor's
    library cannot be loaded.
    """

    def __init__(self, positions: np.ndarray, radii: np.ndarray, box: Box, config: EngineConfig = EngineConfig()):
        library()  # fail now, not at the first sparse contact set
        self.config = config
        self.radii = np.ascontiguousarray(radii, dtype=np.float64)
        self._reach = 2.0 * self.radii.max() + config.skin  # of step_kernels.rebuild_due
        self.lengths = box.lengths.copy()
        self.strain = box.strain
        self._strain0 = box.strain  # box strain = _strain0 + shear_rate * (strain - _strain0)
        self._box = box
        self.x = wrap(positions, box)
        self.n, self.dim = self.x.shape
        self.active_keys = np.zeros(0, dtype=np.int64)
        self.pending_key = -1  # the pair that collided at the end of the last step
        self.events = 0
        self.steps = 0
        self.max_kkt = dict.fromkeys(KKT_KEYS, 0.0)  # max_fw of the regular solves (not at the floor)
        self.kkt_floor = dict.fromkeys(FLOOR_KEYS, 0.0)  # the worst solve at the precision floor (none: 0)
        self.max_gap_closed = 0.0
        self.max_overlap = 0.0
        self.projection_fallbacks = 0
        self.step_rejections = 0
        self._projection_tol = projection_tolerances(config)
        self.projection_passes = 0
        self._step_settings = step_settings(config)
        self.compiled = True  # steps by the step kernels where it can (False: every step here, for tests)
        self.compiled_steps = 0  # of self.steps, those made by the step kernels
        self.jam_close: dict = {}  # what close_jam did (after a shear jam)
        self.time_solve = 0.0
        self.time_search = 0.0
        self.resync()  # the factor cache, warm starts and neighbour list: none yet

    # -- geometry -------------------------------------------------------------------------
    @property
    def box(self) -> Box:
        """The box now (see box_at)."""
        return self.box_at(self.strain)

    def box_at(self, strain: float) -> Box:
        """The box at elapsed strain ``strain``: its own strain (the Lees-Edwards
        offset) is the same for shear_rate = +1 and mirrored about the start for
        -1 (rebuilt only when it changed)."""
        box_strain = _box_strain(strain, self._strain0, self.config.shear_rate)
        if self._box.strain != box_strain:
            self._box = Box(self.lengths, box_strain)
        return self._box

    def _rebuild_neighbours(self):
        t0 = time.perf_counter()
        self.nbr = neighbour_pairs(self.x, self.radii, self.box, self.config.skin)
        self.nbr_sigma = self.radii[self.nbr[:, 0]] + self.radii[self.nbr[:, 1]]
        self.nbr_keys = _keys(self.nbr, self.n)
        self._strain_at_build = self.strain
        self._disp_since_build = 0.0
        self.time_search += time.perf_counter() - t0

    def _maybe_rebuild(self):
        if rebuild_due(self._reach, self.strain, self._strain_at_build, self._disp_since_build, self.config.skin):
            self._rebuild_neighbours()

    def _neighbour_separations(self):
        """(r (P, D), |r| (P,)) of the neighbour pairs at the current positions,
        computed once per (positions, strain, neighbour list): positions are
        never modified in place, so the identity of self.x tells them apart."""
        memo = self._separation_memo
        if memo is None or memo[0] is not self.x or memo[1] != self.strain or memo[2] is not self.nbr:
            r = separations(self.x, self.nbr, self.box)
            memo = self._separation_memo = (self.x, self.strain, self.nbr, r, row_norms(r))
        return memo[3], memo[4]

    def _operator(self, pairs: np.ndarray, normals: np.ndarray):
        """N of a closed set for the force solve or a projection: dense up to DENSE_LIMIT
        contacts, else through T (ContactOperator: never assembled unless a factorisation
        needs it) when the factor cache is used, else sparse."""
        if pairs.shape[0] <= DENSE_LIMIT:
            return contact_operator(pairs, normals, self.n, dense=True)
        if self.cache is not None:
            return ContactOperator.through_T(pairs, normals, self.n)
        return contact_operator(pairs, normals, self.n)

    # -- one step --------------------------------------------------------------------------
    def forces(self):
        """Solve the LCP on the closed set at the current positions.

        Returns (closed pairs (Nc, 2), r (Nc, D), LCPResult). A second call at the
        same state returns the first solve, so that sampling a run (which asks for
        the forces) does not change its trajectory through the factor cache."""
        last = self.last
        if last is not None and last.at[0] is self.x and last.at[1] == self.strain and last.at[2] is self.nbr:
            return last.pairs, last.r, last.result
        r_all, dist_all = self._neighbour_separations()
        # contacts that carried force in the last step, and the pair that just collided, stay
        # closed while their gap is below hold_tol (hysteresis: a projection that could not
        # zero their drift does not open them)
        active = member(self.nbr_keys, self.active_keys)
        sel = select_pairs(r_all, dist_all, self.nbr_sigma, self.nbr, self.nbr_keys,
                           active | (self.nbr_keys == self.pending_key), self.config.hold_tol, self.config.gap_tol,
                           self.config.shear_rate)
        hmin = sel.h_min if self.nbr.size else 0.0
        self.max_overlap = max(self.max_overlap, -hmin)
        if -hmin > self.config.overlap_tol:
            raise EngineError(f"overlap {-hmin:.3e} d exceeds overlap_tol at strain {self.strain:.6f}")
        pairs, r, n_vec, gamma, keys = sel.pairs, sel.r, sel.normals, sel.gamma, sel.keys  # gamma: affine gap rate
        self.max_gap_closed = max(self.max_gap_closed, float(np.abs(sel.h).max()) if sel.h.size else 0.0)
        warm = active[sel.idx]
        guess = None
        if self.last is not None and not self.last.result.jammed:
            guess = lookup(keys, self.last.keys, self.last.result.forces)
        t0 = time.perf_counter()
        N = self._operator(pairs, n_vec)
        res = solve_contact_forces(N, gamma, warm, self.config.lcp,
                                   apply_T=lambda f: apply_T(pairs, n_vec, f, self.n),
                                   keys=keys, cache=self.cache, guess=guess)
        vel = apply_T(pairs, n_vec, res.forces, self.n).reshape(self.n, self.dim)
        self.time_solve += time.perf_counter() - t0
        self.last = ForceSolve(pairs, r, sel.dist, res, sel.mask, r_all, vel, keys, sel.idx,
                               (self.x, self.strain, self.nbr))
        return pairs, r, res

    def step(self, strain_limit: float = np.inf) -> StepInfo:
        """Advance by one step (to the next collision, a cap, or strain_limit)."""
        return self.advance(strain_limit)

    def advance(self, strain_limit: float = np.inf, until: float = np.inf, every: int = 1) -> StepInfo:
        """Steps, each the one step(strain_limit) makes, until one shear-jams, leaves the strain at
        or above ``until`` or the step count a multiple of ``every``, or ends at a resync point
        (where a checkpoint may be due); at least one step. Returns the last one's StepInfo.
        Runs of steps are made by one compiled call (step_kernels.window) where they can be,
        the others here: the same trajectory, bit for bit, whatever ``every`` and ``until`` are."""
        while True:
            info, bailed = (self._compiled_window(strain_limit, until, every) if self._window_ready()
                            else (None, True))
            if bailed:  # the compiled attempt changed nothing but the factor cache: this step is made here
                info = self._python_step(strain_limit)
            if info.jammed or self.steps % every == 0 or not self.strain < until or self.at_resync:
                return info

    def _window_ready(self) -> bool:
        return self.compiled and self.cache is not None and self.cache.sparse() and not self._solved_here()

    def _python_step(self, strain_limit: float) -> StepInfo:
        """One step made here (forces, move, projection), whatever the set."""
        cfg = self.config
        pairs, r_closed, res = self.forces()
        dist_closed = self.last.dist
        p = float(dist_closed @ res.forces) / (self.dim * np.prod(self.lengths))
        info = StepInfo(0.0, False, res.jammed, p, pairs.shape[0], int(res.active.sum()), res.kkt)
        if res.jammed:
            return info
        self._track_kkt(res)
        vel = self.last.velocities
        vmax, urel = max_speeds(vel, r_closed, pairs, cfg.shear_rate)  # fastest particle, fastest contact
        t_cap = min(cfg.max_strain_step, strain_limit - self.strain)
        umax = max(vmax, urel)
        if umax > 0:
            t_cap = min(t_cap, cfg.max_displacement / umax)
        closed, r_all = self.last.closed, self.last.r_all
        held_keys = self.last.keys[res.active]
        held = np.zeros(self.nbr_keys.size, dtype=bool)  # the neighbour list is rebuilt only after the step
        held[self.last.idx[res.active]] = True
        start = (self.x, self.strain, self._disp_since_build, self.pending_key)
        for _ in range(STEP_RETRIES):
            t0 = time.perf_counter()
            dt, which = collision_time(r_all, vel, self.nbr, self.nbr_sigma, closed, t_cap, cfg.shear_rate)
            self.time_search += time.perf_counter() - t0
            # move: affine flow from the start-of-step y, plus the non-affine velocity
            disp = vel * dt
            disp[:, 0] += cfg.shear_rate * self.x[:, 1] * dt
            self.x = wrap(self.x + disp, self.box_at(self.strain + dt))
            self.strain += dt
            self._disp_since_build += vmax * dt
            self.pending_key = int(self.nbr_keys[which]) if which >= 0 else -1
            if self._project(held.copy()):
                break
            # the gap projection did not converge (ill-conditioned near jamming): retry shorter
            self.x, self.strain, self._disp_since_build, self.pending_key = start
            t_cap = dt / 4
            self.step_rejections += 1
        else:
            raise EngineError(f"gap projection failed after {STEP_RETRIES} step reductions at strain {self.strain:.6f}")
        self._end_step(held_keys, which)
        info.dt = dt
        info.collision = which >= 0
        return info

    def _track_kkt(self, res: LCPResult) -> None:
        """Fold the last force solve's KKT residuals (``res``, of self.last) into the run's
        extremes: max_fw into kkt_floor when the solve is at the precision floor
        (at_precision_floor, checked above KKT_FLOOR_CHECK), into max_kkt otherwise."""
        kkt = res.kkt
        for key in ("min_f", "min_w"):
            self.max_kkt[key] = min(self.max_kkt[key], kkt[key])
        self._track_max_fw(res, self.strain)
        if np.isfinite(kkt["backward"]):  # unchecked with LCPTolerances(backward=inf)
            self.max_kkt["backward"] = max(self.max_kkt["backward"], kkt["backward"])

    def _track_max_fw(self, res: LCPResult, strain: float) -> None:
        """Fold max_fw of the last force solve (``res``, made at ``strain``) into kkt_floor
        when it exceeds KKT_FLOOR_CHECK and is at the precision floor, else into max_kkt."""
        max_fw = res.kkt["max_fw"]
        if not max_fw <= KKT_FLOOR_CHECK:
            cond = self._active_condition(res)
            if at_precision_floor(max_fw, cond):
                if max_fw > self.kkt_floor["max_fw"]:
                    self.kkt_floor = {"max_fw": max_fw, "cond": cond, "strain": strain}
                return
        self.max_kkt["max_fw"] = max(self.max_kkt["max_fw"], max_fw)

    def _active_condition(self, res: LCPResult) -> float:
        """cond(N_AA) = lambda_max / |lambda_min| of the last force solve's active set (a rounded
        lambda_min of a singular N_AA can be negative; inf when it is 0)."""
        pairs, r = self.last.pairs[res.active], self.last.r[res.active]
        if pairs.shape[0] == 0:
            return 1.0
        normals = r / row_norms(r)[:, None]
        dense = pairs.shape[0] <= COND_DENSE_LIMIT
        N = contact_operator(pairs, normals, self.n, dense=dense)
        if dense:
            values = np.linalg.eigvalsh(N)
            lo, hi = values[0], values[-1]
        else:
            hi = float(spla.eigsh(N, k=1, which="LA", return_eigenvectors=False)[0])
            lo = SPDFactor(N).null_vector()[1] ** 2
        return float(hi / abs(lo)) if lo != 0 else float("inf")

    def _end_step(self, held_keys: np.ndarray, which: int) -> None:
        """Count the step (an event if it ended in the collision of neighbour pair ``which``,
        -1: none), hold the contacts that carried force and the colliding pair, and resync or
        rebuild the neighbour list where due."""
        self.events += which >= 0
        self.active_keys = insert_key(held_keys, self.pending_key) if which >= 0 else held_keys
        self.steps += 1
        self._after_steps()

    def _after_steps(self) -> None:
        """Resync, or rebuild the neighbour list, where due after the last step."""
        if self.at_resync:
            self.resync()
        else:
            self._maybe_rebuild()

    def _solved_here(self) -> bool:
        """Whether the last force solve was made at the current state (forces() returns it)."""
        last = self.last
        return last is not None and last.at[0] is self.x and last.at[1] == self.strain and last.at[2] is self.nbr

    def _compiled_window(self, strain_limit: float, until: float, every: int) -> tuple[StepInfo | None, bool]:
        """Steps by step_kernels.window from the current state (as advance asks): (the last
        step's StepInfo, None if none was made; whether the window ended in an attempt that
        could not be made there, which the caller then makes here next)."""
        t0 = time.perf_counter()
        cfg, last = self.config, self.last
        guess_keys, guess_forces = ((last.keys, last.result.forces) if last is not None and not last.result.jammed
                                    else (np.zeros(0, dtype=np.int64), np.zeros(0)))
        extremes = np.array([*(self.max_kkt[k] for k in KKT_KEYS), self.max_overlap, self.max_gap_closed])
        proj_keys, proj_forces = self._last_projection
        state = StepState(x=self.x, strain=self.strain, active_keys=self.active_keys, pending_key=self.pending_key,
                          guess_keys=guess_keys, guess_forces=guess_forces, proj_keys=proj_keys,
                          proj_forces=proj_forces, disp=self._disp_since_build)
        box = ShearedBox(lengths=self.lengths, strain0=self._strain0, rate=cfg.shear_rate)
        neighbours = NeighbourList(pairs=self.nbr, sigma=self.nbr_sigma, keys=self.nbr_keys,
                                   strain_at_build=self._strain_at_build, reach=self._reach)
        limits = WindowLimits(strain_limit=float(strain_limit), until=float(until), every=int(every),
                              steps=self.steps)
        (status, steps, events, passes, fallbacks, active_keys, made, refactorised, out, solve, x_before,
         strain_before) = step_kernels.window(state, self._step_settings, box, neighbours,
                                              self._factor_cache_args(), limits, extremes)
        if refactorised:
            self.cache.adopt(*made)
        info = None
        if steps:
            forces, active, kkt, dist, pairs = solve.forces, solve.active, solve.kkt, solve.dist, solve.pairs
            res = LCPResult(forces=forces, active=active, rates=solve.rates, jammed=False, null_vector=None,
                            kkt=kkt_dict(kkt, solve.iterations))
            if np.isfinite(cfg.lcp.backward):
                res.kkt["backward"] = float(kkt[3])
            self.last = ForceSolve(pairs=pairs, r=solve.r, dist=dist, result=res, closed=solve.closed,
                                   r_all=solve.r_all, velocities=solve.velocities, keys=solve.keys, idx=solve.idx,
                                   at=(x_before, strain_before, self.nbr))
            self.max_kkt = {k: float(v) for k, v in zip(KKT_KEYS, extremes[:4])}
            if not res.kkt["max_fw"] <= KKT_FLOOR_CHECK:  # the window ended after this solve, unfolded
                self._track_max_fw(res, strain_before)
            self.max_overlap, self.max_gap_closed = float(extremes[4]), float(extremes[5])
            self.x, self.strain, self._disp_since_build = out.x, out.strain, out.disp
            self.pending_key = int(out.pending_key)
            self.projection_passes += passes
            self.projection_fallbacks += fallbacks
            self._last_projection = (out.proj_keys, out.proj_forces)
            self.events += events
            self.steps += steps
            self.compiled_steps += steps
            self.active_keys = active_keys
            p = float(dist @ forces) / (self.dim * np.prod(self.lengths))
            info = StepInfo(out.dt, out.which >= 0, False, p, pairs.shape[0], int(active.sum()), res.kkt)
        self.time_solve += time.perf_counter() - t0
        if steps:
            self._after_steps()  # timed as time_search, as after a step made here
        return info, status != DONE

    def _factor_cache_args(self) -> FactorCacheArgs:
        """The factor cache as the step kernels take it."""
        h, state, fill_growth, pivot_floor, slot_keys, sorted_keys, sorted_slots = self.cache.kernel_args()
        refactor_below, supernodal, nd = self.cache.compiled_sets()
        return FactorCacheArgs(h=h, state=state, fill_growth=fill_growth, pivot_floor=pivot_floor,
                               slot_keys=slot_keys, sorted_keys=sorted_keys, sorted_slots=sorted_slots,
                               refactor_below=refactor_below, supernodal=supernodal, nd=nd)

    def _project(self, held: np.ndarray):
        """Remove the gap drift of constant-velocity moves.

        Minimum-norm displacement dX = T lambda with h + T^t dX = 0 on the held
        contacts (the previous active set) and h + T^t dX >= 0 on every other
        pair within gap_tol (the colliding pair included): the same LCP as the
        forces, with the gaps h in place of |gamma>. Up to ``PROJECTION_PASSES``
        passes (each a Newton step, so the residual squares). When held
        contacts and an overlap cannot be reconciled (a self-stress among them,
        or an overlap left after two passes) the held contacts are released to
        inequalities: they may then keep a small positive gap. If the passes end
        with an overlap beyond overlap_tol / 10 (a nearly jammed, overconstrained
        set) the unprojected positions are kept when they have none. Returns
        whether the result is acceptable. held (P,) bool: the neighbour pairs
        active in the force solve (modified)."""
        t0 = time.perf_counter()
        held |= self.nbr_keys == self.pending_key
        settled = PROJECTION_SETTLED * self.config.gap_tol

        def select_near():  # every pair within gap_tol, the held ones and the colliding pair
            r_all, dist_all = self._neighbour_separations()
            return select_pairs(r_all, dist_all, self.nbr_sigma, self.nbr, self.nbr_keys, held, np.inf,
                                self.config.gap_tol, self.config.shear_rate, always_key=self.pending_key)

        converged = False
        for attempt in range(PROJECTION_PASSES + 1):
            near = select_near()
            if near.held_gap_max < settled and near.h_min > -settled:
                converged = True
                break
            if attempt == 0:
                x_before, hmin_before = self.x, near.h_min
            if attempt == PROJECTION_PASSES:
                # accepted if no overlap is left beyond a tenth of overlap_tol (held gaps below hold_tol);
                # otherwise the unprojected positions are kept if they have no such overlap
                converged = near.h_min > -0.1 * self.config.overlap_tol
                if not converged and hmin_before > -0.1 * self.config.overlap_tol:
                    self.x = x_before
                    converged = True
                    self.projection_fallbacks += 1
                break
            if attempt >= 2 and held.any():
                held[:] = False
                near = select_near()
            pairs, n_vec, fixed, keys, h = near.pairs, near.normals, near.held, near.keys, near.h
            N = self._operator(pairs, n_vec)
            # the drift pattern changes little from step to step: the last multipliers (rescaled
            # by the solver) start the CG
            guess = lookup(keys, *self._last_projection) if attempt == 0 else None
            res = solve_contact_forces(N, h, fixed | (h < 0), self._projection_tol, fixed=fixed,
                                       keys=keys, cache=self.cache, guess=guess)
            if attempt == 0:
                self._last_projection = (keys, res.forces)
            if res.jammed:
                # the held contacts carry a self-stress: release them and only remove overlaps
                res = solve_contact_forces(N, h, h < 0, self._projection_tol, keys=keys, cache=self.cache)
                fixed = np.zeros_like(fixed)
                self.projection_fallbacks += 1
            dx = apply_T(pairs, n_vec, res.forces, self.n).reshape(self.n, self.dim)
            if fixed.any() and np.abs(dx).max() > PROJECTION_AMPLIFICATION * np.abs(h).max():
                # nearly redundant held contacts: zeroing their gaps would need a displacement far
                # larger than the gaps themselves; release them and only remove overlaps
                held[:] = False
                self.projection_fallbacks += 1
                continue
            self.x = wrap(self.x + dx, self.box)
            self._disp_since_build += float(row_norms(dx).max())
            self.projection_passes += 1
        self.time_solve += time.perf_counter() - t0
        return converged

    # -- resync points and checkpoints --------------------------------------------------------
    @property
    def at_resync(self) -> bool:
        """Whether the last step ended at a resync point (every ``config.resync_steps`` steps)."""
        return self.steps % self.config.resync_steps == 0

    def resync(self):
        """Forget the solver's history: a fresh factor cache, no warm starts from the last
        force solve or projection, the neighbour list rebuilt at the current positions. The
        trajectory from here is a function of engine_state() alone (bit for bit).

        One factor is shared by the force LCP and the gap projection: their contact sets differ
        by a few contacts, which the cache follows by row additions and deletions."""
        self.cache = FactorCache() if self.config.reuse_factor else None
        self.last: ForceSolve | None = None  # the last contact-force solve
        self._separation_memo = None
        self._last_projection = (np.zeros(0, dtype=np.int64), np.zeros(0))  # (keys, multipliers)
        self._rebuild_neighbours()

    def engine_state(self) -> dict:
        """What a checkpoint holds (arrays and Python scalars): with ``restore`` a run taken at a
        resync point continues bit for bit as if it had not stopped (timers aside)."""
        state = {"x": self.x.copy(), "radii": self.radii.copy(), "lengths": self.lengths.copy(),
                 "active_keys": self.active_keys.copy(),
                 "max_kkt": np.array([self.max_kkt[k] for k in KKT_KEYS]),
                 "kkt_floor": np.array([self.kkt_floor[k] for k in FLOOR_KEYS])}
        state.update({name: getattr(self, name) for name in STATE_SCALARS})
        return state

    @classmethod
    def restore(cls, state: dict, config: EngineConfig, header: dict) -> "Simulation":
        """The Simulation that engine_state() described, resynced (see resync), after checking
        ``state`` (check_engine_state; header: dim, n, phi of the run). Raises ValueError (one
        line) for a state that engine_state() cannot have written."""
        check_engine_state(state, config, header)
        x = state["x"]
        sim = cls(x, state["radii"], Box(state["lengths"], float(state["_strain0"])), config)
        sim.x = x  # as saved, not re-wrapped
        sim.active_keys = state["active_keys"]
        sim.max_kkt = {k: float(v) for k, v in zip(KKT_KEYS, state["max_kkt"])}
        sim.kkt_floor = {k: float(v) for k, v in zip(FLOOR_KEYS, state["kkt_floor"])}
        for name in STATE_SCALARS:
            setattr(sim, name, type(getattr(sim, name))(state[name]))
        sim.resync()
        return sim

    # -- outputs ---------------------------------------------------------------------------
    def jammed_forces(self):
        """(pairs (Nc, 2), f0 (Nc,)) of the jammed state found by the last solve, with
        every contact of it closed (close_jam): the support of the self-stress, f0 the
        unit-norm self-stress of the closed geometry."""
        pairs, res = self.last.pairs, self.last.result
        support = res.null_vector > self.config.lcp.force * res.null_vector.max()
        return pairs[support], self.close_jam(self.last.keys[support], pairs[support])

    def close_jam(self, keys: np.ndarray, pairs: np.ndarray) -> np.ndarray:
        """Close every contact of a jammed support (keys (S,), pairs (S, 2)) and return
        its self-stress f0 (S,), unit norm, non-negative.

        The support has one contact more than the degrees of freedom it constrains, so
        its gaps h cannot all be zeroed by moving particles: their component along the
        self-stress s is invariant to first order. The strain is not (<s|gamma> < 0
        resists the shear), so each pass is a Newton step on positions and strain,
        minimum-norm: (N + gamma gamma^t) lambda = -h, dX = T lambda, d(strain) =
        gamma.lambda, the particles moved by dX plus the affine shear of d(strain):
        shearing on until the last gap closes. Closed pairs (gap < gap_tol) that reach
        a particle outside the support are closed with it (their particles follow).
        Up to JAM_CLOSE_PASSES passes, until every support gap and every overlap is
        below PROJECTION_SETTLED gap_tol; what is left is kept in ``jam_close``
        (max_gap on the support, strain added, passes, overlap) and an overlap beyond
        overlap_tol raises EngineError."""
        cfg = self.config
        where = positions_in(keys, self.nbr_keys)
        if (where < 0).any():
            raise EngineError("a contact of the jammed support is not a neighbour pair")
        in_support = np.zeros(self.nbr_keys.size, dtype=bool)
        in_support[where] = True
        on_support = np.zeros(self.n, dtype=bool)
        on_support[pairs.ravel()] = True
        # closed pairs that reach a particle outside the support bring their own degrees of
        # freedom: they are closed with it (their particles follow), the others must open
        outside = ~(on_support[self.nbr[:, 0]] & on_support[self.nbr[:, 1]])
        settled = PROJECTION_SETTLED * cfg.gap_tol
        added, passes = 0.0, 0
        for passes in range(JAM_CLOSE_PASSES + 1):
            r_all, dist_all = self._neighbour_separations()
            gaps = dist_all - self.nbr_sigma
            closed = in_support | (outside & (gaps < cfg.gap_tol))
            if (np.abs(gaps[in_support]).max() <= settled and gaps.min() >= -settled) or passes == JAM_CLOSE_PASSES:
                break
            r, d, h = r_all[closed], dist_all[closed], gaps[closed]
            normals = r / d[:, None]
            gamma = cfg.shear_rate * r[:, 0] * r[:, 1] / d
            near = self.nbr[closed]
            N = contact_operator(near, normals, self.n, dense=near.shape[0] <= JAM_DENSE_LIMIT)
            lam = _bordered_solve(N, gamma, -h)
            dstrain = float(gamma @ lam)
            dx = apply_T(near, normals, lam, self.n).reshape(self.n, self.dim)
            dx[:, 0] += cfg.shear_rate * self.x[:, 1] * dstrain
            self.x = wrap(self.x + dx, self.box_at(self.strain + dstrain))
            self.strain += dstrain
            added += dstrain
        overlap = float(max(0.0, -gaps.min())) if gaps.size else 0.0
        self.jam_close = {"max_gap": float(np.abs(gaps[in_support]).max()), "strain_added": added, "passes": passes,
                          "overlap": overlap}
        self.max_overlap = max(self.max_overlap, overlap)
        if overlap > cfg.overlap_tol:
            raise EngineError(f"closing the jammed contacts made an overlap of {overlap:.3e} d")
        normals = r_all[where] / dist_all[where][:, None]
        N = contact_operator(pairs, normals, self.n, dense=pairs.shape[0] <= JAM_DENSE_LIMIT)
        f0, _ = SPDFactor(N).null_vector()
        f0 = f0 if f0.sum() > 0 else -f0
        return f0 / np.linalg.norm(f0)

    def snapshot_forces(self):
        """(pairs (Nc, 2), f (Nc,)) of the contacts carrying force in the last solve."""
        pairs, res = self.last.pairs, self.last.result
        keep = res.forces > 0
        return pairs[keep], res.forces[keep]

    def sampled(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(positions (N, D), pairs (Nc, 2), forces (Nc,)) of a sample of the run now: the
        positions and the contacts carrying force in the LCP solve at them (forces)."""
        self.forces()
        return (self.x, *self.snapshot_forces())


def _box_strain(strain: float, strain0: float, shear_rate: float) -> float:
    """The box's own strain at elapsed strain ``strain`` of a run that started at ``strain0``."""
    return strain if shear_rate > 0 else 2.0 * strain0 - strain


ENGINE_ARRAYS = {"x": (np.float64, 2), "radii": (np.float64, 1), "lengths": (np.float64, 1),
                 "active_keys": (np.int64, 1), "max_kkt": (np.float64, 1), "kkt_floor": (np.float64, 1)}
"""The arrays of Simulation.engine_state: dtype and number of dimensions."""


def check_engine_state(state: dict, config: EngineConfig, header: dict) -> None:
    """ValueError (one line) unless ``state`` is what engine_state() writes for a run of
    header's dim, n and phi: every entry present, ENGINE_ARRAYS of their dtype, max_kkt and
    kkt_floor of their lengths, STATE_SCALARS finite numbers of the attributes' types
    (integers where those are), the configuration (x, radii, lengths, the pairs of the strictly
    ascending active keys) valid as a state file's (state_file.check_configuration, with
    config's overlap_tol) and the pending key -1 or a pair's key."""
    missing = [k for k in (*ENGINE_ARRAYS, *STATE_SCALARS) if k not in state]
    if missing:
        raise ValueError(f"engine state lacks {', '.join(missing)}")
    for name, (dtype, ndim) in ENGINE_ARRAYS.items():
        value = state[name]
        if not (isinstance(value, np.ndarray) and value.dtype == dtype and value.ndim == ndim):
            raise ValueError(f"engine state {name} is not a {ndim}-d {np.dtype(dtype).name} array")
    if state["max_kkt"].shape != (len(KKT_KEYS),) or state["kkt_floor"].shape != (len(FLOOR_KEYS),):
        raise ValueError("engine state max_kkt or kkt_floor has the wrong length")
    for name in STATE_SCALARS:
        value, kind = state[name], SCALAR_TYPES.get(name, float)
        allowed = (int,) if kind is int else (int, float)
        if isinstance(value, bool) or not isinstance(value, allowed) or not np.isfinite(float(value)):
            raise ValueError(f"engine state {name} = {value!r} is not a finite {kind.__name__}")
    n, keys = header["n"], state["active_keys"]
    if keys.size and not (np.diff(keys) > 0).all():
        raise ValueError("engine state active_keys are not strictly ascending")
    pairs = np.stack([keys // n, keys % n], axis=1)
    strain = _box_strain(state["strain"], state["_strain0"], config.shear_rate)
    arrays = {"positions": state["x"], "radii": state["radii"], "box": state["lengths"], "pairs": pairs,
              "forces": np.zeros(keys.size)}
    check_configuration(ValueError, "engine state", arrays, strain, {},
                        header | {"engine_overlap_tol": config.overlap_tol})
    pending = state["pending_key"]
    if pending != -1 and not (0 <= pending // n < pending % n < n):
        raise ValueError(f"engine state pending_key = {pending} is not a pair's key")


def at_precision_floor(max_fw: float, cond: float) -> bool:
    """Whether a force solve's complementarity residual max_fw (relative, LCPResult.kkt) is
    explained by the conditioning of its active set: N_AA numerically singular (cond >= 1/eps:
    its forces have no correct digit) or max_fw <= eps cond(N_AA). Such solves are the last
    ones before a shear jam, or a near-jam that the shear undoes (docs/numerics.md)."""
    eps = np.finfo(np.float64).eps
    return bool(cond >= 1.0 / eps or max_fw <= eps * cond)


def warm_sparse_solves(n_particles: int = 300, seed: int = 0) -> int:
    """Compile (or load from numba's cache) the kernels of the sparse force
    solves, which small runs never reach. Two factor-cache LCP solves on a 2D
    chain network: contacts (i, i+1), and (i, i+2) for even i (~1.5 N of them,
    above DENSE_LIMIT) with random unit normals (N is then well conditioned:
    eigenvalues 5e-3 to 5 at N = 300), forces set to be positive so that each
    solve is one linear solve; the second has 4 contacts removed and the
    normals turned by ~1e-3, which the cache solves by CG. Returns the number
    of CG solves run (> 0 unless the cost model stops choosing CG there)."""
    rng = np.random.default_rng(seed)
    i = np.arange(n_particles)
    pairs = np.concatenate([np.stack([i[:-1], i[1:]], 1), np.stack([i[:-2:2], i[2::2]], 1)])
    pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
    angles = rng.uniform(0.0, 2.0 * np.pi, pairs.shape[0])
    keys = _keys(pairs, n_particles)
    cache = FactorCache()
    for turn, keep in ((0.0, np.arange(pairs.shape[0])), (1e-3, np.arange(4, pairs.shape[0]))):
        a = angles[keep] + turn * rng.standard_normal(keep.size)
        N = contact_operator(pairs[keep], np.stack([np.cos(a), np.sin(a)], 1), n_particles)
        g = -(N @ rng.uniform(1.0, 2.0, keep.size))  # solved by positive forces: one linear solve
        solve_contact_forces(N, g, np.ones(keep.size, dtype=bool), keys=keys[keep], cache=cache)
    return cache.n_pcg
