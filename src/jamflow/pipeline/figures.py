"""Figures 1-4 of the paper from the aggregation tables (docs/physics.md §6).

Each ``fig*`` function takes {name: path} of its inputs and returns a
matplotlib Figure; ``draw`` saves it as PDF and PNG with the provenance
(jamflow version, git commit, config hash, scene) in the file metadata and as a
footer line. A panel without data says so instead of failing.
"""
from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import seaborn as sns  # noqa: E402

from jamflow.analysis.flow_snapshots import FLOW_RULE  # noqa: E402
from jamflow.analysis.table1 import COORDINATION_DEFINITIONS  # noqa: E402
from jamflow.core.table_files import provenance_line, read_table  # noqa: E402
from jamflow.pipeline.aggregate import provenance_meta


def _json(path) -> dict:
    return json.loads(Path(path).read_text())


def _empty(ax, what: str) -> None:
    ax.text(0.5, 0.5, f"no data\n({what})", ha="center", va="center", transform=ax.transAxes, color="0.4")


def _label(ax, letter: str) -> None:
    ax.text(-0.14, 1.04, letter, transform=ax.transAxes, fontweight="bold", fontsize=12)


def _fit_line(ax, fit: dict | None, name: str, color="k") -> None:
    """Draw y = A x^a over the fit window with the slope and its CI in the legend."""
    if not isinstance(fit, dict) or fit.get("exponent") is None:
        return
    x = np.geomspace(fit["x_lo"], fit["x_hi"], 20)
    lo, hi = fit.get("ci_low"), fit.get("ci_high")
    ci = f" [{lo:.2f}, {hi:.2f}]" if lo is not None and hi is not None else ""
    ax.plot(x, fit["prefactor"] * x ** fit["exponent"], "--", color=color,
            label=f"{name} slope {fit['exponent']:.2f}{ci}")


def fig1(inputs: dict) -> plt.Figure:
    from jamflow.core.network import build_network
    from jamflow.core.state_file import read_state

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4.6))
    snap = inputs.get("snapshot")
    if snap:
        _, st = read_state(snap)
        net = build_network(st.positions, st.pairs, st.box)
        for xy, r in zip(st.positions, st.radii):
            a.add_patch(plt.Circle(xy[:2], r, fill=False, lw=0.5, color="0.6"))
        f = np.asarray(st.forces)
        width = 4.0 * f / f.max() if f.size and f.max() > 0 else np.zeros_like(f)
        for (i, _), r, w in zip(st.pairs, net.r, width):
            start = st.positions[i, :2]
            a.plot([start[0], start[0] + r[0]], [start[1], start[1] + r[1]], color="C3", lw=w)
        L = st.box.lengths
        a.set(xlim=(0, L[0]), ylim=(0, L[1]), aspect="equal", xlabel="x [d]", ylabel="y [d]",
              title=f"shear-jammed state, D={st.dim}, N={st.n}")
    else:
        _empty(a, "no jammed state")
    table = read_table(inputs["pdf_table"])
    stats = _json(inputs["stats"])
    if table.empty:
        _empty(b, "no jammed states")
    else:
        for k, (dim, grp) in enumerate(table.groupby("dim")):
            grp = grp[grp.pdf > 0]
            b.loglog(grp.x, grp.pdf, "o", ms=4, color=f"C{k}", label=f"{dim}D")
            st = stats.get(f"D{dim}", {})
            _fit_line(b, st.get("theta"), f"{dim}D theta", color=f"C{k}")
            lf = st.get("log_form")
            if lf and dim == 3 and st.get("theta"):
                x = np.geomspace(st["theta"]["x_lo"], st["theta"]["x_hi"], 30)
                b.loglog(x, lf["A"] / np.log(lf["x0"] / x), ":", color=f"C{k}", label="3D -1/log(x) fit")
        b.set(xlabel="f / <f>", ylabel="P(f / <f>)", title="force distribution of shear-jammed states")
        b.legend(fontsize=7)
    _label(a, "a")
    _label(b, "b")
    return fig


def _dos_panels(ax_raw, ax_resc, path, onsets: dict, what: str) -> None:
    table = read_table(path)
    if table.empty:
        _empty(ax_raw, what)
        _empty(ax_resc, what)
        return
    palette = sns.color_palette("viridis", table.p_bin.nunique())
    for color, (_, grp) in zip(palette, table.groupby("p_bin")):
        grp = grp[grp.dos > 0]
        lab = f"p = {grp.p_mean.iloc[0]:.3g} ({int(grp.n_configs.iloc[0])})" if len(grp) else None
        ax_raw.loglog(grp.omega, grp.dos, "-", color=color, label=lab)
        ax_resc.loglog(grp.omega_rescaled, grp.dos, "-", color=color)
    delta = onsets.get("delta")
    ax_raw.set(xlabel="omega", ylabel="D(omega)", title=f"{what}")
    used = table.delta.iloc[0]
    fitted = f", fitted delta = {delta:.2f}" if delta is not None else ""
    ax_resc.set(xlabel=f"omega p^delta (delta = {used:g})", ylabel="D(omega)", title=f"{what}, rescaled{fitted}")
    ax_raw.legend(fontsize=6)


