"""The Markdown sections under Table 1 that show how its numbers depend on the estimator and its
window: theta three ways, the f* collapse, the delta z fits against their window's upper edge,
delta against the onset threshold, and where the flows sit against the jammed states (mu, z per
pressure bin). Each takes the JSON written by the aggregation steps (fits.json,
jammed_forces.json, flow_forces.json, dos_*.json) and returns a string ('' when there is nothing
to show)."""
from __future__ import annotations

import numpy as np
import pandas as pd


def _ci(lo, hi) -> str:
    ok = lo is not None and hi is not None and np.isfinite([lo, hi]).all()
    return f"[{lo:.3f}, {hi:.3f}]" if ok else "--"


def _table(rows: list[dict]) -> str:
    return pd.DataFrame(rows).to_markdown(index=False, floatfmt=".3g") + "\n"


def theta_markdown(jammed: dict, chosen: dict) -> str:
    """theta of each dimension's jammed states by the tail fit against its window's upper edge
    (plain and with the bend, with the -1/log form's residual), by eq. 6's order statistics
    against m_max (with the plain log-m axis beside it), and split into bucklers (theta_l) and the
    rest (theta_e); ``chosen`` (table1.theta_for_table) names the one Table 1 uses."""
    parts = [f"\n\n## theta three ways\n\nTable 1's predictions use theta = {chosen['theta']:.3f} "
             f"{_ci(*(chosen['ci'] or (None, None)))} ({chosen['label']}).\n"]
    for key in sorted(k for k in jammed if k.startswith("D") and isinstance(jammed[k], dict)):
        stats = jammed[key]
        if "theta_scan" not in stats:
            continue
        parts.append(f"\n### {key}: tail fit of P(f/<f>) against the window's upper edge\n\n"
                     "Lower edge: the data's resolution (bins with >= 10 pooled counts). 'bend' fits "
                     "P ~ x^theta e^(b x); rms: log residuals of the -1/log form and of the power law on the same "
                     "bins.\n\n")
        parts.append(_table([{"x_hi": r["x_hi"], "form": r["form"], "theta": r["theta"],
                              "95 % CI": _ci(r["ci_low"], r["ci_high"]), "bins": r["n_bins"],
                              "rms -1/log": r.get("log_form_rms"), "rms power": r.get("power_law_rms")}
                             for r in stats["theta_scan"]]))
        order = stats.get("theta_order_statistics") or {}
        rows = [{"m_max": r.get("m_max"), "theta": r.get("theta"), "95 % CI": _ci(*(r.get("theta_ci") or (None,) * 2)),
                 "f* ~ dz^b": r.get("b"), "theta (log m axis)": r.get("theta_plain"), "states": r.get("n_states"),
                 "error": r.get("error", "")} for r in order.get("scan", [])]
        if rows:
            parts.append(f"\n### {key}: eq. 6 by order statistics (f* of the m-th weakest contact)\n\n"
                         "theta = 1/b - 1 from log f* on E log F(f*) = psi(m) - psi(Nc~ + 1), one intercept per "
                         "state; the log m axis (the paper's delta z axis) is biased low by the skew of small-m "
                         "order statistics.\n\n" + _table(rows))
        split = []
        for name in ("theta_l", "theta_e"):
            tail, eq6 = stats.get(name) or {}, order.get(name) or {}
            split.append({"contacts": "bucklers (theta_l)" if name == "theta_l" else "others (theta_e)",
                          "tail fit": tail.get("exponent"),
                          "tail 95 % CI": _ci(tail.get("ci_low"), tail.get("ci_high")),
                          "eq. 6": eq6.get("theta"), "eq. 6 95 % CI": _ci(*(eq6.get("theta_ci") or (None,) * 2))})
        parts.append(f"\n### {key}: bucklers against the rest\n\n" + _table(split))
    return "".join(parts)


