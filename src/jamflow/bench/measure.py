"""Run time against error: the measurements behind ``results/benchmarks/``.

Four questions, each a few small functions (tables are ``pandas.DataFrame``):

1. Engine accuracy against cost (``accuracy_sweep``): flow observables (mean p,
   mean mu, mean contact number z_all over a strain window) and shear-jamming
   observables (jamming strain, mu*) for a fixed set of seeds, as a function of
   one ``EngineConfig`` setting at a time; errors against the finest setting of
   the sweep, same seed, next to the CPU time.
2. Solver strategy (``solver_comparison``): a fresh factorisation for every
   linear solve against the factor cache, same seed and window: largest position
   difference at the end, event counts, speed-up.
3. Statistics (``ci_width_table``, ``precision_extrapolation``): 95 % CI width
   of each Table 1 exponent against the number of independent states, by
   subsampling the states (jammed states, flow runs) of an aggregated scene.
4. Scaling (``scaling_point``, ``growth_exponents``): time per event and per
   unit strain against N from short flow windows.

Units: lengths in d (small diameter), time = strain (gammadot = 1); CPU and
wall times in seconds (``time.process_time`` / ``time.perf_counter``). The runs
use the public engine API (Simulation, EngineConfig, step, events, steps,
time_solve, time_search); the floor of an event (``event_cost_floor``) also times
the engine's kernels (factor, pair selection, collision search) alone.
"""
from __future__ import annotations

import math
import time
from dataclasses import fields
from typing import Callable

import numba as nb
import numpy as np
import pandas as pd
import scipy.sparse as sp

from jamflow.analysis.fits import PowerLawFit
from jamflow.core.geometry import Box, _pair_separations, separations
from jamflow.core.keys import member
from jamflow.engine.packing import isotropic_packing
from jamflow.engine.pair_selection import _select
from jamflow.engine.protocols import sample_flow, shear_to_jam
from jamflow.engine.simulation import EngineConfig, Simulation, warm_sparse_solves
from jamflow.engine.step_kernels import collision_time, row_norms
from jamflow.linalg.factor import SPDFactor

ENGINE_DEFAULTS = {f.name: getattr(EngineConfig(), f.name) for f in fields(EngineConfig)}
FLOW_OBSERVABLES = ("p", "mu", "z_all")
JAM_OBSERVABLES = ("jam_strain", "mu_star")


def warm_engine() -> None:
    """Load / compile every numba kernel with a tiny run, so no timing below includes it."""
    x, radii, box, _ = isotropic_packing(2, 16, 0.7, 1)
    sample_flow(Simulation(x, radii, box), strain=0.01, transient=0.0, sample_every=0.01)
    x, radii, box, _ = isotropic_packing(3, 64, 0.5, 1)
    sample_flow(Simulation(x, radii, box), strain=0.01, transient=0.0, sample_every=0.01)
    warm_sparse_solves()


def start(dim: int, n: int, phi: float, seed: int, engine: dict | None = None) -> Simulation:
    """A Simulation from the isotropic start of (dim, n, phi, seed) with EngineConfig(**engine)."""
    x, radii, box, _ = isotropic_packing(dim, n, phi, seed)
    return Simulation(x, radii, box, EngineConfig(**(engine or {})))


# ----------------------------------------------------------------------------- 1. accuracy

def flow_observables(dim: int, n: int, phi: float, seed: int, engine: dict, transient: float, window: float,
                     samples: int) -> dict:
    """Means over ``samples`` + 1 snapshots of the flow in strain [transient, transient + window].

    p: dimensionless pressure; mu = sigma / p; z_all = 2 Nc / N with Nc the
    force-carrying contacts of all particles (at small N the rattler-free z is
    often 0: no backbone). cpu: CPU seconds of the run (start excluded).
    """
    sim = start(dim, n, phi, seed, engine)
    t0 = time.process_time()
    snaps, attrs, _ = sample_flow(sim, strain=window, transient=transient, sample_every=window / samples)
    cpu = time.process_time() - t0
    return {"p": float(np.mean([s.attrs["p"] for s in snaps])),
            "mu": float(np.nanmean([s.attrs["mu"] for s in snaps])),
            "z_all": float(np.mean([2.0 * len(s.forces) / n for s in snaps])),
            "n_samples": len(snaps), "jammed": bool(attrs["jammed"]),
            "cpu": cpu, "events": sim.events, "steps": sim.steps}