def fig2(inputs: dict) -> plt.Figure:
    fig, axes = plt.subplots(2, 2, figsize=(10, 8))
    _dos_panels(axes[0, 0], axes[0, 1], inputs["dos_constructed"], _json(inputs["onsets_constructed"]), "constructed")
    _dos_panels(axes[1, 0], axes[1, 1], inputs["dos_flow"], _json(inputs["onsets_flow"]), "flow")
    for ax, letter in zip(axes.ravel(), "abcd"):
        _label(ax, letter)
    return fig


def _scatter_fit(ax, table: pd.DataFrame, x: str, y: str, fit, what: str) -> None:
    if table.empty or x not in table or y not in table:
        _empty(ax, what)
        return
    ok = table[(table[x] > 0) & (table[y] > 0)]
    if "singular" in ok:
        ok = ok[~ok.singular.astype(bool)]
    if ok.empty:
        _empty(ax, f"{what}: no positive {x}, {y}")
        return
    if "dim" in ok and ok.dim.nunique() > 1:
        ok = ok.assign(D=ok.dim.map(lambda d: f"D = {d}"))
    sns.scatterplot(data=ok, x=x, y=y, hue="D" if "D" in ok else None, s=12, ax=ax, edgecolor="none", alpha=0.6)
    ax.set(xscale="log", yscale="log", title=what)
    _fit_line(ax, fit, "fit")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)


def fig3(inputs: dict) -> plt.Figure:
    fig, axes = plt.subplots(2, 2, figsize=(10, 8))
    fits = _json(inputs["fits"])
    for row, name in enumerate(("constructed", "flow")):
        table = read_table(inputs[name])
        f = fits.get(name) or {}
        _scatter_fit(axes[row, 0], table, "p", "omega_min", f.get("omega_min ~ p^a"), f"{name}: omega_min vs p")
        _scatter_fit(axes[row, 1], table, "delta_z", "p", f.get("p ~ dz^a"), f"{name}: p vs delta z")
        axes[row, 0].set(xlabel="p = p_p d^(D-2) / (gammadot xi0)", ylabel="omega_min (dimensionless)")
        rattlers = COORDINATION_DEFINITIONS[FLOW_RULE if name == "flow" else "d_plus_1"][1]
        axes[row, 1].set(xlabel=f"delta z = z_c - z (rattlers: {rattlers})", ylabel="p = p_p d^(D-2) / (gammadot xi0)")
    for ax, letter in zip(axes.ravel(), "abcd"):
        _label(ax, letter)
    return fig


def fig4(inputs: dict) -> plt.Figure:
    """a: P(f/p) per pressure bin of the flows; b: the same curves against f/(p dz^kappa) at the
    fitted kappa (horizontal shift only, the collapse window shaded, the collapsed tail's chi);
    c: against f/(p dz), kappa = 1 (the paper's Fig. 4b)."""
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.6))
    table = read_table(inputs["pdfs"])
    stats = _json(inputs["stats"])
    col = stats.get("fstar_p") if isinstance(stats.get("fstar_p"), dict) else {}
    for ax, kind in zip(axes, ("f/p", "rescaled", "rescaled_kappa1")):
        sub = table[table.kind == kind] if not table.empty else table
        if sub.empty:
            _empty(ax, col.get("error", kind) if kind != "f/p" else kind)
            continue
        palette = sns.color_palette("viridis", sub.p_bin.nunique())
        for color, (_, grp) in zip(palette, sub.groupby("p_bin")):
            grp = grp[grp.pdf > 0]
            ax.loglog(grp.x, grp.pdf, "o-", ms=3, color=color, label=f"p = {grp.p_mean.iloc[0]:.3g}")
        if kind != "f/p" and "u_lo" in col:
            ax.axvspan(col["u_lo"], col["u_hi"], color="0.9", zorder=0, label="collapse window")
        ax.legend(fontsize=7)
    axes[0].set(xlabel="f / p (dimensionless)", ylabel="P(f / p)", title="flow: contact forces")
    if "kappa" in col:
        axes[1].set(xlabel=f"f / (p delta z^kappa), kappa = {col['kappa']:.2f} "
                    f"[{col['ci_low']:.2f}, {col['ci_high']:.2f}]", ylabel="P(f / p)",
                    title=f"fitted collapse, chi = {col['chi']:.2f} "
                    f"[{col['chi_ci_low']:.2f}, {col['chi_ci_high']:.2f}]")
    axes[2].set(xlabel="f / (p delta z) (kappa = 1)", ylabel="P(f / p)", title="the paper's rescaling")
    for ax, letter in zip(axes, "abc"):
        _label(ax, letter)
    return fig


