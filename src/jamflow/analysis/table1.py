"""Table 1: the scaling fits of the constructed and flow tables, and the table of
exponents (measured against the paper's predictions) in CSV, Markdown and LaTeX."""
from __future__ import annotations

import numpy as np
import pandas as pd

from jamflow.core.table_files import provenance_line, write_csv, write_text

WINDOW_KEYS = {"omega_min ~ p^a": "omega_p_window", "p ~ dz^a": "p_dz_window"}


def scaling(constructed: pd.DataFrame, flow: pd.DataFrame, cfg: dict) -> dict:
    """``fits.scaling_fits`` of the constructed (per state) and flow (per run) tables, pooled
    and per system size (by_size), and the flow's coordination sensitivity."""
    windows = {key: tuple(cfg["fits"][name]) for key, name in WINDOW_KEYS.items() if name in cfg["fits"]}
    out = {"windows": windows}
    for name, table in (("constructed", constructed), ("flow", flow)):
        out[name] = _fits(table, windows, cfg["fits"]["n_boot"]) if not table.empty else {"error": "no data"}
    if not flow.empty:
        out["flow_coordination"] = coordination_sensitivity(flow, windows, cfg["fits"]["n_boot"])
    out["by_size"] = {name: _fits_by_size(table, windows, cfg["fits"]["n_boot"])
                      for name, table in (("constructed", constructed), ("flow", flow))}
    n_boot = cfg["fits"]["n_boot"]
    out["eiv"] = {name: _errors_in_variables(table, windows, n_boot)
                  for name, table in (("constructed", constructed), ("flow", flow)) if not table.empty}
    out["window_scans"] = {name: _window_scans(table, min(n_boot, 300))
                           for name, table in (("constructed", constructed), ("flow", flow)) if not table.empty}
    if not flow.empty:
        from jamflow.analysis.flow_regime import flow_regime

        out["flow_regime"] = flow_regime(flow, cfg["spectra"]["p_bins"]).to_dict(orient="records")
    out["systems"] = {name: _systems(table) for name, table in (("constructed", constructed), ("flow", flow))}
    return out


EIV_METHODS = {"omega_min ~ p^a": ("rma", "orthogonal", "inverse")}
"""The errors-in-variables fits of each scaling beside least squares (both variables scatter);
every other scaling gets the reduced major axis."""


def _errors_in_variables(table: pd.DataFrame, windows: dict, n_boot: int) -> dict:
    """{scaling: {method: PowerLawFit or {"error"}}} of ``fits.errors_in_variables_fit`` on the
    rows ``fits.scaling_fits`` uses (omega_min ~ p needs no delta z)."""
    from jamflow.analysis.fits import SCALING_COLUMNS, errors_in_variables_fit, regular

    out = {}
    for key, (x, y) in SCALING_COLUMNS.items():
        rows = table[regular(table) & ((table.delta_z > 0) if x == "delta_z" else True)]
        out[key] = {}
        for method in EIV_METHODS.get(key, ("rma",)):
            try:
                out[key][method] = errors_in_variables_fit(rows[x], rows[y], rows.get("state"), windows.get(key),
                                                           method=method, n_boot=n_boot)
            except (ValueError, KeyError) as exc:
                out[key][method] = {"error": str(exc)}
    return out


def _window_scans(table: pd.DataFrame, n_boot: int) -> dict:
    """``fits.scaling_window_scans`` of a table, or {"error"} when it has no delta z column."""
    from jamflow.analysis.fits import scaling_window_scans

    try:
        return scaling_window_scans(table, n_boot=n_boot)
    except (ValueError, KeyError, AttributeError) as exc:
        return {"error": str(exc)}


def _systems(table: pd.DataFrame) -> list[str]:
    """The system sizes of a constructed or flow table, as 'D<dim>_N<n>'."""
    if table.empty or not {"dim", "n"} <= set(table.columns):
        return []
    return [f"D{int(d)}_N{int(n)}" for d, n in sorted(set(zip(table.dim, table.n)))]


def engine_text(engine: dict) -> str:
    """Which engine made a scene's states (its ``engine`` overrides of EngineConfig), in words."""
    from jamflow.engine.settings import EngineConfig

    cfg = EngineConfig(**engine)
    if cfg.engine == "stepped":
        return f"the stepped engine (strain step {cfg.strain_step:g}; the exact engine near jams)"
    return "the exact event-driven engine"