def jam_observables(dim: int, n: int, phi: float, seed: int, engine: dict, max_strain: float) -> dict:
    """Jamming strain and mu* of a shear-to-jam run (NaN when it does not jam by max_strain)."""
    sim = start(dim, n, phi, seed, engine)
    t0 = time.process_time()
    _, attrs, _ = shear_to_jam(sim, 0.0, max_strain)
    cpu = time.process_time() - t0
    return {"jam_strain": float(attrs["jam_strain"]), "mu_star": float(attrs.get("mu_star", np.nan)),
            "cpu": cpu, "events": sim.events, "steps": sim.steps}


def min_cpu_of_repeats(measure: Callable[[], dict], repeats: int) -> dict:
    """``measure()`` run ``repeats`` times: its first result with cpu = the smallest CPU time,
    cpu_max = the largest, and deterministic = every repeat gave the same observables."""
    runs = [measure() for _ in range(max(1, repeats))]
    out = dict(runs[0])
    same = lambda a, b: all(a[k] == b[k] or (a[k] != a[k] and b[k] != b[k]) for k in a if k != "cpu")  # noqa: E731
    out.update(cpu=min(r["cpu"] for r in runs), cpu_max=max(r["cpu"] for r in runs),
               repeats=len(runs), deterministic=all(same(runs[0], r) for r in runs[1:]))
    return out


def relative_errors(runs: pd.DataFrame, observables, reference: pd.Series) -> pd.DataFrame:
    """err_<obs> = |obs - obs_ref| / |obs_ref| per row, the reference taken from the
    row of the same (sweep, seed) where ``reference`` is True. Exactly 0 on the
    reference rows; NaN where either value is NaN (e.g. a run that did not jam)."""
    out = runs.copy()
    ref = runs[reference].set_index(["sweep", "seed"])
    idx = pd.MultiIndex.from_frame(runs[["sweep", "seed"]])
    for obs in observables:
        base = ref[obs].reindex(idx).to_numpy()
        with np.errstate(invalid="ignore", divide="ignore"):
            out[f"err_{obs}"] = np.abs(runs[obs].to_numpy() - base) / np.abs(base)
    return out


def sweep_settings(sweeps: dict) -> list[tuple[str, float, bool]]:
    """[(EngineConfig field, value, is_reference)] of every sweep; the reference
    (finest setting) is the smallest value of each sweep."""
    rows = []
    for name, values in sweeps.items():
        if name not in ENGINE_DEFAULTS:
            raise ValueError(f"accuracy sweep over unknown engine setting {name!r}")
        finest = min(values)
        rows += [(name, float(v), float(v) == finest) for v in sorted(values, reverse=True)]
    return rows


def accuracy_runs(case: dict, sweeps: dict, kind: str, repeats: int = 1, log=print) -> pd.DataFrame:
    """One row per (sweep, value, seed): observables, CPU seconds (min of repeats), errors.

    case: {dim, n, phi, seeds, and transient, window, samples (kind 'flow') or
    max_strain (kind 'jam')}; sweeps: {EngineConfig field: [values]}; every other
    setting stays at its default.
    """
    rows = []
    for name, value, is_ref in sweep_settings(sweeps):
        for seed in case["seeds"]:
            if kind == "flow":
                measure = lambda: flow_observables(case["dim"], case["n"], case["phi"], seed, {name: value},  # noqa: E731,B023 (called in this iteration)
                                                   case["transient"], case["window"], case["samples"])
            else:
                measure = lambda: jam_observables(case["dim"], case["n"], case["phi"], seed, {name: value},  # noqa: E731,B023
                                                  case["max_strain"])
            row = {"kind": kind, "sweep": name, "value": value, "seed": int(seed), "reference": is_ref,
                   "default": math.isclose(value, ENGINE_DEFAULTS[name])} | min_cpu_of_repeats(measure, repeats)
            rows.append(row)
            log(f"{kind} {name}={value:g} seed {seed}: cpu {row['cpu']:.2f} s")
    df = pd.DataFrame(rows)
    return relative_errors(df, FLOW_OBSERVABLES if kind == "flow" else JAM_OBSERVABLES, df.reference)