def jamming_strains(inputs: dict) -> plt.Figure:
    """a: outcome fractions per (D, N, phi), stacked from the fraction jammed after min_strain
    (with its 95 % interval); b: the fraction of runs jammed by strain gamma (empirical CDF)."""
    from jamflow.core.table_files import read_csv_meta

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4.6))
    table, meta = read_csv_meta(inputs["table"])
    if table.empty:
        _empty(a, "no shear-jam runs")
        _empty(b, "no shear-jam runs")
        return fig
    labels = [f"{int(r.dim)}D N={int(r.n)}\nphi={r.phi:g} ({int(r.runs)})" for r in table.itertuples()]
    bottom = np.zeros(len(table))
    colors = {"jammed": "C0", "jammed_early": "0.65", "unjammed": "C3", "failed": "k"}  # jammed at the bottom
    for outcome, color in colors.items():
        values = table[f"fraction_{outcome}"].to_numpy()
        a.bar(labels, values, bottom=bottom, color=color, label=outcome.replace("_", " "))
        if outcome == "jammed":  # its 95 % interval, on the axis's scale
            yerr = np.clip([values - table.jammed_ci_low, table.jammed_ci_high - values], 0, None)
            a.errorbar(labels, values, yerr=yerr, fmt="none", ecolor="k", capsize=3, lw=0.8)
        bottom += values
    a.set(ylabel="fraction of runs", ylim=(0, 1.05), title="shear-jam outcomes (runs in brackets)")
    a.tick_params(axis="x", labelsize=7)
    a.legend(fontsize=7)
    min_strain, max_strain = float(meta["min_strain"]), float(meta["max_strain"])
    for r, label in zip(table.itertuples(), labels):
        strains = np.sort([float(x) for x in str(r.jam_strains).split(";") if x and x != "nan"])
        if strains.size:
            frac = np.arange(1, strains.size + 1) / r.runs
            b.step(np.r_[0.0, strains, max_strain], np.r_[0.0, frac, frac[-1]], where="post",
                   label=label.replace("\n", " "))
    b.axvline(min_strain, color="0.4", ls="--", lw=0.8, label=f"min_strain = {min_strain:g}")
    b.set(xlabel="strain gamma from the isotropic start (dimensionless)", ylabel="fraction of runs jammed by gamma",
          xlim=(0, max_strain), ylim=(0, 1.05), title="jamming strain distribution")
    b.legend(fontsize=6)
    _label(a, "a")
    _label(b, "b")
    return fig


def finite_size(inputs: dict) -> plt.Figure:
    """Each quantity of the finite-size table against 1/N, constructed and flow apart, with its
    95 % interval; the paper's value at N = 1000 as a star."""
    from jamflow.analysis.finite_size import PAPER_N, PAPER_VALUES

    table = read_table(inputs["table"])
    quantities = list(PAPER_VALUES)
    fig, axes = plt.subplots(2, 3, figsize=(12, 7))
    markers = {"jammed": "o", "jammed, eq. 6": "D", "constructed": "s", "flow": "^"}
    for ax, quantity in zip(axes.ravel(), quantities):
        sub = table[table.quantity == quantity] if not table.empty else table
        ax.plot([1.0 / PAPER_N], [PAPER_VALUES[quantity]], "*", color="k", ms=12, label="paper, 3D N = 1000")
        for (kind, dim), grp in (sub.groupby(["kind", "dim"]) if not sub.empty else []):
            yerr = np.clip([grp.value - grp.ci_low, grp.ci_high - grp.value], 0, None)  # NaN: no bar
            ax.errorbar(grp.inv_n, grp.value, yerr=yerr, fmt=markers.get(kind, "o"), capsize=3,
                        label=f"{kind}, {int(dim)}D")
        if sub.empty:
            _empty(ax, quantity)
        ax.set_xscale("log")
        ax.set(xlabel="1 / N", ylabel="exponent" if "~" in quantity else quantity, title=quantity)
        ax.legend(fontsize=6)
    return fig


FIGURES = {"fig1": fig1, "fig2": fig2, "fig3": fig3, "fig4": fig4, "jamming_strains": jamming_strains,
           "finite_size": finite_size}


def draw(name: str, inputs: dict, cfg: dict, pdf, png) -> None:
    """Draw figure ``name`` and save it as PDF and PNG with provenance."""
    sns.set_theme(style="ticks", context="paper")
    fig = FIGURES[name](inputs)
    meta = provenance_meta(cfg)
    foot = provenance_line(meta)
    fig.text(0.01, 0.005, foot, fontsize=5, color="0.5")
    fig.tight_layout(rect=(0, 0.02, 1, 1))
    for path in (pdf, png):
        Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(pdf, metadata={"Title": f"jamflow {name}", "Subject": json.dumps(meta), "Keywords": foot})
    fig.savefig(png, dpi=150, metadata={"Title": f"jamflow {name}", "Description": json.dumps(meta)})
    plt.close(fig)
