"""Run protocols on top of the engine: shear to jam, and steady-flow sampling.

Both start from an isotropic overlap-free packing (``jamflow.engine.packing``) and shear
at unit rate (time = strain). Results are ``jamflow.core.state_file.State`` objects plus a
small time series; the CLI writes them to state files.
"""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field

import numpy as np

from jamflow.core.bounds import MAX_SAMPLES
from jamflow.core.network import (
    Stress,
    build_network,
    coordination,
    isostatic_count,
    stress,
)
from jamflow.core.state_file import State
from jamflow.engine.simulation import Simulation

TIMESERIES_COLUMNS = ("strain", "p", "n_closed", "n_active", "events")


class Progress:
    """A progress line on stderr every ``every`` seconds when enabled (a terminal)."""

    def __init__(self, label: str, enabled: bool | None = None, every: float = 2.0):
        self.label = label
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self.every = every
        self._last = time.monotonic()

    def __call__(self, sim: Simulation, p: float, target: float):
        if not self.enabled or time.monotonic() - self._last < self.every:
            return
        self._last = time.monotonic()
        print(f"\r[{self.label}] strain {sim.strain:.4f}/{target:g}  events {sim.events}  p {p:.4g}   ",
              end="", file=sys.stderr, flush=True)

    def done(self):
        if self.enabled:
            print(file=sys.stderr)


@dataclass
class RunRecord:
    """Time series (every ``record_every`` steps) and run statistics."""

    rows: list = field(default_factory=list)

    def add(self, sim: Simulation, p: float, n_closed: int, n_active: int):
        self.rows.append((sim.strain, p, n_closed, n_active, sim.events))

    def table(self) -> np.ndarray:
        return np.array(self.rows, dtype=np.float64).reshape(-1, len(TIMESERIES_COLUMNS))


def run_stats(sim: Simulation, wall: float) -> dict:
    """Attributes describing the numerics of a run. kkt_max_fw: the worst complementarity
    residual of every force solve (in the stepped engine: of its steps' solves and of the
    exact stretches'); exact_handovers: the stepped engine's exact stretches (0 for the exact
    engine), stepped_solve_failures: those of them after a failed step solve (SteppedSimulation);
    kkt_max_fw_regular: of the solves not at the double-precision floor of their active set
    (Simulation.kkt_floor, at_precision_floor);
    kkt_floor_max_fw, kkt_floor_cond, kkt_floor_strain: the worst solve at that floor, its
    cond(N_AA) and the run's strain there (all 0 when no solve was at it)."""
    floor = sim.kkt_floor
    return {
        "events": sim.events,
        "steps": sim.steps,
        "wall_seconds": wall,
        "time_solve": sim.time_solve,
        "time_search": sim.time_search,
        "kkt_min_f": sim.max_kkt["min_f"],
        "kkt_min_w": sim.max_kkt["min_w"],
        "kkt_max_fw": max(sim.max_kkt["max_fw"], floor["max_fw"]),
        "kkt_max_fw_regular": sim.max_kkt["max_fw"],
        "kkt_floor_max_fw": floor["max_fw"],
        "kkt_floor_cond": floor["cond"],
        "kkt_floor_strain": floor["strain"],
        "kkt_backward": sim.max_kkt["backward"],
        "max_overlap": sim.max_overlap,
        "max_closed_gap": sim.max_gap_closed,
        "projection_fallbacks": sim.projection_fallbacks,
        "step_rejections": sim.step_rejections,
        "exact_handovers": getattr(sim, "handovers", 0),
        "stepped_solve_failures": getattr(sim, "solve_failures", 0),
    }