def fstar_markdown(flow_forces: dict) -> str:
    """kappa of f*/p and f*/<f> ~ delta z^kappa by the horizontal collapse, chi, the collapse's
    cost, and kappa against the window's upper edge in f/f*."""
    named = [("f*/p", flow_forces.get("fstar_p")), ("f*/<f>", flow_forces.get("fstar_mean"))]
    named += [("f*/p (window scan)", d) for d in flow_forces.get("fstar_p_scan") or []]
    rows = [_collapse_row(label, d) for label, d in named if isinstance(d, dict)]
    if not rows:
        return ""
    return ("\n\n## f* by the collapse of the low-force tail\n\n"
            "kappa makes the pressure bins' P(f/s) coincide against f/(s delta z^kappa) over the window in "
            "u = f/f* (shifted horizontally, as in the paper's Fig. 4b); cost: chi-square per degree of freedom of "
            "the collapse (about 1: within Poisson noise). CIs resample runs. A kappa on the edge of the searched "
            "grid (0-4) is a bound, not a measurement: the tail then changes too little with delta z to fix "
            "it.\n\n" + _table(rows))


def _collapse_row(label: str, d: dict) -> dict:
    """One row of fstar_markdown from a CollapseFit dict (or its {"error"})."""
    if "kappa" not in d:
        return {"scale": label, "error": d.get("error")}
    return {"scale": label, "u window": f"[{d['u_lo']:.3g}, {d['u_hi']:.3g}]", "kappa": d["kappa"],
            "95 % CI": _ci(d["ci_low"], d["ci_high"]), "chi": d["chi"],
            "chi 95 % CI": _ci(d["chi_ci_low"], d["chi_ci_high"]), "cost": d["cost"], "bins": d["n_bins"],
            "runs": d["n_groups"], "kappa at the grid's edge": bool(d.get("at_grid_edge"))}


def window_scans_markdown(fits: dict) -> str:
    """Each delta z fit's exponent against the upper edge of its window (constructed, flow)."""
    rows = []
    for name, scans in (fits.get("window_scans") or {}).items():
        for key, scan in (scans or {}).items():
            if not isinstance(scan, list):
                continue
            for r in scan:
                rows.append({"configurations": name, "scaling": key, "dz <=": r["x_hi_requested"],
                             "exponent": r["exponent"], "95 % CI": _ci(r["ci_low"], r["ci_high"]),
                             "points": r["n_points"], "groups": r["n_groups"]})
    if not rows:
        return ""
    return ("\n\n## The delta z fits against their window's upper edge\n\n"
            "Where the scaling holds, the exponent does not move with the edge.\n\n" + _table(rows))


def delta_markdown(dos: dict) -> str:
    """delta of omega* ~ p^-delta per set of spectra (``dos``: {name: dos JSON}, e.g.
    constructed, flow) with its CI, against the threshold fraction of the plateau level."""
    rows = []
    for name, stats in sorted(dos.items()):
        for r in stats.get("delta_threshold_scan") or []:
            rows.append({"spectra": name, "threshold": r["frac"], "delta": r["delta"],
                         "95 % CI": _ci(r["ci_low"], r["ci_high"]), "pressure bins": r["n_bins"]})
    if not rows:
        return ""
    return ("\n\n## delta against the onset threshold\n\n"
            "omega* is where D(omega) first falls below the threshold times the curve's own plateau level "
            "(the median of D at and above its median mode frequency); delta from omega* ~ p^-delta over the "
            "pressure bins, CIs from resampled states or runs.\n\n" + _table(rows))


def regime_markdown(fits: dict, jammed: dict, tolerance: float) -> str:
    """The flows' mu and z per pressure bin (equal counts) beside the jammed states' mu* and z_c,
    and which bins are within ``tolerance`` x mu* of mu* (the scaling regime)."""
    regime = pd.DataFrame(fits.get("flow_regime") or [])
    if regime.empty:
        return ""
    from jamflow.analysis.flow_regime import REGIME_COLUMNS, in_scaling_regime

    regime = regime[[c for c in REGIME_COLUMNS if c in regime]]
    mu_star = next(((v.get("mu_star") or {}).get("mean") for k, v in sorted(jammed.items(), reverse=True)
                    if k.startswith("D") and isinstance(v, dict) and v.get("mu_star")), None)
    head = "\n\n## Where the flows sit: mu and z per pressure bin\n\nBins of equal snapshot counts. "
    if mu_star is not None:
        regime["mu / mu*"] = regime.mu_mean / mu_star
        regime["in regime"] = in_scaling_regime(regime, mu_star, tolerance)
        head += (f"Jammed states: mu* = {mu_star:.3f}; a bin is in the scaling regime when its mu is within "
                 f"{tolerance:.0%} of mu* ({int(regime['in regime'].sum())} of {len(regime)} bins).")
    return head + "\n\n" + regime.to_markdown(index=False, floatfmt=".3g") + "\n"
