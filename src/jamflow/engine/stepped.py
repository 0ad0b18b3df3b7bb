"""The stepped engine: overdamped hard spheres in the Affine Solvent Model advanced by
fixed strain steps, one contact-force solve per step for every collision inside it
(the catching-up scheme of Maury & Venel, ESAIM M2AN 45, 2011, for the ASM's affine drag).

One step of strain dt from positions x (units d = xi0 = gammadot = 1, time = strain):
1. the constraint set C: every neighbour pair whose gap h is below the distance it can close
   in dt (REACH_SAFETY dt times a bound on its approach speed);
2. forces f on C from the LCP  w = N f + gamma + h / dt >= 0,  f >= 0,  f.w = 0,
   N = T^t T, gamma the affine gap rates: the velocity V = T f is the one closest to the
   affine flow that keeps every linearised gap h + dt (gamma + T^t V) non-negative;
3. every particle moves by (shear_rate y_i e_x + V_i) dt.
A sphere's gap is a convex function of the positions, so the linearised gap is a lower bound
of the true one: a pair of C cannot overlap after the step (beyond the solve's tolerance).
A pair outside C that overlaps after the move redoes the step with a wider C.

When the step's LCP has no solution (a self-stress s >= 0 of C with s.(gamma + h / dt) < 0:
no admissible motion over dt), a jam may lie within dt; then, and when the step's solve fails
(an active set that does not converge, LCPError; velocities that would outrun the neighbour list,
NEIGHBOUR_SAFETY; an overlap that only an inexact solve of an ill-conditioned set near a jam
leaves, STEP_OVERLAP), the exact event-driven engine
(jamflow.engine.simulation.Simulation) takes over from the step's start for HANDOVER_STEPS
steps' strain, and closes the jam exactly if there is one. Sampled forces are the exact LCP
of the sampled geometry with the step's force-bearing contacts closed (``sampled``).
"""
from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from jamflow.core.errors import EngineError, LCPError
from jamflow.core.geometry import separations, wrap
from jamflow.core.keys import lookup, member
from jamflow.core.network import apply_T
from jamflow.engine.contact_forces import solve_contact_forces
from jamflow.engine.pair_selection import select_pairs
from jamflow.engine.settings import EngineConfig
from jamflow.engine.simulation import ForceSolve, Simulation, StepInfo
from jamflow.engine.step_kernels import max_speeds, row_norms

REACH_SAFETY = 2.0
"""C holds the pairs whose gap is below REACH_SAFETY dt (u_affine + 2 u_last): u_affine the
largest affine approach speed of a neighbour pair (|r_y| <= its contact distance), u_last the
largest particle speed of the last step."""
REACH_GROWTH = 4.0
"""A step redone because a pair outside C overlapped widens C's reach by this factor."""
STEP_RETRIES = 8
"""Widenings of C allowed in one step before the run fails (EngineError)."""
NEIGHBOUR_SAFETY = 0.25
"""A step moves no particle non-affinely by more than this fraction of the neighbour list's skin:
its length is cut by the last step's largest speed, and a step whose own velocities would move a
particle further is made by the exact engine (the overlap checks use the neighbour list)."""
LANDING = 1.5
"""A step that would leave less than (LANDING - 1) steps to the strain limit (a sample's strain, the
run's end) ends on the limit instead, exactly: no step is shorter than half a step there (a step
of a rounding error's length would open every contact, h / dt being huge, and leave a sample none)."""
STEP_OVERLAP = 0.1
"""A step whose move overlaps a pair of C by more than this fraction of overlap_tol had an inexact
solve (C's gaps cannot overlap otherwise): the exact engine makes it instead."""
HANDOVER_STEPS = 2
"""Steps' strain (strain_step each) that the exact engine runs after a step's LCP had no solution."""