def accuracy_summary(runs: pd.DataFrame) -> pd.DataFrame:
    """Per (kind, sweep, value): the largest (max_err_*) and median (med_err_*) relative
    error over seeds of each observable, CPU seconds summed over seeds (each the min of
    its repeats), events summed."""
    err_cols = [c for c in runs.columns if c.startswith("err_")]
    agg = {f"max_{c}": (c, lambda s: float(np.nanmax(s)) if s.notna().any() else float("nan")) for c in err_cols}
    agg |= {f"med_{c}": (c, lambda s: float(np.nanmedian(s)) if s.notna().any() else float("nan")) for c in err_cols}
    agg |= {"cpu_s": ("cpu", "sum"), "events": ("events", "sum"), "seeds": ("seed", "count"),
            "default": ("default", "first"), "reference": ("reference", "first"),
            "deterministic": ("deterministic", "all")}
    return runs.groupby(["kind", "sweep", "value"], sort=False).agg(**agg).reset_index()


# ----------------------------------------------------------------------------- windows, 2. solver

WINDOW_STEPS = 50
"""Steps per Simulation.advance call of a warm-up or timed window, as the protocols ask
(their record interval): the windows of compiled steps are what a run pays for."""


def warm_up(sim: Simulation, strain: float, max_seconds: float = math.inf) -> dict:
    """Shear ``sim`` (untimed) to ``strain``, or until ``max_seconds`` of wall time:
    {strain reached, seconds, cut (the cap stopped it)}. A shear jam raises RuntimeError."""
    t0 = time.perf_counter()
    while sim.strain < strain and time.perf_counter() - t0 < max_seconds:
        if sim.advance(strain, strain, WINDOW_STEPS).jammed:
            raise RuntimeError(f"shear-jammed during the warm-up at strain {sim.strain:.4g}")
    return {"strain": sim.strain, "seconds": time.perf_counter() - t0, "cut": sim.strain < strain}


def timed_window(sim: Simulation, strain: float, min_events: int = 0, max_seconds: float = math.inf) -> dict:
    """Time a window of at least ``strain`` and at least ``min_events`` collision events
    from the current state (in runs of up to WINDOW_STEPS steps, so the events may exceed
    min_events by a few), cut at ``max_seconds`` of wall time. Returns strain done,
    events, steps, wall and CPU seconds, the engine's solve / search seconds of the
    window, whether it shear-jammed and whether the cap cut it."""
    s0, e0, n0, solve0, search0 = sim.strain, sim.events, sim.steps, sim.time_solve, sim.time_search
    w0, c0 = time.perf_counter(), time.process_time()
    jammed = False
    while (sim.strain < s0 + strain or sim.events - e0 < min_events) and time.perf_counter() - w0 < max_seconds:
        limit = s0 + strain if sim.strain < s0 + strain else math.inf
        if sim.advance(limit, limit, WINDOW_STEPS).jammed:
            jammed = True
            break
    return {"strain": sim.strain - s0, "events": sim.events - e0, "steps": sim.steps - n0,
            "wall": time.perf_counter() - w0, "cpu": time.process_time() - c0,
            "solve": sim.time_solve - solve0, "search": sim.time_search - search0, "jammed": jammed,
            "cut": sim.strain < s0 + strain or sim.events - e0 < min_events}


