"""A plan before a spend: the jobs of a scene, per stage, with their estimated CPU hours and
memory, from the measured costs in ``config/costs.yaml`` (``jamflow plan --scene NAME``).

A run's CPU time is (strain it covers) x (events per unit strain) x (CPU ms per event) at its
(D, N, phi); a shear-jam job holds shear_jam.runs_per_job runs and one process start, and so do
its prune and spectra jobs (only for the dimensions in prune.dims). Shear-jam runs are counted
to their max_strain, an upper bound (a run that jams stops earlier); flow runs cover transient +
strain exactly. Where a (D, N) is not measured, the nearest measured N of that D at the nearest
phi is scaled by the measured growth exponents; phi is never extrapolated, only taken from the
nearest measured point, and every row says which point it used. The analyses cost a process
start plus their measured seconds per state, per spectrum or per snapshot, interpolated in log N
between measured sizes. Memory per job:
a measured baseline (interpreter, libraries and compiled kernels: 290-380 MB) plus twice the
snapshots a flow run holds (the list and the file's in-memory image), N (32 D + 8) bytes each.
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd

from jamflow.pipeline.scenes import (
    ConfigError,
    ensemble_name,
    flow_runs,
    jam_batches,
    read_yaml,
    seed_list,
    shear_jam_runs,
)

BASE_MEMORY_MB = 400
"""Baseline resident memory of a run or analysis job [MB] (measured 288-378 MB)."""


def snapshot_bytes(dim: int, n: int) -> int:
    """Bytes of one flow snapshot: positions and radii, ~D N contacts with pairs and forces."""
    return n * (32 * dim + 8)


def load_costs(path) -> dict:
    """The measured costs (config/costs.yaml); ConfigError (one line) when a section is missing."""
    costs = read_yaml(path, "the costs file")
    for key in ("runs", "scaling", "analyses", "process_start_s"):
        if key not in costs:
            raise ConfigError(f"{path}: costs file without {key!r}")
    return costs


def run_cost(costs: dict, dim: int, n: int, phi: float, engine: dict | None = None) -> tuple[float, float, str]:
    """(events per unit strain, CPU ms per event, basis) at (dim, n, phi): the measured point
    of that D nearest in log N, then in phi, scaled in N by the measured exponents. With the
    stepped engine (``engine``: a scene's engine section), the events are event-equivalents and
    the ms per event are divided by the measured stepped_ratio nearest in log N, then phi, then step."""
    events, ms, basis = _exact_cost(costs, dim, n, phi)
    if (engine or {}).get("engine") != "stepped":
        return events, ms, basis
    from jamflow.engine.settings import STRAIN_STEP

    step = engine.get("strain_step", STRAIN_STEP)
    points = [p for p in costs.get("stepped", []) if p["dim"] == dim]
    if not points:
        raise ConfigError(f"costs: no measured stepped-engine ratio in D = {dim}")
    best = min(points, key=lambda p: (abs(math.log(n / p["n"])), abs(phi - p["phi"]),
                                      abs(math.log(step / p["strain_step"]))))
    return events, ms / best["cost_ratio"], (f"{basis}; stepped {step:g}: exact / {best['cost_ratio']:.2g} "
                                             f"(D{dim} N{best['n']} phi {best['phi']} step {best['strain_step']:g})")


def _exact_cost(costs: dict, dim: int, n: int, phi: float) -> tuple[float, float, str]:
    """run_cost of the exact engine."""
    points = [p for p in costs["runs"] if p["dim"] == dim]
    if not points:
        raise ConfigError(f"costs: no measured run in D = {dim}")
    best = min(points, key=lambda p: (abs(math.log(n / p["n"])), abs(phi - p["phi"])))
    ratio = n / best["n"]
    exps = costs["scaling"][dim]
    events = best["events_per_strain"] * ratio ** exps["events_exponent"]
    ms = best["ms_per_event"] * ratio ** exps["ms_exponent"]
    basis = f"D{dim} N{best['n']} phi {best['phi']}"
    if ratio != 1:
        basis += f", scaled to N{n}"
    if phi != best["phi"]:
        basis += f" (phi {phi} not measured)"
    return events, ms, basis


def analysis_seconds(costs: dict, n: int, key: str) -> float:
    """Seconds of one unit of an analysis (``key``: prune_s, spectra_s, snapshot_s) at N,
    a power law in N through the two measured sizes nearest to it."""
    table = sorted(costs["analyses"], key=lambda a: a["n"])
    if len(table) == 1:
        return float(table[0][key])
    lo, hi = (table[0], table[1]) if n <= table[0]["n"] else next(
        ((a, b) for a, b in zip(table, table[1:]) if n <= b["n"]), (table[-2], table[-1]))
    slope = math.log(hi[key] / lo[key]) / math.log(hi["n"] / lo["n"])
    return float(lo[key] * (n / lo["n"]) ** slope)


def plan(cfg: dict, costs: dict) -> pd.DataFrame:
    """One row per (stage, ensemble): jobs, strain and events per job, CPU hours per job and
    in all, memory per job [MB], and the cost basis. ``cfg`` is a validated scene."""
    rows = []
    start = float(costs["process_start_s"])
    sj = cfg["shear_jam"]
    batches = jam_batches(cfg)
    for ens in sj["ensembles"]:
        dim, n, phi = ens["dim"], ens["n"], ens["phi"]
        sizes = [len(b["seeds"]) for b in batches if b["ens"] == ensemble_name(dim, n, phi)]
        jobs, per_job = len(sizes), sum(sizes) / len(sizes)  # runs per job on average (the last job may be short)
        events, ms, basis = run_cost(costs, dim, n, phi, cfg.get("engine"))
        strain = sj["max_strain"]
        rows.append(_row("shear_jam (to max_strain)", dim, n, phi, jobs, per_job * strain, per_job * events * strain,
                         start + per_job * events * strain * ms / 1e3, BASE_MEMORY_MB, basis))
        if dim not in cfg["prune"].get("dims", (2, 3)):
            continue
        spectra = len(cfg["spectra"]["delta_z"])
        for stage, seconds in (("prune (every run jams)", analysis_seconds(costs, n, "prune_s")),
                               ("spectra_constructed", spectra * analysis_seconds(costs, n, "spectra_s"))):
            rows.append(_row(stage, dim, n, phi, jobs, math.nan, math.nan, start + per_job * seconds,
                             BASE_MEMORY_MB, "config/costs.yaml analyses"))
    fl = cfg["flow"]
    samples = int(round(fl["strain"] / fl["sample_every"])) + 1
    for ens in fl["ensembles"]:
        dim, n = ens["dim"], ens["n"]
        for phi in ens["phi"]:
            jobs = len(seed_list(ens["seeds"]))
            events, ms, basis = run_cost(costs, dim, n, phi, cfg.get("engine"))
            strain = fl["transient"] + fl["strain"]
            memory = BASE_MEMORY_MB + 2 * samples * snapshot_bytes(dim, n) / 1e6
            rows.append(_row("flow_run", dim, n, phi, jobs, strain, events * strain,
                             start + events * strain * ms / 1e3, memory, basis))
            per_snapshot = analysis_seconds(costs, n, "snapshot_s")
            rows.append(_row("flow_analysis", dim, n, phi, jobs, math.nan, math.nan, start + samples * per_snapshot,
                             memory, "config/costs.yaml analyses"))
            rows.append(_row("spectra_flow", dim, n, phi, jobs, math.nan, math.nan,
                             start + samples * (per_snapshot + analysis_seconds(costs, n, "spectra_s")), memory,
                             "config/costs.yaml analyses"))
    return pd.DataFrame(rows)


def _row(stage, dim, n, phi, jobs, strain, events, seconds, memory_mb, basis) -> dict:
    return {"stage": stage, "ensemble": f"D{dim} N{n} phi {phi}", "jobs": jobs, "strain_per_job": strain,
            "events_per_job": events, "cpu_h_per_job": seconds / 3600, "cpu_h": jobs * seconds / 3600,
            "mem_mb_per_job": int(np.ceil(memory_mb)), "basis": basis}


def summary_line(table: pd.DataFrame, cfg: dict) -> str:
    """'N jobs, X CPU h in all (Y CPU h in runs), on C cores ~ W h of wall time' for the scene."""
    runs = table[table.stage.str.startswith(("shear_jam", "flow_run"))]
    return (f"{int(table.jobs.sum())} jobs, {table.cpu_h.sum():.3g} CPU h in all ({runs.cpu_h.sum():.3g} CPU h in "
            f"{int(runs.jobs.sum())} run jobs: {len(shear_jam_runs(cfg))} shear-jam runs, {len(flow_runs(cfg))} flow); "
            f"longest job {table.cpu_h_per_job.max():.3g} CPU h, largest {table.mem_mb_per_job.max()} MB")
