"""The finite-size table: each of the paper's measured quantities per system size (D, N), with
its 95 % interval, beside the paper's value at 3D N = 1000, so that the trend with N toward the
paper's point can be read (``results/<scene>/finite_size.{csv,md}`` and its figure).

Inputs are the per-size entries the aggregation writes: ``by_size`` of the jammed-force
statistics (theta, mu*) and ``by_size`` of the scaling fits (constructed and flow exponents).
Quantities pooled over every size in the scene (delta, chi, f*/p) are not split by N here.
"""
from __future__ import annotations

import math

import pandas as pd
from scipy.stats import t as student_t

from jamflow.analysis.fits import PAPER_OBSERVED

PAPER_N = 1000
"""The paper's system size (3D)."""

PAPER_VALUES = {"theta": 0.18, "mu*": 0.125} | {key: PAPER_OBSERVED[key] for key in (
    "p ~ dz^a", "eta ~ dz^a", "omega_min^2 ~ dz^a", "omega_min ~ p^a")}
"""The paper's observations at 3D N = 1000 (theta: Fig. 1; <mu*> = 0.125, sd 0.017; the flow
exponents of Table 1; the constructed ones are compared with the same values). 2D rows carry
the same (3D) values, for reference only."""

COLUMNS = ["quantity", "kind", "dim", "n", "inv_n", "value", "ci_low", "ci_high", "n_samples", "paper"]


def _size_key(key: str) -> tuple[int, int]:
    """'D3_N128' -> (3, 128)."""
    d, n = key.split("_")
    return int(d[1:]), int(n[1:])


def _number(fit: dict, name: str) -> float:
    value = fit.get(name)
    return float("nan") if value is None else float(value)


def _fit_row(quantity: str, kind: str, key: str, fit: dict) -> dict:
    """A row of a fit's JSON (PowerLawFit.as_dict; an entry without an exponent gives NaN)."""
    dim, n = _size_key(key)
    return {"quantity": quantity, "kind": kind, "dim": dim, "n": n, "inv_n": 1.0 / n,
            "value": _number(fit, "exponent"), "ci_low": _number(fit, "ci_low"), "ci_high": _number(fit, "ci_high"),
            "n_samples": int(fit.get("n_groups") or 0), "paper": PAPER_VALUES.get(quantity, float("nan"))}


def finite_size_table(jammed: dict, fits: dict) -> pd.DataFrame:
    """One row per (quantity, kind, D, N): value with its 95 % interval, n_samples (states or
    runs), inv_n = 1/N and the paper's value at N = 1000. theta: bootstrap over states, by the
    tail fit (kind 'jammed') and by eq. 6's order statistics ('jammed, eq. 6'); mu*: mean -+
    Student's t(0.975, n - 1) standard errors; exponents: bootstrap over states / runs.
    ``jammed``: the jammed-force statistics JSON; ``fits``: the scaling-fits JSON. Sizes or
    quantities without data are left out."""
    rows = []
    for key, stats in sorted((jammed.get("by_size") or {}).items(), key=lambda kv: _size_key(kv[0])):
        if isinstance(stats.get("theta"), dict):
            rows.append(_fit_row("theta", "jammed", key, stats["theta"]) | {"n_samples": stats.get("n_states", 0)})
        order = stats.get("theta_order_statistics") or {}
        if "theta" in order:
            dim, n = _size_key(key)
            rows.append({"quantity": "theta", "kind": "jammed, eq. 6", "dim": dim, "n": n, "inv_n": 1.0 / n,
                         "value": order["theta"], "ci_low": order["theta_ci"][0], "ci_high": order["theta_ci"][1],
                         "n_samples": order["n_states"], "paper": PAPER_VALUES["theta"]})
        mu = stats.get("mu_star") or {}
        if mu.get("n"):
            dim, n = _size_key(key)
            sem = mu.get("sem")
            ok = sem is not None and math.isfinite(sem) and mu["n"] > 1
            half = float(student_t.ppf(0.975, mu["n"] - 1)) * sem if ok else float("nan")
            rows.append({"quantity": "mu*", "kind": "jammed", "dim": dim, "n": n, "inv_n": 1.0 / n,
                         "value": mu["mean"], "ci_low": mu["mean"] - half, "ci_high": mu["mean"] + half,
                         "n_samples": mu["n"], "paper": PAPER_VALUES["mu*"]})
    for kind in ("constructed", "flow"):
        for key, group in sorted(((fits.get("by_size") or {}).get(kind) or {}).items(),
                                 key=lambda kv: _size_key(kv[0])):
            for quantity, fit in group.items():
                if quantity in PAPER_VALUES and isinstance(fit, dict):
                    rows.append(_fit_row(quantity, kind, key, fit))
    return pd.DataFrame(rows, columns=COLUMNS)


def markdown(table: pd.DataFrame) -> str:
    """The table as Markdown, one block per quantity and kind."""
    if table.empty:
        return "No quantity could be measured per system size in this scene.\n"
    out = ["Each quantity per system size with its 95 % interval, beside the paper's value at "
           f"3D N = {PAPER_N}. delta, chi and f*/p are pooled over the scene's sizes (Table 1), not split "
           "by N.\n"]
    for (quantity, kind), group in table.groupby(["quantity", "kind"], sort=False):
        out.append(f"\n### {quantity} ({kind})\n\n")
        show = group[["dim", "n", "value", "ci_low", "ci_high", "n_samples", "paper"]]
        out.append(show.to_markdown(index=False, floatfmt=".3g") + "\n")
    return "".join(out)