def sources_markdown(fits: dict, jammed: dict, engine: dict | None = None) -> str:
    """What Table 1's numbers come from: the dimension of theta's jammed states, the systems
    of the constructed and flow tables, whether that is 3D only, and the engine that made the
    states (``engine``: the scene's engine overrides; None: not said)."""
    dim = (jammed.get("theta_for_table") or {}).get("dim")
    n_theta = jammed.get(f"D{dim}", {}).get("n_states") if dim else None
    systems = fits.get("systems") or {}
    parts = [f"theta from {n_theta} jammed {dim}D states" if dim else "theta: no jammed states"]
    parts += [f"{name} from {', '.join(systems.get(name) or ['nothing'])}" for name in ("constructed", "flow")]
    dims = {s.split("_")[0] for name in ("constructed", "flow") for s in systems.get(name) or []} | (
        {f"D{dim}"} if dim else set())
    verdict = "3D states only" if dims == {"D3"} else f"dimensions {', '.join(sorted(dims)) or 'none'}"
    made = f" States made by {engine_text(engine)}." if engine is not None else ""
    return f"\n\nComputed from {verdict}: " + "; ".join(parts) + "." + made + "\n"


def _fits(table: pd.DataFrame, windows: dict, n_boot: int) -> dict:
    """``fits.scaling_fits`` of a table; when a scaling has no data, the error and omega_min ~ p alone."""
    from jamflow.analysis.fits import scaling_fits

    try:
        return scaling_fits(table, "state", windows, n_boot=n_boot)
    except ValueError as exc:
        return {"error": str(exc)} | _fits_one_by_one(table, windows, n_boot)


def _fits_by_size(table: pd.DataFrame, windows: dict, n_boot: int) -> dict:
    """{'D<dim>_N<n>': _fits} of each system size in a constructed or flow table (the
    finite-size table's exponents); {} without dim / n columns."""
    if table.empty or not {"dim", "n"} <= set(table.columns):
        return {}
    return {f"D{int(dim)}_N{int(n)}": _fits(group, windows, n_boot) for (dim, n), group in table.groupby(["dim", "n"])}


COORDINATION_DEFINITIONS = {"one": ("delta_z_one", "no contact (the flow default)"),
                            "d_plus_1": ("delta_z_d_plus_1", "fewer than D + 1, iteratively (jammed states' rule)"),
                            "two": ("delta_z_two", "fewer than 2 contacts, iteratively"),
                            "all": ("delta_z_all", "none: every particle counts")}
"""The flow table's delta z columns (jamflow.analysis.flow_snapshots.COORDINATION_RULES) and
which particles each definition leaves out as rattlers."""


def coordination_sensitivity(flow: pd.DataFrame, windows: dict, n_boot: int) -> list[dict]:
    """How the flow's delta z scalings move with the definition of a flowing network's
    coordination: per definition (COORDINATION_DEFINITIONS), the snapshots, how many of them
    have no delta z > 0 (dropped from the fits: a rattler removal that empties a snapshot, or
    z >= z_c) and the exponent with its CI of each delta z scaling, fitted as ``fits.scaling_fits``
    fits it (NaN where that scaling cannot be fitted). Definitions whose column the table lacks
    are left out. Rows of all snapshots pooled (``system`` 'pooled') and, when the table holds
    more than one system size, of each size ('D<dim>_N<n>') as well."""
    groups = [("pooled", flow)]
    if {"dim", "n"} <= set(flow.columns) and flow.groupby(["dim", "n"]).ngroups > 1:
        groups += [(f"D{int(dim)}_N{int(n)}", group) for (dim, n), group in flow.groupby(["dim", "n"])]
    return [row for system, table in groups for row in _coordination_rows(table, system, windows, n_boot)]


