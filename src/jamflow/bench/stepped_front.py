"""The run-time-versus-error front of the stepped engine (jamflow.engine.stepped) against the
exact one: CPU per unit strain, trajectory error and convergence order, flow statistics and
the jamming-strain distribution, each from the same starts. Units: d = 1, strain = time.

Every function runs the engines itself (one process, one core) and returns plain rows; the
script benchmarks/stepped_front.py prints them, ``jamflow bench front`` writes them.
"""
from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
from scipy import stats

from jamflow.core.errors import EngineError, LCPError
from jamflow.core.geometry import Box, max_overlap, separations
from jamflow.engine.packing import isotropic_packing
from jamflow.engine.protocols import sample_flow, shear_to_jam
from jamflow.engine.settings import EngineConfig
from jamflow.engine.stepped import simulation

REFERENCE_CAP = 3e-5
"""The exact engine's step caps (max_strain_step [strain], max_displacement [d]) in the reference
trajectory of ``trajectory_errors``: the exact engine moves at constant velocity between its
steps, so at its default caps (1e-2, 3e-3) its own trajectory is ~6e-6 d rms off after strain
0.01 (2D N = 32, measured at ead19e1)."""


def engine(step: float | None) -> EngineConfig:
    """EngineConfig of the exact engine (step None) or of the stepped one at strain_step ``step``."""
    return EngineConfig() if step is None else EngineConfig(engine="stepped", strain_step=step)


def rms_difference(a: np.ndarray, b: np.ndarray, box: Box) -> float:
    """rms over particles of the minimum-image distance between positions a and b (N, D) [d]."""
    n = a.shape[0]
    d = separations(np.concatenate([a, b]), np.stack([np.arange(n), np.arange(n) + n], 1), box)
    return float(np.sqrt((d ** 2).sum(1).mean()))


def shear_by(sim, strain: float):
    """``sim`` (a Simulation of either engine) sheared on by ``strain`` (0: unchanged), returned;
    EngineError when it shear-jams first (a jammed state does not move: the front measures flows)."""
    end = sim.strain + strain
    while sim.strain < end:
        if sim.advance(end, end, 10 ** 9).jammed:
            raise EngineError(f"shear-jammed at strain {sim.strain:.6f} before {end:g}: the front needs a flow "
                              "(lower phi or another seed)")
    return sim


def cost(dim: int, n: int, phi: float, seed: int, strain: float, step: float | None,
         transient: float = 0.0) -> dict:
    """CPU seconds of one engine (``engine(step)``) over [transient, transient + strain] of a run from
    the isotropic packing: cpu_per_strain [CPU s], events (the exact engine's collisions; the stepped
    one's exact stretches), steps, handovers, max_overlap [d]."""
    x, radii, box, _ = isotropic_packing(dim, n, phi, seed)
    sim = shear_by(simulation(x, radii, box, engine(step)), transient)
    events0, steps0, cpu = sim.events, sim.steps, time.process_time()
    shear_by(sim, strain)
    cpu = time.process_time() - cpu
    return {"dim": dim, "n": n, "phi": phi, "seed": seed, "step": step or 0.0, "strain": strain,
            "cpu_per_strain": cpu / strain, "events": sim.events - events0, "steps": sim.steps - steps0,
            "handovers": getattr(sim, "handovers", 0), "max_overlap": sim.max_overlap}


def trajectory_errors(dim: int, n: int, phi: float, seed: int, steps: list[float], strains: list[float],
                      transient: float = 0.1) -> list[dict]:
    """rms position difference [d] between the stepped engine at each of ``steps`` and the exact
    engine with caps REFERENCE_CAP, after each of ``strains`` from one flowing start (the exact
    engine's state after ``transient`` from the isotropic packing); also the exact engine at its
    default caps (step 0). Rows: step, strain, rms, exact_events."""
    x, radii, box, _ = isotropic_packing(dim, n, phi, seed)
    start = shear_by(simulation(x, radii, box, EngineConfig()), transient)
    x0, box0 = start.x, start.box
    reference = replace(EngineConfig(), max_strain_step=REFERENCE_CAP, max_displacement=REFERENCE_CAP)
    configs = [(0.0, EngineConfig())] + [(s, engine(s)) for s in steps]
    runs = {s: simulation(x0, radii, box0, c) for s, c in configs}
    ref = simulation(x0, radii, box0, reference)
    rows, done = [], 0.0
    for strain in sorted(strains):
        shear_by(ref, strain - done)
        for s, sim in runs.items():
            shear_by(sim, strain - done)
            rows.append({"dim": dim, "n": n, "phi": phi, "step": s, "strain": strain,
                         "rms": rms_difference(ref.x, sim.x, ref.box), "exact_events": ref.events})
        done = strain
    return rows