def jammed_checks(sim: Simulation, pairs: np.ndarray, f0: np.ndarray) -> dict:
    """Invariants of a jammed state: |T f0| / |f0|, min f0 / mean f0, contacts
    among non-rattlers against D (N' - 1) + 1, and mu* = -<gamma|f0> D / <r|f0>."""
    net = build_network(sim.x, pairs, sim.box)
    coord = coordination(pairs, sim.n, sim.dim)
    residual = float(np.linalg.norm(net.T() @ f0) / np.linalg.norm(f0))
    return {
        "force_balance": residual,
        "min_f0_over_mean": float(f0.min() / f0.mean()),
        "n_nonrattlers": coord.n_nonrattlers,
        "n_contacts_nonrattler": coord.n_contacts,
        "isostatic": coord.n_contacts == isostatic_count(coord.n_nonrattlers, sim.dim),
        "mu_star": float(-(net.gamma @ f0) * sim.dim / (net.dist @ f0)),
    }


PROGRESS = {"shear-jam": ("rows", "start", "wall"), "flow": ("rows", "samples", "start", "next_sample", "wall")}
"""The entries of the progress that shear_to_jam and sample_flow save with their checkpoints
(a checkpoint without them is refused: Checkpoints' progress)."""


def _continued(sim: Simulation, resumed: dict | None) -> tuple[RunRecord, float, float]:
    """(time series, start strain, wall seconds already spent) of a run: a fresh one, or the
    one whose checkpoint progress is ``resumed``."""
    if resumed is None:
        return RunRecord(), sim.strain, 0.0
    return RunRecord([tuple(row) for row in resumed["rows"]]), resumed["start"], resumed["wall"]


def shear_to_jam(sim: Simulation, min_strain: float, max_strain: float, progress: Progress | None = None,
                 record_every: int = 50, checkpoints=None, resumed: dict | None = None
                 ) -> tuple[State, dict, np.ndarray]:
    """Shear until a shear-jammed state appears or ``max_strain`` is reached.

    Returns (state, attrs, timeseries). A jammed state carries f0~ (unit norm,
    non-negative) as its contact forces; attrs: outcome ('jammed', 'jammed_early'
    when jam_strain < min_strain, 'unjammed'), jam_strain, long_enough and the
    checks of ``jammed_checks``. checkpoints (jamflow.engine.checkpoint.Checkpoints):
    saved at resync points when due; resumed: the progress of the checkpoint ``sim``
    was restored from (the run continues it).
    """
    record, start, wall_before = _continued(sim, resumed)
    t0 = time.perf_counter()
    jammed = False
    while sim.strain < start + max_strain:
        info = sim.advance(start + max_strain, start + max_strain, record_every)
        if sim.steps % record_every == 0 or info.jammed:
            record.add(sim, info.p, info.n_closed, info.n_active)
        if progress:
            progress(sim, info.p, start + max_strain)
        if info.jammed:
            jammed = True
            break
        if checkpoints and checkpoints.due(sim):
            checkpoints.save(sim, {"rows": record.table(), "start": start,
                                   "wall": wall_before + time.perf_counter() - t0})
    if progress:
        progress.done()
    attrs = run_stats(sim, wall_before + time.perf_counter() - t0)
    if jammed:
        pairs, forces = sim.jammed_forces()  # closes the support's contacts: the strain moves by ~1e-7
        x = sim.x
        jam_strain = sim.strain - start
        attrs.update(jammed_checks(sim, pairs, forces))
        attrs.update({f"jam_close_{key}": value for key, value in sim.jam_close.items()})
        attrs.update(jammed=True, jam_strain=jam_strain, long_enough=bool(jam_strain >= min_strain),
                     outcome="jammed" if jam_strain >= min_strain else "jammed_early")
    else:
        x, pairs, forces = sim.sampled()
        attrs.update(jammed=False, jam_strain=float("nan"), long_enough=False, outcome="unjammed")
    state = State(x.copy(), sim.radii.copy(), sim.box, pairs, forces, attrs)
    return state, attrs, record.table()


def check_jam_request(min_strain: float, max_strain: float) -> None:
    """ValueError (one line) unless max_strain > 0 and min_strain >= 0 (NaN refused):
    callers check before building the packing."""
    if not (max_strain > 0 and min_strain >= 0):
        raise ValueError("shear-jam needs max_strain > 0 and min_strain >= 0")