def _coordination_rows(flow: pd.DataFrame, system: str, windows: dict, n_boot: int) -> list[dict]:
    """coordination_sensitivity's rows of one table of snapshots, labelled ``system``."""
    from jamflow.analysis.fits import SCALING_COLUMNS, power_law_fit, regular

    rows = []
    for name, (column, rattlers) in COORDINATION_DEFINITIONS.items():
        if column not in flow:
            continue
        dz = pd.to_numeric(flow[column], errors="coerce")
        dropped = int((~(dz > 0)).sum())
        row = {"system": system, "definition": name, "rattlers": rattlers, "snapshots": len(flow), "dropped": dropped,
               "fraction_dropped": dropped / len(flow) if len(flow) else float("nan")}
        ok = flow.assign(delta_z=dz)[(dz > 0) & regular(flow)]
        for key, (x, y) in SCALING_COLUMNS.items():
            if x != "delta_z":
                continue
            try:
                fit = power_law_fit(ok[x], ok[y], ok.state, windows.get(key), n_boot=n_boot)
                row[key], row[f"{key} ci"] = fit.exponent, [fit.ci_low, fit.ci_high]
            except ValueError:
                row[key], row[f"{key} ci"] = float("nan"), [float("nan")] * 2
        rows.append(row)
    return rows


def coordination_markdown(rows: list[dict]) -> str:
    """The flow-coordination sensitivity (coordination_sensitivity) as a Markdown section."""
    if not rows:
        return ""
    table = pd.DataFrame(rows)
    fits = [c for c in ("p ~ dz^a", "eta ~ dz^a", "omega_min^2 ~ dz^a") if c in table]
    table = table[[c for c in ("system",) if c in table] + ["definition", "rattlers", "snapshots", "dropped",
                                                            "fraction_dropped"]
                  + [c for key in fits for c in (key, f"{key} ci")]]  # fits.json sorts the keys
    for key in [c for c in table.columns if c.endswith(" ci")]:
        table[key] = [f"[{lo:.2f}, {hi:.2f}]" if lo is not None and hi is not None and np.isfinite([lo, hi]).all()
                      else "--" for lo, hi in table[key]]
    return ("\n\n## Flow exponents by the definition of a flowing network's coordination\n\n"
            "Snapshots without delta z > 0 under a definition are dropped from its fits and counted here.\n\n"
            + table.to_markdown(index=False, floatfmt=".3g") + "\n")


def _fits_one_by_one(table: pd.DataFrame, windows: dict, n_boot: int) -> dict:
    """omega_min ~ p alone (needs no delta z), when the delta z scalings cannot be fitted."""
    from jamflow.analysis.fits import power_law_fit, regular

    key = "omega_min ~ p^a"
    ok = table[regular(table)]
    try:
        return {key: power_law_fit(ok.p, ok.omega_min, ok.state, windows.get(key), n_boot=n_boot)}
    except ValueError as exc:
        return {f"{key} error": str(exc)}


def _fit_from(d):
    from jamflow.analysis.fits import PowerLawFit

    if not isinstance(d, dict) or "exponent" not in d:
        return None
    return PowerLawFit(**{k: (float("nan") if d[k] is None else d[k]) for k in PowerLawFit.__dataclass_fields__})


def theta_for_table(jammed: dict) -> dict:
    """The theta that Table 1's prediction column uses, by the scene's rule
    (fits.theta_for_table): eq. 6's order statistics of the jammed states (route
    'order_statistics') or the tail fit over fits.theta_window ('tail_fit'), of the 3D states
    when there are any. Returns {theta, ci: (lo, hi) or None, dim, route, label}; theta NaN when
    the route has no estimate."""
    rule = jammed.get("theta_for_table") or {}
    dim, route = rule.get("dim"), rule.get("route", "tail_fit")
    stats = jammed.get(f"D{dim}", {}) if dim else {}
    nan = float("nan")
    if route == "order_statistics":
        est = (stats.get("theta_order_statistics") or {}).get("all") or {}
        theta, ci = est.get("theta", nan), est.get("theta_ci")
        label = f"eq. 6 order statistics, m <= {rule.get('m_max')}"
    else:
        fit = _fit_from(stats.get("theta"))
        theta, ci = (fit.exponent, (fit.ci_low, fit.ci_high)) if fit else (nan, None)
        label = f"tail fit over x in {rule.get('window')}"
    ci = tuple(ci) if ci is not None and np.isfinite(ci).all() else None
    n = stats.get("n_states")
    return {"theta": theta, "ci": ci, "dim": dim, "route": route,
            "label": f"{label}, {n} jammed {dim}D states" if dim else "no jammed states"}


