"""Workflow glue: run outcomes, aggregation tables, fits, Table 1 and summary.json.

Everything here reads per-run files written by the engine (``jamflow.core.state_file``) and
the analysis CLI (``jamflow.core.table_files``) and writes tables with a provenance
header (jamflow version, git commit, config hash, scene; seeds in summary.json).
The science (pruning, spectra, force statistics, fits) lives in ``prune``,
``spectra``, ``forces`` and ``fits``; this module only collects and calls it.

A run that could not even start (an isotropic packing the protocol cannot build)
leaves a marker file (HDF5, format ``jamflow-failed-run/1``) and an outcome
'failed', so that it is counted, never silently dropped.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import h5py
import numpy as np
import pandas as pd

from jamflow.analysis.jamming_strains import OUTCOMES
from jamflow.core.table_files import read_csv_meta
from jamflow.pipeline import scenes

FAILED_FORMAT = "jamflow-failed-run/1"


# ----------------------------------------------------------------------------- small I/O

def provenance_meta(cfg: dict) -> dict:
    """Header lines of every table: version, commit, config hash, scene."""
    prov = scenes.provenance(cfg)
    return {k: prov[k] for k in ("jamflow_version", "git_commit", "scene", "config_hash")}


def failed_run_writer(error: str, header: dict):
    """The ``write(tmp)`` of the marker of a run that raised an expected error (the outcome
    JSON says why)."""
    from jamflow.core.state_file import hdf5_writer

    def fill(h5):
        h5.attrs["format"] = FAILED_FORMAT
        h5.attrs["error"] = error
        for key, value in header.items():
            h5.attrs[key] = value

    return hdf5_writer(fill)


NUMERICS = ("max_overlap", "kkt_max_fw", "kkt_max_fw_regular", "kkt_backward")
"""Run attributes of the numerics whose worst value over a scene is in summary.json
(kkt_max_fw of every force solve, kkt_max_fw_regular of those not at the precision floor)."""
FLOOR_NUMERICS = ("kkt_floor_max_fw", "kkt_floor_cond", "kkt_floor_strain")
"""Run attributes of a run's worst force solve at the double-precision floor of its active set
(jamflow.engine.protocols.run_stats): its residual, cond(N_AA) and strain."""


def worst_numerics(records: pd.DataFrame) -> dict:
    """Largest value of each NUMERICS attribute over run records (None where no run has it),
    and ``kkt_floor``: the run with the worst solve at the precision floor (its FLOOR_NUMERICS
    as max_fw, cond, strain, with its ens, seed and jam_strain; None when no run had one)."""
    def column(key):
        return pd.to_numeric(records[key], errors="coerce") if key in records else pd.Series(dtype=float)

    out = {}
    for key in NUMERICS:
        values = column(key)
        out[key] = float(values.max()) if values.notna().any() else None
    floor = column("kkt_floor_max_fw")
    out["kkt_floor"] = None
    if (floor > 0).any():
        run = records.loc[floor.idxmax()]
        number = {key: pd.to_numeric(run.get(key), errors="coerce") for key in (*FLOOR_NUMERICS, "jam_strain")}
        out["kkt_floor"] = {key.removeprefix("kkt_floor_"): None if pd.isna(v) else float(v)
                            for key, v in number.items()}
        out["kkt_floor"] |= {"ens": run.get("ens"), "seed": None if pd.isna(run.get("seed")) else int(run["seed"])}
    return out


def run_record(path, kind: str, error: str | None = None, request: dict | None = None) -> dict:
    """Outcome record of one run file (shear-jam: /state attrs; flow: root attrs): dim, n, seed,
    phi_requested (what the run was asked for: the header's, else ``request``'s) and phi (what
    the state file's header says the run reached; None for a failed run, which reached no state)."""
    from jamflow.core.state_file import read_header, read_state

    rec = dict(request or {})
    if "phi" in rec:  # a request's phi is the one asked for
        rec.setdefault("phi_requested", rec.pop("phi"))
    if error is not None:
        return rec | {"phi": None, "outcome": "failed", "error": error}
    header = read_header(path)
    rec.update(dim=header["dim"], n=header["n"], phi=header["phi"],
               phi_requested=header.get("phi_requested", rec.get("phi_requested")), seed=header["seed"], error="")
    if kind == "shear-jam":
        _, state = read_state(path)
        for key in ("outcome", "jammed", "jam_strain", "long_enough", "mu_star", "isostatic", "force_balance",
                    "events", "wall_seconds") + NUMERICS + FLOOR_NUMERICS:
            rec[key] = state.attrs.get(key)
    else:
        for key in ("jammed", "jam_strain", "n_samples", "events", "wall_seconds") + NUMERICS + FLOOR_NUMERICS:
            rec[key] = header.get(key)
        rec["outcome"] = "jammed" if header.get("jammed") else "flowing"
    return rec


def is_failed(path) -> bool:
    with h5py.File(path, "r") as h5:
        return h5.attrs.get("format") == FAILED_FORMAT


# ----------------------------------------------------------------------------- outcomes

OUTCOME_COLUMNS = ["ens", "dim", "n", "phi", "phi_requested", "seed", "outcome", "jam_strain", "long_enough",
                   "mu_star", "isostatic", "force_balance", "events", "wall_seconds", "error"]
"""The first columns of the outcomes table: phi is the packing fraction the run reached (its
state file header), phi_requested the one its scene asked for."""


def outcomes_table(paths, ensembles: dict | None = None) -> pd.DataFrame:
    """One row per shear-jam run from its outcome JSON (run_record), ens the name of its folder;
    OUTCOME_COLUMNS first. A record without phi_requested (written before runs recorded it)
    takes the phi of its ensemble in ``ensembles`` (scenes.ensembles), looked up by name."""
    rows = []
    for path in paths:
        rec = json.loads(Path(path).read_text())
        rec["ens"] = scenes.ensemble_of(path)
        rows.append(rec)
    df = with_phi_requested(pd.DataFrame(rows), ensembles)
    return df[OUTCOME_COLUMNS + [c for c in df.columns if c not in OUTCOME_COLUMNS]]


def with_phi_requested(df: pd.DataFrame, ensembles: dict | None = None) -> pd.DataFrame:
    """``df`` (rows with an ``ens`` name) with every OUTCOME_COLUMNS column, NaN where absent;
    a missing phi_requested is the phi of the row's ensemble in ``ensembles`` (by name) when
    given (ValueError for a name the scene does not have)."""
    df = df.copy()
    for col in OUTCOME_COLUMNS:
        if col not in df:
            df[col] = np.nan
    missing = df.phi_requested.isna()
    if ensembles is not None and missing.any():
        unknown = sorted(set(df.ens[missing]) - set(ensembles))
        if unknown:
            raise ValueError(f"runs of ensembles the scene does not have: {', '.join(unknown)}")
        df.loc[missing, "phi_requested"] = [ensembles[e]["phi"] for e in df.ens[missing]]
    return df


def outcome_counts(df: pd.DataFrame) -> dict:
    counts = {k: int((df.outcome == k).sum()) for k in OUTCOMES}
    counts["total"] = int(len(df))
    return counts


# ----------------------------------------------------------------------------- aggregation

def _run_labels(path, header: dict | None = None) -> dict:
    """ens (the name of the run's folder), seed and run label of a per-run file; with the
    run's state file ``header``, also its dim, n, phi (reached) and phi_requested."""
    path = Path(path)
    seed = int(path.stem.split(".")[0].removeprefix("seed"))
    ens = scenes.ensemble_of(path)
    labels = {"ens": ens, "seed": seed, "run": f"{ens}/seed{seed}"}
    if header is not None:
        labels |= {"dim": header["dim"], "n": header["n"], "phi": header["phi"],
                   "phi_requested": header.get("phi_requested", np.nan)}
    return labels


def source_header(meta: dict) -> dict | None:
    """The header of the state file a per-run table was computed from (the first of its
    provenance ``inputs`` that is a state file there to read), None when there is none."""
    from jamflow.core.errors import StateFileError
    from jamflow.core.state_file import read_header

    try:
        inputs = json.loads(meta.get("inputs", "{}"))
    except json.JSONDecodeError:
        return None
    for name in inputs if isinstance(inputs, dict) else ():
        if Path(name).is_file():
            try:
                return read_header(name)
            except StateFileError:
                continue
    return None


def concat_runs(paths, label: str = "state", ensembles: dict | None = None) -> pd.DataFrame:
    """Concatenate per-run CSV tables, adding ens, seed, a run label column (``label``), dim,
    n, phi (reached) and phi_requested. The parameters are the table's own columns when it
    has them (a flow table's phi), else those of the state file named in its provenance
    header (``source_header``); without that file, dim, n and phi_requested of the run's
    ensemble in ``ensembles`` (scenes.ensembles, by name) and phi NaN. Never parsed from a path."""
    parts = []
    for path in paths:
        try:
            df, meta = read_csv_meta(path)
        except pd.errors.EmptyDataError:
            continue
        if df.empty:
            continue
        labels = _run_labels(path, source_header(meta))
        if "dim" not in labels:
            known = (ensembles or {}).get(labels["ens"], {})
            labels |= {"dim": known.get("dim", np.nan), "n": known.get("n", np.nan), "phi": np.nan,
                       "phi_requested": known.get("phi", np.nan)}
        if pd.isna(labels["phi_requested"]) and labels["ens"] in (ensembles or {}):
            labels["phi_requested"] = ensembles[labels["ens"]]["phi"]
        for key, value in labels.items():
            column = label if key == "run" else key
            if column not in df:  # a table's own column (a flow table's phi, from its header) is kept
                df[column] = value
        parts.append(df)
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame()


def jammed_forces(paths, cfg: dict) -> tuple[pd.DataFrame, dict]:
    """P(f0~/<f0~>) and theta per dimension (``forces.jammed_force_statistics``)."""
    from jamflow.analysis.forces import jammed_force_statistics, theta_and_mu_star
    from jamflow.core.state_file import read_state

    by_dim: dict = {}
    by_size: dict = {}
    for path in paths:
        _, state = read_state(path)
        by_dim.setdefault(state.dim, []).append(state)
        by_size.setdefault((state.dim, state.n), []).append(state)
    window = tuple(cfg["fits"].get("theta_window") or (1e-3, 0.3))
    m_max = cfg["fits"]["theta_m_max"]
    tables, stats = [], {"by_size": {}}
    for dim, states in sorted(by_dim.items()):
        try:
            res = jammed_force_statistics(states, window, n_boot=cfg["fits"]["n_boot"], m_max=m_max)
        except (ValueError, RuntimeError) as exc:
            stats[f"D{dim}"] = {"n_states": len(states), "error": str(exc)}
            continue
        tables.append(res.pop("pdf").assign(dim=dim))
        stats[f"D{dim}"] = {"n_states": len(states)} | res
    for (dim, n), states in sorted(by_size.items()):  # the finite-size table's theta and mu* per (D, N)
        stats["by_size"][f"D{dim}_N{n}"] = theta_and_mu_star(states, window, n_boot=cfg["fits"]["n_boot"],
                                                             m_max=m_max)
    theta_dim = 3 if "theta" in stats.get("D3", {}) else (2 if "theta" in stats.get("D2", {}) else None)
    stats["theta_for_table"] = {"dim": theta_dim, "route": cfg["fits"]["theta_for_table"], "m_max": m_max,
                                "window": list(window)}
    empty = pd.DataFrame(columns=["x", "pdf", "counts", "dim"])
    return (pd.concat(tables, ignore_index=True) if tables else empty), stats


def pressure_edges(p, n_bins: int, equal_counts: bool = False) -> np.ndarray:
    """Bin edges covering the finite positive pressures: log-spaced, or (equal_counts) at the
    pressures' quantiles, so that every bin holds the same number of configurations."""
    p = np.asarray(p, dtype=np.float64)
    p = p[np.isfinite(p) & (p > 0)]
    if p.size == 0:
        return np.array([1.0, 2.0])
    lo, hi = p.min(), p.max()
    if hi <= lo:
        hi = lo * 1.001
    edges = np.unique(np.quantile(p, np.linspace(0, 1, n_bins + 1))) if equal_counts else \
        np.geomspace(lo, hi, n_bins + 1)
    if edges.size < 2:
        edges = np.array([lo, hi])
    edges[-1] *= 1.0 + 1e-9
    return edges


def pressure_bins(p, edges: np.ndarray) -> np.ndarray:
    """(n,) index of each pressure's bin among ``edges`` (pressure_edges), -1 outside them."""
    bins = np.digitize(np.asarray(p, dtype=np.float64), edges) - 1
    bins[bins >= len(edges) - 1] = -1
    return bins


FSTAR_U_HI_SCAN = (0.25, 0.5, 1.0)
"""Upper edges (in f/f*) of the low-tail window over which kappa is also reported."""


def flow_forces(paths, table: pd.DataFrame, cfg: dict) -> tuple[pd.DataFrame, dict]:
    """P(f/p) per pressure bin (Fig. 4a; bins of equal snapshot counts), the horizontal collapse of its low tail against
    f/(p dz^kappa) and f/(<f> dz^kappa) (``force_scale.fstar_collapse``: kappa, chi, bootstrap
    over runs; kappa also for the window edges FSTAR_U_HI_SCAN) and the collapsed curves at the
    fitted kappa and at kappa = 1 (Fig. 4b; the table's kinds 'rescaled', 'rescaled_kappa1')."""
    from jamflow.analysis.force_scale import collapse_curves, fstar_collapse
    from jamflow.analysis.forces import flow_force_pdfs
    from jamflow.core.state_file import read_samples

    forces, p, dz, runs = [], [], [], []
    for path in paths:
        if is_failed(path):
            continue
        labels = _run_labels(path)
        _, samples = read_samples(path)
        rows = table[(table.ens == labels["ens"]) & (table.seed == labels["seed"])].set_index("sample") \
            if not table.empty else pd.DataFrame()
        for k, st in enumerate(samples):
            if k not in rows.index:
                continue
            f = np.asarray(st.forces)
            pk, dzk = float(rows.loc[k, "p"]), float(rows.loc[k, "delta_z"])
            if f[f > 0].size and pk > 0:  # delta z (NaN when rattler removal empties the network) only for 4b
                forces.append(f[f > 0])
                p.append(pk)
                dz.append(dzk)
                runs.append(labels["run"])
    stats: dict = {"n_samples": len(forces)}
    if not forces:
        return pd.DataFrame(columns=["kind", "p_bin", "p_mean", "x", "pdf", "counts"]), stats | {"error": "no samples"}
    p, dz, runs = np.array(p), np.array(dz), np.array(runs)
    edges = pressure_edges(p, cfg["spectra"]["p_bins"], equal_counts=True)
    parts = [flow_force_pdfs(forces, p, edges).assign(kind="f/p")]
    has_dz = np.isfinite(dz) & (dz > 0)
    stats["n_samples_with_delta_z"] = int(has_dz.sum())
    if not has_dz.any():
        return pd.concat(parts, ignore_index=True), stats | {"collapse_error": "no sample with a finite delta z"}
    forces = [f for f, ok in zip(forces, has_dz) if ok]
    p, dz, runs = p[has_dz], dz[has_dz], runs[has_dz]
    bins = pressure_bins(p, edges)
    mean_force = np.array([f.mean() for f in forces])
    fits = cfg["fits"]
    n_boot, u_hi = min(fits["n_boot"], 200), fits["fstar_u_hi"]

    def collapse(scale, hi, boot):
        try:
            return fstar_collapse(forces, scale, dz, bins, runs, u_window=(None, hi), n_boot=boot)
        except ValueError as exc:
            return {"error": str(exc), "u_hi": hi}

    stats["fstar_p"] = collapse(p, u_hi, n_boot)
    stats["fstar_mean"] = collapse(mean_force, u_hi, n_boot)
    stats["fstar_p_scan"] = [collapse(p, hi, min(n_boot, 100)) for hi in FSTAR_U_HI_SCAN]
    kappa = getattr(stats["fstar_p"], "kappa", None)
    p_mean = pd.Series(p).groupby(bins).mean()
    for kind, k in (("rescaled", kappa), ("rescaled_kappa1", 1.0)):
        if k is not None:
            curves = collapse_curves(forces, p, dz, bins, k)
            parts.append(curves.assign(kind=kind, kappa=k, p_mean=curves.p_bin.map(p_mean)))
    return pd.concat(parts, ignore_index=True), stats


def dos_table(paths, cfg: dict) -> tuple[pd.DataFrame, dict]:
    """D(omega) per pressure bin of the spectra files, omega* per bin and delta (Fig. 2).

    omega* follows ``spectra.plateau_onset`` (plateau level from each curve's own upper
    half, threshold 0.5). delta's CI is a bootstrap over the files (each one state or one
    flow run, whose spectra are resampled together; cfg fits.n_boot resamples, seed 0);
    stats["delta_threshold_scan"] gives delta and its CI at thresholds 0.3-0.7 on the same
    resamples (a list of row dicts). Keys read elsewhere: delta, delta_fit, onsets.
    """
    from jamflow.analysis.spectra import (
        binned_dos,
        delta_threshold_scan,
        dos_bootstrap,
        log_grid,
        onset_fit,
        onsets_by_bin,
    )

    spectra, p, files = [], [], []
    for k, path in enumerate(paths):
        with h5py.File(path, "r") as h5:
            for ds in h5.get("spectra", {}).values():
                pk = float(ds.attrs.get("p", np.nan))
                if bool(ds.attrs.get("singular", False)) or not np.isfinite(pk) or pk <= 0:
                    continue
                spectra.append(ds[()])
                p.append(pk)
                files.append(k)
    sc = cfg["spectra"]
    stats: dict = {"n_configs": len(spectra), "delta_used": sc["delta"]}
    if not spectra:
        empty = pd.DataFrame(columns=["p_bin", "p_mean", "omega", "dos", "omega_rescaled"])
        return empty, stats | {"error": "no spectra"}
    grid, n_boot = sc["omega_grid"], cfg["fits"]["n_boot"]
    p, p_edges = np.array(p), pressure_edges(p, sc["p_bins"])
    edges = log_grid(grid["lo"], grid["hi"], grid["n_bins"])
    table = binned_dos(spectra, p, p_edges, edges, delta=sc["delta"])
    boot = dos_bootstrap(spectra, p, p_edges, edges, groups=files, n_boot=n_boot) if n_boot > 0 else None
    stats["onsets"] = onsets_by_bin(table).to_dict(orient="list")
    try:
        fit = onset_fit(table, boot)
        stats.update(delta=-fit.exponent, delta_ci=[-fit.ci_high, -fit.ci_low], delta_fit=fit)
    except ValueError as exc:
        stats["delta_error"] = str(exc)
    stats["delta_threshold_scan"] = delta_threshold_scan(table, boot=boot).to_dict(orient="records")
    return table, stats


# ----------------------------------------------------------------------------- summary

def flow_jams(flow_df: pd.DataFrame) -> dict:
    """The flow runs that shear-jammed (they stop early; their snapshots are kept), those that
    jammed before their first snapshot (failed runs whose outcome says jammed) included: how many
    of how many, and per run its ensemble, seed and the strain at which it jammed (from the
    start of the run; None where its file predates the record)."""
    if flow_df.empty or "jammed" not in flow_df:
        return {"count": 0, "runs": 0, "jammed": []}
    jammed = flow_df[flow_df.jammed.fillna(False).astype(bool)]
    strain = pd.to_numeric(jammed.get("jam_strain", pd.Series(np.nan, index=jammed.index)), errors="coerce")
    return {"count": int(len(jammed)), "runs": int(len(flow_df)),
            "jammed": [{"ens": r.get("ens"), "seed": r.get("seed"), "jam_strain": None if pd.isna(s) else float(s)}
                       for r, s in zip(jammed.to_dict(orient="records"), strain)]}


def summary(outcomes: pd.DataFrame, jammed: dict, fits: dict, flow_forces_stats: dict, dos: dict,
            flow_runs: list, cfg: dict) -> dict:
    """summary.json: counts, mu*, theta, fit windows and exponents, run times, provenance."""
    counts = outcome_counts(outcomes)
    target = cfg["shear_jam"].get("target_jammed", 0)
    per_ens = {ens: outcome_counts(g) for ens, g in outcomes.groupby("ens")}
    frac = counts["jammed"] / counts["total"] if counts["total"] else 0.0
    needed = math.ceil(target / frac) if frac > 0 else None
    flow_df = pd.DataFrame(flow_runs)
    jam_wall = pd.to_numeric(outcomes.wall_seconds, errors="coerce")
    out = {
        "provenance": scenes.provenance(cfg),
        "counts": counts | {"per_ensemble": per_ens, "target_jammed": target,
                            "target_met": counts["jammed"] >= target,
                            "seeds_needed_estimate": needed},
        "mu_star": {k: v.get("mu_star") for k, v in jammed.items() if k.startswith("D") and "mu_star" in v},
        "theta": {k: v.get("theta") for k, v in jammed.items() if k.startswith("D") and "theta" in v},
        "force_fit_errors": {k: v["error"] for k, v in jammed.items() if isinstance(v, dict) and "error" in v},
        "fits": fits,
        "flow_forces": {k: flow_forces_stats.get(k) for k in ("fstar_p", "fstar_mean", "n_samples",
                                                              "n_samples_with_delta_z")},
        "spectra": {k: {kk: v.get(kk) for kk in ("delta", "delta_fit", "n_configs", "delta_error")}
                    for k, v in dos.items()},
        "fit_windows": {"theta": cfg["fits"].get("theta_window"), **fits.get("windows", {})},
        "numerics": {"shear_jam": worst_numerics(outcomes), "flow": worst_numerics(flow_df)},
        "run_times": {
            "shear_jam_seconds_total": float(jam_wall.sum()),
            "shear_jam_seconds_mean": float(jam_wall.mean()) if len(jam_wall) else None,
            "flow_seconds_total": float(pd.to_numeric(flow_df.get("wall_seconds"), errors="coerce").sum())
            if not flow_df.empty else 0.0,
            "flow_runs": int(len(flow_df)),
            "flow_failed": int((flow_df.get("outcome") == "failed").sum()) if not flow_df.empty else 0,
        },
        "flow_jammed": flow_jams(flow_df),
    }
    return out