def convergence_order(rows: list[dict], strain: float) -> float:
    """Slope of log rms against log step over the stepped rows at ``strain`` (trajectory_errors)."""
    sel = [(r["step"], r["rms"]) for r in rows if r["strain"] == strain and r["step"] > 0]
    s, e = np.log(np.array(sel)).T
    return float(np.polyfit(s, e, 1)[0])


LOW_FORCE = 0.2
"""flow_statistics' f_low: the fraction of a sample's contact forces below this multiple of their mean."""
FLOW_KEYS = ("p", "mu", "z", "f_low")
"""The per-seed time averages of flow_statistics (f_low: the low tail of P(f / <f>), compared seed by
seed, as the pooled KS test cannot: the samples of one run are correlated)."""


def flow_statistics(dim: int, n: int, phi: float, seeds: list[int], step: float | None, transient: float,
                    strain: float, sample_every: float) -> dict:
    """Per-seed time averages of the sampled p, mu, z and f_low (FLOW_KEYS) over [transient,
    transient + strain] of ``engine(step)`` flows, and their mean and 95 % CI half-width over seeds
    (t distribution);
    f_over_mean: the pooled f / <f> of every sample (for a two-sample KS test of P(f)); max_overlap:
    the worst of the runs' and of every sample's (all pairs, geometry.max_overlap) [d]."""
    per_seed, pooled, worst = {key: [] for key in FLOW_KEYS}, [], 0.0
    for seed in seeds:
        x, radii, box, _ = isotropic_packing(dim, n, phi, seed)
        samples, attrs, _ = sample_flow(simulation(x, radii, box, engine(step)), strain, transient, sample_every)
        for key in ("p", "mu", "z"):
            per_seed[key].append(float(np.nanmean([s.attrs[key] for s in samples])))
        per_seed["f_low"].append(float(np.mean([(s.forces < LOW_FORCE * s.forces.mean()).mean()
                                                for s in samples if s.forces.size])))
        pooled.extend(np.concatenate([s.forces / s.forces.mean() for s in samples if s.forces.size]))
        worst = max(worst, attrs["max_overlap"], *(max_overlap(s.positions, s.radii, s.box) for s in samples))
    out = {"step": step or 0.0, "seeds": len(seeds), "max_overlap": worst, "f_over_mean": np.array(pooled)}
    for key, values in per_seed.items():
        v = np.array(values)
        out[key] = float(v.mean())
        out[f"{key}_ci"] = float(stats.t.ppf(0.975, v.size - 1) * v.std(ddof=1) / np.sqrt(v.size))
    return out


def jamming_statistics(dim: int, n: int, phi: float, seeds: list[int], step: float | None,
                       max_strain: float, log=None) -> dict:
    """Shear-to-jam runs of ``engine(step)``: jam strains (NaN: unjammed by max_strain), mu*, the
    pooled f0 / <f0> of the jammed states, how many are isostatic, their worst force balance, the
    worst overlap of every final state (all pairs, geometry.max_overlap), the runs that failed
    (EngineError, LCPError: 'seed s: why', left out of the rest) and the CPU seconds of the set."""
    jam, mu, f0, iso, balance, worst, failed, cpu = [], [], [], 0, 0.0, 0.0, [], time.process_time()
    for k, seed in enumerate(seeds):
        x, radii, box, _ = isotropic_packing(dim, n, phi, seed)
        try:
            state, attrs, _ = shear_to_jam(simulation(x, radii, box, engine(step)), 0.0, max_strain)
        except (EngineError, LCPError) as exc:  # a failed run, as the workflow records it
            failed.append(f"seed {seed}: {exc}")
            continue
        jam.append(attrs["jam_strain"])
        worst = max(worst, max_overlap(state.positions, state.radii, state.box))
        if attrs["jammed"]:
            mu.append(attrs["mu_star"])
            f0.extend(state.forces / state.forces.mean())
            iso += bool(attrs["isostatic"])
            balance = max(balance, attrs["force_balance"])
        if log and (k + 1) % 25 == 0:
            log(f"[front] step {step}: {k + 1}/{len(seeds)} runs")
    return {"step": step or 0.0, "jam_strain": np.array(jam), "mu_star": np.array(mu), "f0": np.array(f0),
            "isostatic": iso, "force_balance": balance, "max_overlap": worst, "failed": failed,
            "cpu": time.process_time() - cpu}