class SteppedSimulation(Simulation):
    """Simulation advanced by the stepped engine (config.engine == 'stepped', step config.strain_step),
    with exact stretches near jams. The same interface as Simulation: advance, sampled,
    jammed_forces, engine_state / restore; events counts only the exact stretches' collisions."""

    def __init__(self, positions, radii, box, config: EngineConfig = EngineConfig(engine="stepped")):
        super().__init__(positions, radii, box, config)
        self.exact_until = self.strain  # the exact engine moves the particles while strain < exact_until
        self.speed = 0.0  # largest particle speed |V_i| of the last stepped step
        self.handovers = 0  # exact stretches so far
        self.solve_failures = 0  # of them, those after a failed solve (see _stepped_step)

    def resync(self):
        """Simulation.resync, and no warm start from the last step's forces."""
        super().resync()
        self.step_forces = (np.zeros(0, dtype=np.int64), np.zeros(0))

    def advance(self, strain_limit: float = np.inf, until: float = np.inf, every: int = 1) -> StepInfo:
        """As Simulation.advance: steps until one shear-jams, the strain reaches ``until``, the step
        count is a multiple of ``every`` or a resync point is reached; at least one step."""
        while True:
            if self.strain < self.exact_until:
                return super().advance(min(strain_limit, self.exact_until), min(until, self.exact_until), every)
            info = self._stepped_step(strain_limit)
            if info is None:  # no admissible motion over the step: the exact engine takes over
                self.exact_until = self.strain + HANDOVER_STEPS * self.config.strain_step
                self.handovers += 1
                self.resync()
                close_contacts(self, self.active_keys)  # the exact engine starts from closed contacts
                continue
            if self.steps % every == 0 or not self.strain < until or self.at_resync:
                return info

    def _stepped_step(self, strain_limit: float) -> StepInfo | None:
        """One step of the scheme (module docstring); None, having changed nothing, when its LCP
        has no solution, its active-set solve does not converge (LCPError), its velocities would
        outrun the neighbour list (NEIGHBOUR_SAFETY) or its move overlaps a pair of C beyond
        STEP_OVERLAP overlap_tol."""
        cfg = self.config
        dt = cfg.strain_step
        if self.speed > 0:  # no particle outruns the neighbour list's skin in one step
            dt = min(dt, NEIGHBOUR_SAFETY * cfg.skin / self.speed)
        landing = strain_limit - self.strain <= LANDING * dt  # this step ends on strain_limit exactly
        if landing:
            dt = strain_limit - self.strain
        r_all, dist_all = self._neighbour_separations()
        affine = float(np.abs(r_all[:, 1]).max()) if r_all.size else 0.0
        reach = REACH_SAFETY * dt * (affine + 2.0 * self.speed)
        t0 = time.perf_counter()
        try:
            for _ in range(STEP_RETRIES):
                sel = select_pairs(r_all, dist_all, self.nbr_sigma, self.nbr, self.nbr_keys,
                                   np.zeros(self.nbr_keys.size, dtype=bool), 0.0, max(reach, cfg.gap_tol),
                                   cfg.shear_rate)
                N = self._operator(sel.pairs, sel.normals)
                guess = lookup(sel.keys, *self.step_forces)
                g = sel.gamma + sel.h / dt
                try:
                    res = solve_contact_forces(N, g, self._warm_set(sel, g), cfg.lcp,
                                               apply_T=lambda f, sel=sel: apply_T(sel.pairs, sel.normals, f, self.n),
                                               keys=sel.keys, cache=self.cache, guess=guess)
                except LCPError:  # the active set cycled: the exact engine, whose sets change one by one, goes on
                    self.solve_failures += 1
                    return None
                if res.jammed:
                    return None
                vel = apply_T(sel.pairs, sel.normals, res.forces, self.n).reshape(self.n, self.dim)
                speed = max_speeds(vel, sel.r, sel.pairs, cfg.shear_rate)[0]
                if speed * dt > NEIGHBOUR_SAFETY * cfg.skin:
                    self.solve_failures += 1  # a move that could outrun the neighbour list (forces of a near-jam)
                    return None
                disp = vel * dt
                disp[:, 0] += cfg.shear_rate * self.x[:, 1] * dt
                box = self.box_at(self.strain + dt)
                x = wrap(self.x + disp, box)
                gaps = row_norms(separations(x, self.nbr, box)) - self.nbr_sigma
                if not (gaps[~sel.mask] < 0).any():
                    break
                reach *= REACH_GROWTH
                self.step_rejections += 1
            else:
                raise EngineError(f"stepped engine: pairs outside the constraint set kept overlapping after "
                                  f"{STEP_RETRIES} widenings at strain {self.strain:.6f}")
        finally:
            self.time_solve += time.perf_counter() - t0
        overlap = float(-gaps.min()) if gaps.size else 0.0
        if overlap > STEP_OVERLAP * cfg.overlap_tol:  # an inexact solve (an ill-conditioned set near a jam)
            self.solve_failures += 1
            return None
        self.max_overlap = max(self.max_overlap, overlap)
        self.last = ForceSolve(sel.pairs, sel.r, sel.dist, res, sel.mask, r_all, vel, sel.keys, sel.idx,
                               (self.x, self.strain, self.nbr))
        self._track_kkt(res)
        p = float(sel.dist @ res.forces) / (self.dim * np.prod(self.lengths))
        self.speed = speed
        self.x, self.strain = x, strain_limit if landing else self.strain + dt
        self._disp_since_build += self.speed * dt
        self.active_keys = sel.keys[res.forces > 0]
        self.step_forces = (sel.keys, res.forces)
        self.steps += 1
        self._after_steps()
        return StepInfo(dt, False, False, p, sel.pairs.shape[0], int(res.active.sum()), res.kkt)

    def _warm_set(self, sel, g: np.ndarray) -> np.ndarray:
        """The step's first active set (sel's pairs): the contacts that carried force in the last
        step, and the pairs the last step's velocities would close within this one
        (g + n.(V_j - V_i) < 0)."""
        warm = member(sel.keys, self.active_keys)
        if self.last is not None:
            vel = self.last.velocities
            closing = g + ((vel[sel.pairs[:, 1]] - vel[sel.pairs[:, 0]]) * sel.normals).sum(1) < 0
            warm |= closing
        return warm

    def sampled(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(positions (N, D), pairs (Nc, 2), forces (Nc,)) of the configuration now with the
        contacts that carried force in the last step closed (Simulation._project, a
        minimum-norm displacement of the gaps they kept, ~dt^2 u^2 / d) and the exact LCP forces
        of that geometry; the stepped trajectory is not changed. In an exact stretch: the exact
        engine's (Simulation.sampled)."""
        if self.strain < self.exact_until:
            return super().sampled()
        exact = Simulation(self.x, self.radii, self.box, replace(self.config, engine="exact"))
        exact.x = self.x
        close_contacts(exact, self.active_keys)
        self.max_overlap = max(self.max_overlap, exact.max_overlap)
        return exact.sampled()

    STATE_EXTRAS = ("exact_until", "speed", "handovers", "solve_failures")
    """The scalars engine_state holds beyond Simulation's."""

    def engine_state(self) -> dict:
        """Simulation.engine_state with STATE_EXTRAS."""
        return super().engine_state() | {name: getattr(self, name) for name in self.STATE_EXTRAS}

    @classmethod
    def restore(cls, state: dict, config: EngineConfig, header: dict) -> "SteppedSimulation":
        """Simulation.restore of a stepped run's state (ValueError, one line, when STATE_EXTRAS are
        missing or not finite numbers, handovers a non-negative integer)."""
        state = dict(state)
        extras = {name: state.pop(name, None) for name in cls.STATE_EXTRAS}
        for name, value in extras.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
                raise ValueError(f"stepped engine state {name} = {value!r} is not a finite number")
        for name in ("handovers", "solve_failures"):
            if not (isinstance(extras[name], int) and extras[name] >= 0):
                raise ValueError(f"stepped engine state {name} = {extras[name]!r} is not a count")
        sim = super().restore(state, config, header)
        for name, value in extras.items():
            setattr(sim, name, type(getattr(sim, name))(value))
        return sim


def close_contacts(sim: Simulation, keys: np.ndarray) -> None:
    """Close the gaps of the contacts ``keys`` (those that carried force in a stepped step, left
    open by ~dt^2 u^2 / d) by the exact engine's gap projection (Simulation._project: minimum-norm
    displacement, no other pair overlapping), and hold them as sim's active contacts. EngineError
    when the projection does not settle."""
    sim.active_keys = keys
    if not sim._project(member(sim.nbr_keys, keys)):
        raise EngineError(f"stepped engine: closing the step's contacts failed at strain {sim.strain:.6f}")


def engine_class(config: EngineConfig) -> type[Simulation]:
    """The Simulation class of ``config.engine``: Simulation (exact) or SteppedSimulation."""
    return SteppedSimulation if config.engine == "stepped" else Simulation


def simulation(positions: np.ndarray, radii: np.ndarray, box, config: EngineConfig = EngineConfig()) -> Simulation:
    """The Simulation of ``config.engine`` (engine_class); arguments as Simulation's."""
    return engine_class(config)(positions, radii, box, config)


def restored(state: dict, config: EngineConfig, header: dict) -> Simulation:
    """engine_class(config).restore: Simulation.restore or SteppedSimulation.restore."""
    return engine_class(config).restore(state, config, header)