def max_position_difference(a: Simulation, b: Simulation) -> float:
    """Largest minimum-image distance [d] between the same particle in two simulations
    at the same strain (NaN if the strains differ)."""
    if a.strain != b.strain:
        return float("nan")
    n = a.n
    pairs = np.c_[np.arange(n), np.arange(n) + n]
    dr = separations(np.vstack([a.x, b.x]), pairs, a.box)
    return float(np.linalg.norm(dr, axis=1).max())


def solver_run(dim: int, n: int, phi: float, seed: int, reuse: bool, warmup: float, strain: float,
               repeats: int = 1) -> tuple[Simulation, dict]:
    """The window [warmup, warmup + strain] with EngineConfig(reuse_factor=reuse), run
    ``repeats`` times: the last Simulation and its window record with the smallest
    wall and CPU time of the repeats (timings of this machine vary up to 2x)."""
    best = None
    for _ in range(max(1, repeats)):
        sim = start(dim, n, phi, seed, {"reuse_factor": reuse})
        warm_up(sim, warmup)
        rec = timed_window(sim, strain)
        if best is None:
            best = rec
        else:
            best = best | {k: min(best[k], rec[k]) for k in ("wall", "cpu", "solve", "search")}
    return sim, best


def solver_comparison(dim: int, n: int, phi: float, seed: int, warmup: float, strain: float,
                      repeats: int = 1) -> dict:
    """Fresh factorisation per solve against the factor cache on one seed and window:
    events of each, max position difference [d] at the end, CPU ms per event of
    each (min of repeats) and the speed-up fresh / reuse."""
    fresh, rf = solver_run(dim, n, phi, seed, False, warmup, strain, repeats)
    reuse, rr = solver_run(dim, n, phi, seed, True, warmup, strain, repeats)
    return {"dim": dim, "n": n, "phi": phi, "seed": seed, "warmup": warmup, "strain": rr["strain"],
            "events_fresh": rf["events"], "events_reuse": rr["events"],
            "max_dx": max_position_difference(fresh, reuse),
            "cpu_fresh_s": rf["cpu"], "cpu_reuse_s": rr["cpu"],
            "ms_per_event_fresh": 1e3 * rf["cpu"] / max(rf["events"], 1),
            "ms_per_event_reuse": 1e3 * rr["cpu"] / max(rr["events"], 1),
            "speedup": rf["cpu"] / rr["cpu"] if rr["cpu"] > 0 else float("nan"), "repeats": repeats}


def saved_state_simulation(path: str) -> Simulation:
    """A Simulation (default EngineConfig) resumed from a saved engine state: an
    npz with x, radii, lengths, strain, active (the last active contact keys) and
    pending (the key of the pair that had just collided), as in tests/data."""
    d = np.load(path)
    sim = Simulation(d["x"], d["radii"], Box(d["lengths"], float(d["strain"])), EngineConfig())
    sim.active_keys, sim.pending_key = d["active"], int(d["pending"])
    return sim


def saved_state_operator(path: str, steps: int = 10) -> "sp.csc_matrix":
    """N on the reference set of the factor cache after ``steps`` steps from a
    saved engine state (see saved_state_simulation): the matrix the cache
    factorises there (sparse, SPD)."""
    sim = saved_state_simulation(path)
    for _ in range(steps):
        sim.step()
    if sim.cache.factor is None or sim.cache.factor.dense:
        raise ValueError(f"{path}: the factor cache holds no sparse factor after {steps} steps")
    return sim.cache.factor.matrix


def min_cpu_ms(run: Callable[[], object], repeats: int) -> tuple[float, object]:
    """(smallest CPU time of ``repeats`` calls of run in ms, what the last call returned)."""
    best, out = math.inf, None
    for _ in range(max(1, repeats)):
        t0 = time.process_time()
        out = run()
        best = min(best, time.process_time() - t0)
    return 1e3 * best, out