def check_flow_request(strain: float, transient: float, sample_every: float) -> None:
    """ValueError (one line) unless strain > 0, transient >= 0, sample_every > 0 and
    >= 1e-9 of the final strain, and at most MAX_SAMPLES snapshots: callers check
    before building the packing."""
    if not (sample_every > 0 and strain > 0 and transient >= 0):
        raise ValueError("flow needs strain > 0, transient >= 0 and sample_every > 0")
    if sample_every < 1e-9 * max(1.0, transient + strain):
        raise ValueError(f"flow: sample_every = {sample_every:g} is below 1e-9 of the strain it samples to "
                         "(the strain's float spacing would stall the sampling)")
    if strain / sample_every > MAX_SAMPLES:
        raise ValueError(f"flow: strain / sample_every = {strain / sample_every:.3g} snapshots, above the "
                         f"{MAX_SAMPLES} a run keeps; raise sample_every")


def sample_flow(sim: Simulation, strain: float, transient: float, sample_every: float,
                progress: Progress | None = None, record_every: int = 50, checkpoints=None,
                resumed: dict | None = None) -> tuple[list[State], dict, np.ndarray]:
    """Shear for ``transient + strain``, saving a snapshot every ``sample_every``
    after the transient. Each snapshot has the LCP forces (contacts with f > 0)
    and attrs p, z, delta_z, mu, sigma, strain: delta_z is NaN when no non-rattler is left
    (no rigid force-bearing cluster), mu when no contact carries force (p = 0). Stops early, flagged, if the
    system shear-jams (attrs jammed, and jam_strain: the strain from the start at which it jammed,
    NaN when it did not). checkpoints, resumed: as in shear_to_jam."""
    check_flow_request(strain, transient, sample_every)
    record, start, wall_before = _continued(sim, resumed)
    samples = list(resumed["samples"]) if resumed else []
    next_sample = resumed["next_sample"] if resumed else start + transient
    end = start + transient + strain
    t0 = time.perf_counter()
    jammed = False
    while sim.strain < end - 1e-12:
        target = min(next_sample, end)
        if sim.strain >= target - 1e-15:
            samples.append(_flow_snapshot(sim))
            next_sample += sample_every
            continue
        info = sim.advance(target, min(target - 1e-15, end - 1e-12), record_every)
        if sim.steps % record_every == 0:
            record.add(sim, info.p, info.n_closed, info.n_active)
        if progress:
            progress(sim, info.p, end)
        if info.jammed:
            jammed = True
            break
        if checkpoints and checkpoints.due(sim):
            checkpoints.save(sim, {"rows": record.table(), "samples": samples, "start": start,
                                   "next_sample": next_sample, "wall": wall_before + time.perf_counter() - t0})
    if not jammed and sim.strain >= next_sample - 1e-12:
        samples.append(_flow_snapshot(sim))
    if progress:
        progress.done()
    attrs = run_stats(sim, wall_before + time.perf_counter() - t0)
    attrs.update(jammed=jammed, jam_strain=sim.strain - start if jammed else float("nan"), n_samples=len(samples),
                 transient=transient, sample_every=sample_every)
    return samples, attrs, record.table()


def _flow_snapshot(sim: Simulation) -> State:
    x, pairs, forces = sim.sampled()
    net = build_network(x, pairs, sim.box)
    coord = coordination(pairs, sim.n, sim.dim)
    st = stress(net, forces) if len(forces) else Stress(0.0, 0.0, float("nan"), 0.0, 0.0)
    attrs = {"p": st.p, "sigma": st.sigma, "mu": st.mu, "z": coord.z, "delta_z": coord.delta_z,
             "n_nonrattlers": coord.n_nonrattlers}
    return State(x.copy(), sim.radii.copy(), sim.box, pairs, forces, attrs)
