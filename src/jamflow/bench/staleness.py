"""How fast a factor of N goes stale as a flow moves, and what that bounds an event's cost at.

The engine keeps one factor of N = T^t T and preconditions a CG on the current N with it
(jamflow.linalg.factor). Contacts that join or leave are exact row changes, but every contact
normal turns at every event, so the factor's other rows describe the positions of the last
refactorisation. ``staleness_curve`` measures, event by event from a saved flow state, how far
N has moved from the N it factorised (on the contacts present at both events) and how many
CG iterations the force solve then needs. ``refresh_bound`` turns that into the least cost per
event of the force solves alone for each refresh interval: a factorisation every K events plus
the iterations in between. Nothing else an event does (the projection, the active-set changes,
the collision search) is counted, so the bound is below any engine that keeps this design.

Units: lengths in d, CPU times in ms (``time.process_time``). Only public engine API is used.
"""
from __future__ import annotations

import numpy as np
import pandas as pd
import scipy.sparse as sp

from jamflow.bench.measure import min_cpu_ms
from jamflow.core.keys import lookup
from jamflow.core.network import build_network
from jamflow.engine.simulation import Simulation
from jamflow.linalg.factor import SPDFactor
from jamflow.linalg.ordering import nested_dissection


def network_matrix(sim: Simulation, keys: np.ndarray) -> tuple[sp.csc_matrix, np.ndarray]:
    """(N (m, m) CSC, gamma (m,)) of the contacts ``keys`` (i N + j, ascending) at the
    simulation's current positions."""
    pairs = np.c_[keys // sim.n, keys % sim.n]
    net = build_network(sim.x, pairs, sim.box)
    return sp.csc_matrix(net.N()), net.gamma


def pcg_iterations(matrix: sp.csc_matrix, factor: SPDFactor, rhs: np.ndarray, x0: np.ndarray, rtol: float,
                   max_iter: int = 200) -> tuple[int, float, float]:
    """CG on ``matrix`` x = rhs preconditioned by ``factor`` from the multiple of x0 closest
    to the solution in the energy norm (as the engine's cache_solve starts), to 2-norm
    residual rtol |rhs|: (iterations, mean contraction of the residual per iteration, the
    start's residual relative to |rhs|). Iterations is max_iter + 1 when it does not converge."""
    target = rtol * np.linalg.norm(rhs)
    m0 = matrix @ x0
    curvature = x0 @ m0
    scale = (x0 @ rhs) / curvature if curvature > 0 else 0.0
    x, res = scale * x0, rhs - scale * m0
    r0 = np.linalg.norm(res)
    start = r0 / np.linalg.norm(rhs)
    if r0 <= target:
        return 0, 0.0, start
    z = factor.solve(res)
    p, rz = z.copy(), res @ z
    for it in range(1, max_iter + 1):
        q = matrix @ p
        alpha = rz / (p @ q)
        x += alpha * p
        res -= alpha * q
        rn = np.linalg.norm(res)
        if rn <= target:
            return it, (rn / r0) ** (1.0 / it), start
        z = factor.solve(res)
        rz, rz_old = res @ z, rz
        p = z + (rz / rz_old) * p
    return max_iter + 1, float("nan"), start


def _next_event(sim: Simulation, max_steps: int = 1000) -> None:
    """Step until one more collision event is made (ValueError after max_steps steps, or on a jam)."""
    e0 = sim.events
    for _ in range(max_steps):
        if sim.step().jammed:
            raise ValueError("the flow shear-jammed during the staleness window")
        if sim.events > e0:
            return
    raise ValueError(f"no collision event in {max_steps} steps")


def _restricted(matrix: sp.csc_matrix, keys: np.ndarray, sub: np.ndarray) -> sp.csc_matrix:
    """matrix (on ``keys``) restricted to the keys ``sub`` (a subset, ascending)."""
    pos = np.searchsorted(keys, sub)
    return sp.csc_matrix(matrix[pos][:, pos])


def staleness_curve(sim: Simulation, events: int, rtol: float = 1e-11) -> pd.DataFrame:
    """From the current state of ``sim`` (a flow), one row per event k = 1..events ahead: the
    contacts of the force solve present at event 0 as well (``common``), the relative drift
    |N_k - N_0|_F / |N_0|_F of N on them, and, with an exact factor of N_0 on them as
    preconditioner, the CG iterations of the solve N_k f = -gamma_k to relative residual
    ``rtol`` started cold (``cold_its``) and warm from event k-1's solution (``warm_its``, as
    the engine starts), the warm start's relative residual (``warm_res``) and the mean
    contraction per iteration (``rho``). Contacts are the active set the next force solve
    starts from (Simulation.active_keys). Moves ``sim`` on by ``events`` events."""
    keys0 = np.sort(sim.active_keys)
    n0, _ = network_matrix(sim, keys0)
    prev_keys, prev_f = keys0, np.zeros(keys0.size)  # no solution before event 1: its warm start is cold
    rows = []
    for k in range(1, events + 1):
        _next_event(sim)
        keys = np.intersect1d(keys0, sim.active_keys)
        nk, gamma = network_matrix(sim, keys)
        stale = _restricted(n0, keys0, keys)
        factor = SPDFactor(stale, nested_dissection(stale))
        rhs = -gamma
        exact = SPDFactor(nk, nested_dissection(nk)).solve(rhs)
        cold_its, rho, _ = pcg_iterations(nk, factor, rhs, np.zeros(keys.size), rtol)
        warm_its, _, warm_res = pcg_iterations(nk, factor, rhs, lookup(keys, prev_keys, prev_f), rtol)
        rows.append({"event": k, "common": keys.size, "of": keys0.size,
                     "drift": sp.linalg.norm(nk - stale) / sp.linalg.norm(stale),
                     "cold_its": cold_its, "warm_its": warm_its, "warm_res": warm_res, "rho": rho})
        prev_keys, prev_f = keys, exact
    return pd.DataFrame(rows)


def kernel_costs(sim: Simulation, repeats: int = 10) -> dict:
    """CPU ms, the least of ``repeats``, of one factorisation of N on the current active set
    (supernodal, nested-dissection order given: the ordering itself not counted), one solve
    with that factor and one product with N."""
    keys = np.sort(sim.active_keys)
    matrix, gamma = network_matrix(sim, keys)
    order = nested_dissection(matrix)
    factor_ms, factor = min_cpu_ms(lambda: SPDFactor(matrix, order), repeats)
    return {"contacts": keys.size, "factor_ms": factor_ms,
            "solve_ms": min_cpu_ms(lambda: factor.solve(gamma), repeats)[0],
            "product_ms": min_cpu_ms(lambda: matrix @ gamma, repeats)[0]}


def refresh_bound(curve: pd.DataFrame, costs: dict, intervals=(1, 2, 5, 10, 20, 40)) -> pd.DataFrame:
    """For a refactorisation every K events (K in ``intervals``, at most the curve's length):
    the CPU ms per event of the force solves alone, factor_ms / K + the mean iterations over
    the K events from one factorisation to the next (one solve on the event it is made, exact
    there, then warm_its of events 1..K-1) times (solve_ms + product_ms). A lower bound for the
    design: one force solve per event, nothing else counted."""
    per_iteration = costs["solve_ms"] + costs["product_ms"]
    rows = []
    for k in intervals:
        if k > len(curve):
            break
        its = (1.0 + float(curve["warm_its"].iloc[:k - 1].sum())) / k
        rows.append({"interval": k, "iterations_per_event": its,
                     "factor_ms_per_event": costs["factor_ms"] / k, "solve_ms_per_event": its * per_iteration,
                     "bound_ms": costs["factor_ms"] / k + its * per_iteration})
    return pd.DataFrame(rows)