def event_cost_floor(path: str, window: float, repeats: int = 20, seed: int = 0) -> dict:
    """What the linear algebra of one event costs at least, on a saved engine
    state (see saved_state_simulation): counts per event over a flow window of
    strain ``window`` (after 10 steps) of the factor cache's work (CG iterations,
    each one factor solve and one product with the matrix; row additions and
    deletions; factorisations), times the CPU ms of those kernels alone (min of
    ``repeats``) on the cache's last factor. ``floor_ms`` is their sum: the time
    per event that the run would take if nothing else cost anything, against
    ``ms_per_event`` measured (CPU). Not counted (so the floor is a lower bound):
    iterations of CG solves that failed, factorisations that were not stored (a
    tiny pivot, the one comparison of orderings, exact solves once an active set
    cycles), and the products with N outside CG."""
    sim = saved_state_simulation(path)
    for _ in range(10):
        sim.step()
    cache = sim.cache
    counters = ("pcg_iterations", "n_pcg", "n_rowadd", "n_rowdel", "n_factor")
    before = {c: getattr(cache, c) for c in counters}
    passes0 = sim.projection_passes
    timed = timed_window(sim, window)
    events = timed["events"]
    if events == 0 or cache.factor is None or cache.factor.dense:
        raise ValueError(f"{path}: no event, or no sparse factor, in a window of strain {window}")
    per_event = {c: (getattr(cache, c) - before[c]) / events for c in counters}
    fac = cache.factor
    csc = sp.csc_matrix(fac.matrix)
    rhs = np.random.default_rng(seed).normal(size=csc.shape[0])
    a = csc.shape[0] // 2  # a contact of the factored set: deleted and added back, the factor is unchanged
    rows, vals = csc.indices[csc.indptr[a]:csc.indptr[a + 1]], csc.data[csc.indptr[a]:csc.indptr[a + 1]]

    def row_change():
        fac.slots.rowdel(a)
        fac.slots.rowadd(a, rows, vals)

    kernels = {"solve": min_cpu_ms(lambda: fac.solve(rhs), repeats)[0],
               "matvec": min_cpu_ms(lambda: csc @ rhs, repeats)[0],
               "row_change": min_cpu_ms(row_change, repeats)[0] / 2,
               "factor": min_cpu_ms(lambda: SPDFactor(csc, fac.order, fac.spare), max(1, repeats // 4))[0]}
    kernels.update(geometry_costs(sim, repeats))
    steps_per_event = timed["steps"] / events
    passes_per_event = (sim.projection_passes - passes0) / events
    parts = {"cg": per_event["pcg_iterations"] * (kernels["solve"] + kernels["matvec"]),
             "row_changes": (per_event["n_rowadd"] + per_event["n_rowdel"]) * kernels["row_change"],
             "factorisations": per_event["n_factor"] * kernels["factor"],
             "separations": (steps_per_event + passes_per_event) * kernels["separations"],
             "selections": (steps_per_event + passes_per_event) * kernels["selection"],
             "collision_search": steps_per_event * kernels["collision_search"]}
    return {"events": events, "rows": csc.shape[0], "fill": fac.fill, "method": fac.method,
            "steps_per_event": steps_per_event, "projection_passes_per_event": passes_per_event,
            **{f"{c}_per_event": v for c, v in per_event.items()},
            **{f"ms_{k}": v for k, v in kernels.items()},
            **{f"ms_{k}_per_event": v for k, v in parts.items()},
            "floor_ms": sum(parts.values()), "ms_per_event": 1e3 * timed["cpu"] / events}


@nb.njit(cache=True)
def _repeat_geometry(kind, repeats, x, nbr, lengths, offset, sigma, nbr_keys, held, hold_tol, pending, gap_tol,
                     rate, vel, closed, t_max):
    """CPU-bound loop for geometry_costs: ``repeats`` calls of one kernel from compiled code
    (kind 0: separations and norms; 1: the selection; 2: the collision search)."""
    r_all = _pair_separations(x, nbr, lengths, offset)
    dist = row_norms(r_all)
    total = 0.0
    for _ in range(repeats):
        if kind == 0:
            total += row_norms(_pair_separations(x, nbr, lengths, offset))[0]
        elif kind == 1:
            total += _select(r_all, dist, sigma, nbr, nbr_keys, held, hold_tol, pending, gap_tol, rate)[10]
        else:
            total += collision_time(r_all, vel, nbr, sigma, closed, t_max, rate)[0]
    return total


def geometry_costs(sim: Simulation, repeats: int, calls: int = 50) -> dict:
    """CPU ms of one call of each geometric kernel of a step, on ``sim``'s current state (after
    a step), called from compiled code as the step calls them: ``separations``, the
    separations and norms of every neighbour pair (a step in a window makes one per
    projection check, passes + 1, and starts from the last); ``selection``, the closed set
    and its geometry (one per force solve and per projection pass); ``collision_search``,
    the earliest collision along the last velocities (one per step). Min over ``repeats``
    runs of ``calls`` calls each."""
    last, cfg = sim.last, sim.config
    args = (sim.x, sim.nbr, sim.lengths, sim.box_at(sim.strain).le_offset, sim.nbr_sigma, sim.nbr_keys,
            member(sim.nbr_keys, sim.active_keys), cfg.hold_tol, sim.pending_key, cfg.gap_tol,
            float(cfg.shear_rate), last.velocities, last.closed, cfg.max_strain_step)
    out = {}
    for kind, name in enumerate(("separations", "selection", "collision_search")):
        _repeat_geometry(kind, 1, *args)
        out[name] = min_cpu_ms(lambda kind=kind: _repeat_geometry(kind, calls, *args), repeats)[0] / calls
    return out


# ----------------------------------------------------------------------------- 4. scaling

def scaling_point(dim: int, n: int, phi: float, seed: int, warmup: float, strain: float, min_events: int,
                  windows: int = 1, max_seconds: float = math.inf, warmup_max_seconds: float = math.inf) -> dict:
    """Cost of flow at (dim, n, phi) after a warm-up to strain ``warmup``: ``windows``
    consecutive timed windows (``timed_window``), ``max_seconds`` of wall time shared
    by all windows, ``warmup_max_seconds`` for the warm-up.

    Time per event (wall and CPU, ms) is the smallest over the windows (machine
    noise); events per unit strain pools all windows (physics); s_per_strain =
    ms_per_event_cpu x events_per_strain / 1000 (CPU s per unit strain).
    """
    t0 = time.perf_counter()
    sim = start(dim, n, phi, seed)
    start_s = time.perf_counter() - t0
    warm = warm_up(sim, warmup, warmup_max_seconds)
    recs = []
    spent = 0.0
    while len(recs) < windows and spent < max_seconds and not (recs and recs[-1]["jammed"]):
        recs.append(timed_window(sim, strain, min_events, max_seconds - spent))
        spent += recs[-1]["wall"]
    done = [r for r in recs if r["events"] > 0]
    total = {k: sum(r[k] for r in recs) for k in ("strain", "events", "steps", "wall", "cpu", "solve", "search")}
    ev_per_strain = total["events"] / total["strain"] if total["strain"] > 0 else float("nan")
    ms_cpu = min(1e3 * r["cpu"] / r["events"] for r in done) if done else float("nan")
    ms_wall = min(1e3 * r["wall"] / r["events"] for r in done) if done else float("nan")
    share = lambda k: total[k] / total["wall"] if total["wall"] > 0 else float("nan")  # noqa: E731
    return {"dim": dim, "n": n, "phi": phi, "seed": seed, "warmup": warm["strain"], "warmup_cut": warm["cut"],
            "windows": len(recs), "strain": total["strain"], "events": total["events"], "steps": total["steps"],
            "events_per_strain": ev_per_strain, "ms_per_event_cpu": ms_cpu, "ms_per_event_wall": ms_wall,
            "s_per_strain": ms_cpu * ev_per_strain / 1e3, "solve_share": share("solve"),
            "search_share": share("search"), "start_s": start_s, "warmup_s": warm["seconds"],
            "window_s": total["wall"], "window_cut": any(r["cut"] for r in recs),
            "jammed": any(r["jammed"] for r in recs)}


def growth_exponents(table: pd.DataFrame, metrics=("s_per_strain", "ms_per_event_cpu", "events_per_strain"),
                     ci: float = 0.95) -> pd.DataFrame:
    """Per dimension and metric: the exponent a of metric = c N^a, least squares in
    log-log over the sizes (columns dim, n, metrics); CI: Student-t interval of the
    slope (NaN with fewer than 3 sizes)."""
    from scipy import stats

    rows = []
    for dim, g in table.groupby("dim"):
        for metric in metrics:
            ok = g[np.isfinite(g[metric]) & (g[metric] > 0)]
            if ok.n.nunique() < 2:
                continue
            fit = stats.linregress(np.log(ok.n.to_numpy(float)), np.log(ok[metric].to_numpy(float)))
            half = (stats.t.ppf(0.5 + ci / 2, len(ok) - 2) * fit.stderr) if len(ok) > 2 else float("nan")
            rows.append({"dim": int(dim), "metric": metric, "exponent": float(fit.slope),
                         "prefactor": float(np.exp(fit.intercept)), "ci_low": float(fit.slope - half),
                         "ci_high": float(fit.slope + half), "n_lo": int(ok.n.min()), "n_hi": int(ok.n.max()),
                         "sizes": int(len(ok))})
    return pd.DataFrame(rows, columns=["dim", "metric", "exponent", "prefactor", "ci_low", "ci_high", "n_lo", "n_hi",
                                       "sizes"])


# ----------------------------------------------------------------------------- 3. statistics

def size_grid(n_total: int, n_min: int = 3, n_sizes: int = 6) -> list[int]:
    """Up to ``n_sizes`` distinct subsample sizes, geometric from n_min to n_total (included)."""
    if n_total < n_min:
        return []
    return sorted({int(round(v)) for v in np.geomspace(n_min, n_total, n_sizes)})


def subsample_fits(labels, fit: Callable[[list], dict], sizes, subsets: int, seed: int = 0) -> pd.DataFrame:
    """Fit ``subsets`` random subsets (without replacement) of each size in ``sizes``.

    labels: the independent units (jammed states or flow runs). fit(subset) ->
    {quantity: PowerLawFit}. Only one subset at size len(labels) (the full set).
    Rows: quantity, n, subset, exponent, ci_low, ci_high, width = ci_high - ci_low.
    A fit that fails (too few points in a window) is left out.
    """
    labels = list(labels)
    rng = np.random.default_rng(seed)
    rows = []
    for n in sizes:
        for k in range(1 if n >= len(labels) else subsets):
            pick = list(rng.choice(len(labels), size=n, replace=False))
            try:
                res = fit([labels[i] for i in pick])
            except (ValueError, RuntimeError):
                continue
            for quantity, f in res.items():
                if isinstance(f, PowerLawFit):
                    rows.append({"quantity": quantity, "n": n, "subset": k, "exponent": f.exponent,
                                 "ci_low": f.ci_low, "ci_high": f.ci_high, "width": f.ci_high - f.ci_low})
    return pd.DataFrame(rows, columns=["quantity", "n", "subset", "exponent", "ci_low", "ci_high", "width"])


def ci_width_table(fits: pd.DataFrame) -> pd.DataFrame:
    """Per (quantity, n): median, 25 % and 75 % quantiles of the CI width over subsets,
    spread (sd) of the exponent over subsets, number of subsets fitted."""
    fits = fits.astype({"n": int, "exponent": float, "width": float})
    ok = fits[np.isfinite(fits.width)]
    g = ok.groupby(["quantity", "n"])
    out = g.width.agg(width_median="median", width_q25=lambda s: s.quantile(0.25),
                      width_q75=lambda s: s.quantile(0.75), subsets="count")
    out["exponent_mean"] = g.exponent.mean()
    out["exponent_sd"] = g.exponent.std(ddof=1)
    return out.reset_index()


def precision_extrapolation(widths: pd.DataFrame, targets=(0.1, 0.05), n_ref: int = 300) -> pd.DataFrame:
    """Per quantity: width ~ c n^-1/2 fitted to the median widths (c = geometric mean of
    width * sqrt(n)), the width predicted at n_ref states and the states needed for each
    target width, n = (c / target)^2; next to them the free log-log fit width = A n^s
    (NaN with fewer than 2 sizes) and its extrapolations (``*_free``). A free slope
    shallower than -1/2 means the n^-1/2 extrapolation is optimistic."""
    rows = []
    for quantity, g in widths.groupby("quantity"):
        g = g[np.isfinite(g.width_median) & (g.width_median > 0)]
        if g.empty:
            continue
        n, w = g.n.to_numpy(float), g.width_median.to_numpy(float)
        c = float(np.exp(np.mean(np.log(w) + 0.5 * np.log(n))))
        slope, log_a = np.polyfit(np.log(n), np.log(w), 1) if np.unique(n).size >= 2 else (np.nan, np.nan)
        row = {"quantity": quantity, "n_max": int(n.max()), "width_at_n_max": float(w[np.argmax(n)]),
               "c_sqrt_n": c, f"width_at_{n_ref}": c / math.sqrt(n_ref)}
        row |= {f"n_for_width_{t:g}": int(math.ceil((c / t) ** 2)) for t in targets}
        row |= {"free_slope": float(slope), f"width_at_{n_ref}_free": float(np.exp(log_a) * n_ref**slope)}
        for t in targets:
            log_n = (math.log(t) - log_a) / slope if np.isfinite(slope) and slope < 0 else float("nan")
            row[f"n_for_width_{t:g}_free"] = float(math.ceil(math.exp(min(log_n, 700.0)))) if log_n == log_n \
                else float("nan")
        rows.append(row)
    return pd.DataFrame(rows)


def state_fitter(table: pd.DataFrame, cfg: dict, which: str) -> Callable[[list], dict]:
    """fit(subset of 'state' labels) -> {'<which>: <scaling>': PowerLawFit}, computed by
    ``aggregate.scaling`` exactly as for Table 1 (which: 'constructed' or 'flow')."""
    from jamflow.analysis.table1 import scaling

    def fit(subset):
        sub = table[table.state.isin(subset)]
        res = scaling(sub, pd.DataFrame(), cfg) if which == "constructed" else scaling(pd.DataFrame(), sub, cfg)
        return {f"{which}: {k}": v for k, v in res[which].items() if isinstance(v, PowerLawFit)}
    return fit


def theta_fitter(samples: dict, window, n_boot: int, name: str) -> Callable[[list], dict]:
    """fit(subset of state labels) -> {name: theta fit} (``forces.tail_fit``); samples:
    {label: f0~ / <f0~> over the non-rattler contacts of that jammed state}."""
    from jamflow.analysis.forces import tail_fit

    return lambda subset: {name: tail_fit([samples[k] for k in subset], window, n_boot=n_boot)[0]}


def table1_sources(constructed: pd.DataFrame, flow: pd.DataFrame, jammed: dict, cfg: dict) -> dict:
    """{source: (labels, fit)} for ``subsample_fits``: the constructed-configuration fits
    over jammed states, theta per dimension over jammed states (jammed: {dim: {label:
    f0~/<f0~>}}), the flow fits over flow runs. cfg: the scene (fit windows, n_boot)."""
    n_boot = cfg["fits"]["n_boot"]
    theta_window = tuple(cfg["fits"].get("theta_window") or (1e-3, 0.3))
    out = {}
    for name, table in (("constructed", constructed), ("flow", flow)):
        if not table.empty and "state" in table:
            out[name] = (sorted(table.state.unique()), state_fitter(table, cfg, name))
    for dim, samples in sorted(jammed.items()):
        if samples:
            out[f"theta D{dim}"] = (sorted(samples), theta_fitter(samples, theta_window, n_boot, f"theta D{dim}"))
    return out
