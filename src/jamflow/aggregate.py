"""Workflow glue: run outcomes, aggregation tables, fits, Table 1 and summary.json.

Everything here reads per-run files written by the engine (``jamflow.io``) and
the analysis CLI (``jamflow.analysis_io``) and writes tables with a provenance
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

from . import workflow_config as wfc
from .analysis_io import read_csv_meta, write_csv

FAILED_FORMAT = "jamflow-failed-run/1"
CODE_ROOT = Path(__file__).resolve().parents[2]
OUTCOMES = ("jammed", "jammed_early", "unjammed", "failed")


# ----------------------------------------------------------------------------- small I/O

def load_config(path) -> dict:
    return json.loads(Path(path).read_text())


def provenance_meta(cfg: dict) -> dict:
    """Header lines of every table: version, commit, config hash, scene."""
    prov = wfc.provenance(cfg, CODE_ROOT)
    return {k: prov[k] for k in ("jamflow_version", "git_commit", "scene", "config_hash")}


def write_text(path, text: str) -> Path:
    """Atomic text write."""
    from .io import atomic_write

    return atomic_write(path, lambda tmp: Path(tmp).write_text(text))


def write_json(path, data) -> Path:
    """Atomic JSON write (NaN written as null)."""
    return write_text(path, json.dumps(_clean(data), indent=2, sort_keys=True))


def _clean(obj):
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, np.ndarray)):
        return [_clean(v) for v in obj]
    if isinstance(obj, (np.generic,)):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if hasattr(obj, "as_dict"):
        return _clean(obj.as_dict())
    return obj


def read_table(path) -> pd.DataFrame:
    """A CSV written by write_csv; empty DataFrame for an empty table."""
    try:
        return read_csv_meta(path)[0]
    except pd.errors.EmptyDataError:
        return pd.DataFrame()


def write_failed_run(path, error: str, header: dict) -> None:
    """Marker for a run that raised an expected error (the outcome JSON says why)."""
    from .io import atomic_write

    def write(tmp):
        with h5py.File(tmp, "w") as h5:
            h5.attrs["format"] = FAILED_FORMAT
            h5.attrs["error"] = error
            for key, value in header.items():
                h5.attrs[key] = value

    atomic_write(path, write)


NUMERICS = ("max_overlap", "kkt_max_fw", "kkt_backward")
"""Run attributes of the numerics whose worst value over a scene is in summary.json."""


def worst_numerics(records: pd.DataFrame) -> dict:
    """Largest value of each NUMERICS attribute over run records (None where no run has it)."""
    out = {}
    for key in NUMERICS:
        values = pd.to_numeric(records[key], errors="coerce") if key in records else pd.Series(dtype=float)
        out[key] = float(values.max()) if values.notna().any() else None
    return out


def run_record(path, kind: str, error: str | None = None, request: dict | None = None) -> dict:
    """Outcome record of one run file (shear-jam: /state attrs; flow: root attrs)."""
    from .io import read_header, read_state

    rec = dict(request or {})
    if error is not None:
        return rec | {"outcome": "failed", "error": error}
    header = read_header(path)
    rec.update(dim=header["dim"], n=header["n"], phi=header["phi"], seed=header["seed"], error="")
    if kind == "shear-jam":
        _, state = read_state(path)
        for key in ("outcome", "jammed", "jam_strain", "long_enough", "mu_star", "isostatic", "force_balance",
                    "events", "wall_seconds") + NUMERICS:
            rec[key] = state.attrs.get(key)
    else:
        for key in ("jammed", "n_samples", "events", "wall_seconds") + NUMERICS:
            rec[key] = header.get(key)
        rec["outcome"] = "jammed" if header.get("jammed") else "flowing"
    return rec


def is_failed(path) -> bool:
    with h5py.File(path, "r") as h5:
        return h5.attrs.get("format") == FAILED_FORMAT


# ----------------------------------------------------------------------------- outcomes

def outcomes_table(paths) -> pd.DataFrame:
    """One row per shear-jam run from its outcome JSON, with ens/dim/n/phi/seed."""
    rows = []
    for path in paths:
        rec = json.loads(Path(path).read_text())
        rec["ens"] = Path(path).parent.name
        rows.append(rec)
    cols = ["ens", "dim", "n", "phi", "seed", "outcome", "jam_strain", "long_enough", "mu_star", "isostatic",
            "force_balance", "events", "wall_seconds", "error"]
    df = pd.DataFrame(rows)
    for col in cols:
        if col not in df:
            df[col] = np.nan
    return df[cols + [c for c in df.columns if c not in cols]]


def outcome_counts(df: pd.DataFrame) -> dict:
    counts = {k: int((df.outcome == k).sum()) for k in OUTCOMES}
    counts["total"] = int(len(df))
    return counts


# ----------------------------------------------------------------------------- aggregation

def _run_labels(path) -> dict:
    path = Path(path)
    seed = int(path.stem.split(".")[0].removeprefix("seed"))
    ens = path.parent.name
    return {"ens": ens, "seed": seed, "run": f"{ens}/seed{seed}"} | wfc.parse_ensemble(ens)


def concat_runs(paths, label: str = "state") -> pd.DataFrame:
    """Concatenate per-run CSV tables, adding ens, seed, dim, n, phi and a run label column."""
    parts = []
    for path in paths:
        df = read_table(path)
        if df.empty:
            continue
        labels = _run_labels(path)
        for key, value in labels.items():
            df[label if key == "run" else key] = value
        parts.append(df)
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame()


def jammed_forces(paths, cfg: dict) -> tuple[pd.DataFrame, dict]:
    """P(f0~/<f0~>) and theta per dimension (``forces.jammed_force_statistics``)."""
    from .forces import jammed_force_statistics
    from .io import read_state

    by_dim: dict = {}
    for path in paths:
        _, state = read_state(path)
        by_dim.setdefault(state.dim, []).append(state)
    window = tuple(cfg["fits"].get("theta_window") or (1e-3, 0.3))
    tables, stats = [], {}
    for dim, states in sorted(by_dim.items()):
        try:
            res = jammed_force_statistics(states, window, n_boot=cfg["fits"]["n_boot"])
        except (ValueError, RuntimeError) as exc:
            stats[f"D{dim}"] = {"n_states": len(states), "error": str(exc)}
            continue
        tables.append(res.pop("pdf").assign(dim=dim))
        stats[f"D{dim}"] = {"n_states": len(states)} | res
    theta_dim = 3 if "theta" in stats.get("D3", {}) else (2 if "theta" in stats.get("D2", {}) else None)
    stats["theta_for_table"] = {"dim": theta_dim}
    return (pd.concat(tables, ignore_index=True) if tables else pd.DataFrame(columns=["x", "pdf", "counts", "dim"])), stats


def pressure_edges(p, n_bins: int) -> np.ndarray:
    """Log-spaced bin edges covering the finite positive pressures."""
    p = np.asarray(p, dtype=np.float64)
    p = p[np.isfinite(p) & (p > 0)]
    if p.size == 0:
        return np.array([1.0, 2.0])
    lo, hi = p.min(), p.max()
    if hi <= lo:
        hi = lo * 1.001
    edges = np.geomspace(lo, hi, n_bins + 1)
    edges[-1] *= 1.0 + 1e-9
    return edges


def flow_forces(paths, table: pd.DataFrame, cfg: dict) -> tuple[pd.DataFrame, dict]:
    """P(f/p) per pressure bin, best collapse f/(p dz^kappa), chi and f*/p ~ dz (Fig. 4, Table 1)."""
    from .fits import power_law_fit
    from .forces import best_collapse, flow_force_pdfs, log_binned_pdf, quantile_fstar
    from .io import read_samples

    forces, p, dz = [], [], []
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
    stats: dict = {"n_samples": len(forces)}
    if not forces:
        return pd.DataFrame(columns=["kind", "p_bin", "p_mean", "x", "pdf", "counts"]), stats | {"error": "no samples"}
    p, dz = np.array(p), np.array(dz)
    edges = pressure_edges(p, cfg["spectra"]["p_bins"])
    pdfs = flow_force_pdfs(forces, p, edges).assign(kind="f/p")
    parts = [pdfs]
    has_dz = np.isfinite(dz) & (dz > 0)
    stats["n_samples_with_delta_z"] = int(has_dz.sum())
    forces = [f for f, ok in zip(forces, has_dz) if ok]
    p, dz = p[has_dz], dz[has_dz]
    try:
        col = best_collapse(forces, p, dz, edges, chi_n_boot=min(cfg["fits"]["n_boot"], 500))
        kappa = col["kappa"]
        stats.update(kappa=kappa, chi=col["chi"], u_window=col["u_window"])
        which = np.digitize(p, edges) - 1
        u_edges = np.geomspace(1e-6, 1e4, 61)
        for b in np.unique(which[(which >= 0) & (which < len(edges) - 1)]):
            members = np.flatnonzero(which == b)
            u = np.concatenate([forces[k] / (p[k] * dz[k] ** kappa) for k in members])
            x, pdf, counts = log_binned_pdf(u, u_edges)
            parts.append(pd.DataFrame({"kind": "rescaled", "p_bin": b, "p_mean": p[members].mean(),
                                       "n_samples": members.size, "x": x, "pdf": pdf, "counts": counts}))
    except (ValueError, RuntimeError) as exc:
        stats["collapse_error"] = str(exc)
    if not forces:
        stats["fstar_fit_error"] = "no sample with a finite delta z"
        return pd.concat(parts, ignore_index=True), stats
    fstar = quantile_fstar(forces, p, dz, edges)
    stats["fstar"] = fstar.to_dict(orient="list")
    try:
        stats["fstar_fit"] = power_law_fit(fstar.delta_z_mean, fstar.fstar_over_p, n_boot=cfg["fits"]["n_boot"])
    except ValueError as exc:
        stats["fstar_fit_error"] = str(exc)
    return pd.concat(parts, ignore_index=True), stats


def dos_table(paths, cfg: dict) -> tuple[pd.DataFrame, dict]:
    """D(omega) per pressure bin of the spectra files, omega* per bin and delta (Fig. 2)."""
    from .spectra import binned_dos, delta_from_onsets, log_grid, onsets_by_bin

    spectra, p = [], []
    for path in paths:
        with h5py.File(path, "r") as h5:
            for key, ds in h5.get("spectra", {}).items():
                pk = float(ds.attrs.get("p", np.nan))
                if bool(ds.attrs.get("singular", False)) or not np.isfinite(pk) or pk <= 0:
                    continue
                spectra.append(ds[()])
                p.append(pk)
    sc = cfg["spectra"]
    stats: dict = {"n_configs": len(spectra), "delta_used": sc["delta"]}
    if not spectra:
        return pd.DataFrame(columns=["p_bin", "p_mean", "omega", "dos", "omega_rescaled"]), stats | {"error": "no spectra"}
    grid = sc["omega_grid"]
    table = binned_dos(spectra, np.array(p), pressure_edges(p, sc["p_bins"]),
                       log_grid(grid["lo"], grid["hi"], grid["n_bins"]), delta=sc["delta"])
    onsets = onsets_by_bin(table)
    stats["onsets"] = onsets.to_dict(orient="list")
    try:
        delta, fit = delta_from_onsets(onsets, n_boot=cfg["fits"]["n_boot"])
        stats.update(delta=delta, delta_fit=fit)
    except ValueError as exc:
        stats["delta_error"] = str(exc)
    return table, stats


# ----------------------------------------------------------------------------- fits, Table 1, summary

WINDOW_KEYS = {"omega_min ~ p^a": "omega_p_window", "p ~ dz^a": "p_dz_window"}


def scaling(constructed: pd.DataFrame, flow: pd.DataFrame, cfg: dict) -> dict:
    """``fits.scaling_fits`` of the constructed (per state) and flow (per run) tables."""
    from .fits import scaling_fits

    windows = {key: tuple(cfg["fits"][name]) for key, name in WINDOW_KEYS.items() if name in cfg["fits"]}
    out = {"windows": windows}
    for name, table in (("constructed", constructed), ("flow", flow)):
        if table.empty:
            out[name] = {"error": "no data"}
            continue
        try:
            out[name] = scaling_fits(table, "state", windows, n_boot=cfg["fits"]["n_boot"])
        except ValueError as exc:  # one scaling without data: fit the others one by one
            out[name] = {"error": str(exc)} | _fits_one_by_one(table, windows, cfg["fits"]["n_boot"])
    return out


def _fits_one_by_one(table: pd.DataFrame, windows: dict, n_boot: int) -> dict:
    """omega_min ~ p alone (needs no delta z), when the delta z scalings cannot be fitted."""
    from .fits import power_law_fit

    key = "omega_min ~ p^a"
    ok = table[~table.get("singular", pd.Series(False, index=table.index)).astype(bool)]
    try:
        return {key: power_law_fit(ok.p, ok.omega_min, ok.state, windows.get(key), n_boot=n_boot)}
    except ValueError as exc:
        return {f"{key} error": str(exc)}


def _fit_from(d):
    from .fits import PowerLawFit

    if not isinstance(d, dict) or "exponent" not in d:
        return None
    return PowerLawFit(**{k: (float("nan") if d[k] is None else d[k]) for k in PowerLawFit.__dataclass_fields__})


def table1_frame(fits: dict, jammed: dict, flow_forces_stats: dict) -> pd.DataFrame:
    """``fits.table1`` with theta from the jammed states (3D when present) and exponents measured in flow."""
    from .fits import table1

    dim = (jammed.get("theta_for_table") or {}).get("dim")
    theta_fit = _fit_from(jammed.get(f"D{dim}", {}).get("theta")) if dim else None
    theta = theta_fit.exponent if theta_fit else float("nan")
    measured = {k: _fit_from(v) for k, v in (fits.get("flow") or {}).items()}
    measured["f*/p ~ dz^a"] = _fit_from(flow_forces_stats.get("fstar_fit"))
    measured = {k: v for k, v in measured.items() if v is not None}
    ci = (theta_fit.ci_low, theta_fit.ci_high) if theta_fit and np.isfinite(theta_fit.ci_low) else None
    df = table1(theta, measured, ci)
    constructed = {k: _fit_from(v) for k, v in (fits.get("constructed") or {}).items()}
    df["measured_constructed"] = [constructed[k].exponent if constructed.get(k) else np.nan for k in df.scaling]
    df.insert(1, "theta_dim", dim if dim else np.nan)
    if theta_fit:
        df.insert(3, "theta_ci_low", theta_fit.ci_low)
        df.insert(4, "theta_ci_high", theta_fit.ci_high)
    return df


def write_table1(df: pd.DataFrame, meta: dict, csv, md, tex) -> None:
    write_csv(csv, df, meta)
    show = df[[c for c in ("scaling", "theta", "predicted_theta", "predicted_theta0", "measured", "ci_low",
                           "ci_high", "measured_constructed", "paper_observed") if c in df]]
    foot = ", ".join(f"{k}={v}" for k, v in meta.items())
    write_text(md, show.to_markdown(index=False, floatfmt=".3g") + f"\n\nprovenance: {foot}\n")
    body = show.to_latex(index=False, float_format="%.3g", na_rep="--")
    write_text(tex, f"% provenance: {foot}\n" + body)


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
        "provenance": wfc.provenance(cfg, CODE_ROOT),
        "counts": counts | {"per_ensemble": per_ens, "target_jammed": target,
                            "target_met": counts["jammed"] >= target,
                            "seeds_needed_estimate": needed},
        "mu_star": {k: v.get("mu_star") for k, v in jammed.items() if k.startswith("D") and "mu_star" in v},
        "theta": {k: v.get("theta") for k, v in jammed.items() if k.startswith("D") and "theta" in v},
        "force_fit_errors": {k: v["error"] for k, v in jammed.items() if isinstance(v, dict) and "error" in v},
        "fits": fits,
        "flow_forces": {k: flow_forces_stats.get(k) for k in ("kappa", "chi", "fstar_fit", "n_samples", "u_window")},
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
    }
    return out