def compare_jamming(exact: dict, stepped: dict) -> dict:
    """Two-sample comparisons of jamming_statistics outputs: KS p-values of the jam strains (jammed
    runs), of mu* and of f0 / <f0>; jammed fractions; mean mu* of each."""
    def ks(key):
        a, b = exact[key], stepped[key]
        a, b = a[np.isfinite(a)], b[np.isfinite(b)]
        return float(stats.ks_2samp(a, b).pvalue) if a.size and b.size else float("nan")
    return {"ks_jam_strain": ks("jam_strain"), "ks_mu_star": ks("mu_star"), "ks_f0": ks("f0"),
            "jammed_exact": float(np.isfinite(exact["jam_strain"]).mean()),
            "jammed_stepped": float(np.isfinite(stepped["jam_strain"]).mean()),
            "mu_star_exact": _mean(exact["mu_star"]), "mu_star_stepped": _mean(stepped["mu_star"])}


def _mean(values: np.ndarray) -> float:
    return float(values.mean()) if values.size else float("nan")


PARTS = ("cost", "trajectory", "flow", "jamming")
"""The parts of the front (front_table)."""


def front_table(part: str, dim: int, ns: list[int], phi: float, steps: list[float], seeds: list[int],
                strain: float, transient: float, log=None):
    """One part of the front as a pandas DataFrame, exact engine (step 0) beside each stepped step:
    cost: ``cost`` per N (first seed), with cost_ratio = exact CPU / stepped CPU per unit strain;
    trajectory: ``trajectory_errors`` per N (first seed) after strain/10 and strain;
    flow: ``flow_statistics`` per N over ``seeds`` (samples every strain/10 after ``transient``),
    with inside = every mean of FLOW_KEYS within the 95 % CI of its difference from the exact
    engine's, and the KS p-value of the pooled P(f / <f>) against the exact engine's;
    jamming: ``jamming_statistics`` per N over ``seeds`` to max strain ``strain`` with
    ``compare_jamming`` against the exact engine. ValueError for an unknown part."""
    import pandas as pd

    if part not in PARTS:
        raise ValueError(f"bench front: part {part!r} is not one of {', '.join(PARTS)}")
    rows = []
    for n in ns:
        if part == "cost":
            runs = [cost(dim, n, phi, seeds[0], strain, s, transient) for s in [None, *steps]]
            rows += [r | {"cost_ratio": runs[0]["cpu_per_strain"] / r["cpu_per_strain"]} for r in runs]
        elif part == "trajectory":
            rows += trajectory_errors(dim, n, phi, seeds[0], steps, [strain / 10, strain], transient)
        elif part == "flow":
            runs = [flow_statistics(dim, n, phi, seeds, s, transient, strain, strain / 10) for s in [None, *steps]]
            rows += [_flow_row(dim, n, phi, runs[0], r) for r in runs]
        else:
            runs = [jamming_statistics(dim, n, phi, seeds, s, strain, log) for s in [None, *steps]]
            rows += [{"dim": dim, "n": n, "phi": phi, "step": r["step"], "runs": len(seeds), "cpu": r["cpu"],
                      "isostatic": r["isostatic"], "force_balance": r["force_balance"],
                      "max_overlap": r["max_overlap"], "failed": len(r["failed"])}
                     | compare_jamming(runs[0], r) for r in runs]
        if log:
            log(f"[front] {part}: N = {n} done")
    return pd.DataFrame(rows)


def _flow_row(dim: int, n: int, phi: float, exact: dict, run: dict) -> dict:
    """A flow_statistics run as a table row, judged against the exact engine's (``exact``)."""
    keys = FLOW_KEYS
    row = {"dim": dim, "n": n, "phi": phi, "step": run["step"], "seeds": run["seeds"],
           "max_overlap": run["max_overlap"]} | {k: run[k] for k in keys} | {f"{k}_ci": run[f"{k}_ci"] for k in keys}
    row["inside"] = all(abs(run[k] - exact[k]) <= np.hypot(exact[f"{k}_ci"], run[f"{k}_ci"]) for k in keys)
    row["ks_f"] = float(stats.ks_2samp(exact["f_over_mean"], run["f_over_mean"]).pvalue)
    return row


def front_markdown(part: str, table, meta: dict) -> str:
    """A part's table as Markdown, with the line that says what made it (commit, machine, load)."""
    head = (f"Front, part `{part}` (`jamflow bench front {part}`; commit {meta.get('git_commit', '?')}, "
            f"{meta.get('machine', '?')}, load average {meta.get('load', '?')}); step 0: the exact engine.\n\n")
    return head + table.to_markdown(index=False, floatfmt=".4g") + "\n"