def _collapse_fit(d):
    """A ``force_scale.CollapseFit`` dict as a PowerLawFit of Table 1 (exponent kappa; x_lo and
    x_hi: the window in u = f/f*; n_points: the pressure bins), None when there is none or its
    kappa lies on the edge of the searched grid."""
    from jamflow.analysis.fits import PowerLawFit

    if not isinstance(d, dict) or "kappa" not in d or d.get("at_grid_edge"):
        return None  # a kappa on the grid's edge is a bound: table1.md's f* section shows it
    return PowerLawFit(exponent=d["kappa"], prefactor=float("nan"), ci_low=d["ci_low"], ci_high=d["ci_high"],
                       ci=d["ci"], x_lo=d["u_lo"], x_hi=d["u_hi"], n_points=d["n_bins"], n_groups=d["n_groups"],
                       n_boot=d["n_boot"])


def table1_frame(fits: dict, jammed: dict, flow_forces_stats: dict) -> pd.DataFrame:
    """``fits.table1`` with theta by the scene's rule (theta_for_table), the exponents measured
    in flow (least squares, and the reduced major axis in measured_rma), f* by the horizontal
    collapse, and the constructed configurations' exponents (measured_constructed: least
    squares; the f*/<f> row is eq. 6's order-statistics exponent of the jammed states; f*/p has
    none: the removed forces are components of the jammed self-stress, not forces at the
    constructed configuration's pressure)."""
    from jamflow.analysis.fits import table1

    chosen = theta_for_table(jammed)
    measured = {k: _fit_from(v) for k, v in (fits.get("flow") or {}).items()}
    measured["f*/p ~ dz^a"] = _collapse_fit(flow_forces_stats.get("fstar_p"))
    measured["f*/<f> ~ dz^a"] = _collapse_fit(flow_forces_stats.get("fstar_mean"))
    measured = {k: v for k, v in measured.items() if v is not None}
    df = table1(chosen["theta"], measured, chosen["ci"])
    rma = {k: _fit_from((v or {}).get("rma")) for k, v in ((fits.get("eiv") or {}).get("flow") or {}).items()}
    df["measured_rma"] = [rma[k].exponent if rma.get(k) else np.nan for k in df.scaling]
    df["rma_ci_low"] = [rma[k].ci_low if rma.get(k) else np.nan for k in df.scaling]
    df["rma_ci_high"] = [rma[k].ci_high if rma.get(k) else np.nan for k in df.scaling]
    constructed = {k: _fit_from(v) for k, v in (fits.get("constructed") or {}).items()}
    order = ((jammed.get(f"D{chosen['dim']}", {}).get("theta_order_statistics") or {}).get("all") or {}) \
        if chosen["dim"] else {}
    df["measured_constructed"] = [constructed[k].exponent if constructed.get(k) else
                                  (order.get("b", np.nan) if k == "f*/<f> ~ dz^a" else np.nan) for k in df.scaling]
    df.insert(1, "theta_dim", chosen["dim"] if chosen["dim"] else np.nan)
    df.insert(2, "theta_route", chosen["route"])
    if chosen["ci"]:
        df.insert(4, "theta_ci_low", chosen["ci"][0])
        df.insert(5, "theta_ci_high", chosen["ci"][1])
    return df


def write_table1(df: pd.DataFrame, meta: dict, csv, md, tex, extra_md: str = "") -> None:
    """Table 1 as CSV, Markdown (followed by ``extra_md``) and LaTeX, with the provenance."""
    write_csv(csv, df, meta)
    show = df[[c for c in ("scaling", "theta", "predicted_theta", "predicted_theta0", "measured", "ci_low",
                           "ci_high", "measured_rma", "measured_constructed", "paper_observed") if c in df]]
    foot = provenance_line(meta)
    write_text(md, show.to_markdown(index=False, floatfmt=".3g") + extra_md + f"\n\nprovenance: {foot}\n")
    body = show.to_latex(index=False, float_format="%.3g", na_rep="--")
    write_text(tex, f"% provenance: {foot}\n" + body)
