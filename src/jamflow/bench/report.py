"""Markdown tables and figures of ``results/benchmarks/`` from the measured CSV tables.

Drawing is kept apart from measuring (``jamflow.bench.cli``): changing a
figure redraws it from the tables without rerunning a timed benchmark. Each
function takes the tables (``pandas.DataFrame``), the benchmarks config and the
provenance of the measurement (the CSV header), and writes ``<stem>.md`` and,
where there is a figure, ``<stem>.pdf`` / ``<stem>.png``, all atomically.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

FLOW_LABELS = {"err_p": "mean p", "err_mu": "mean mu", "err_z_all": "mean z_all"}
JAM_LABELS = {"err_jam_strain": "jamming strain", "err_mu_star": "mu*"}
FOOT_KEYS = ("git_commit", "config_hash", "machine", "date")


# ----------------------------------------------------------------------------- writing

def markdown(df: pd.DataFrame, cols=None) -> str:
    """``df`` (the columns ``cols`` that exist) as a Markdown table, 3 significant digits."""
    show = df[[c for c in cols if c in df]] if cols else df
    return show.to_markdown(index=False, floatfmt=".3g")


def write_md(stem: Path, title: str, body: str, meta: dict) -> None:
    from jamflow.core.table_files import provenance_line, write_text

    foot = provenance_line(meta)
    write_text(Path(stem).with_suffix(".md"), f"## {title}\n\n{body.strip()}\n\nprovenance: {foot}\n")


def save_figure(fig, stem: Path, meta: dict) -> None:
    """PDF and PNG of ``fig`` next to ``stem``, atomically, provenance in the footer and metadata."""
    import matplotlib.pyplot as plt

    from jamflow.core.atomic import atomic_write

    foot = ", ".join(f"{k}={meta[k]}" for k in FOOT_KEYS if k in meta)
    fig.text(0.01, 0.005, foot, fontsize=5, color="0.5")
    fig.tight_layout(rect=(0, 0.02, 1, 1))
    desc = json.dumps(meta)
    stem = Path(stem)
    atomic_write(stem.with_suffix(".pdf"), lambda tmp: fig.savefig(tmp, format="pdf", metadata={"Subject": desc}))
    atomic_write(stem.with_suffix(".png"), lambda tmp: fig.savefig(tmp, format="png", dpi=150,
                                                                     metadata={"Description": desc}))
    plt.close(fig)


def _figure(ncols: int, nrows: int = 1, size=(4.2, 3.3)):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(nrows, ncols, figsize=(size[0] * ncols, size[1] * nrows), squeeze=False)
    return fig, axes.ravel()


def _log_axes(ax) -> None:
    """Log-log axes; minor ticks at 2 and 5 per decade with short labels."""
    from matplotlib.ticker import FuncFormatter, LogLocator

    ax.set_xscale("log")
    ax.set_yscale("log")
    for axis in (ax.xaxis, ax.yaxis):
        axis.set_minor_locator(LogLocator(subs=(2.0, 5.0)))
        axis.set_minor_formatter(FuncFormatter(lambda v, _: f"{v:.3g}"))
        axis.set_tick_params(which="minor", labelsize=6)


# ----------------------------------------------------------------------------- 1. accuracy

def with_cpu_vs_default(summary: pd.DataFrame) -> pd.DataFrame:
    """summary plus cpu_vs_default: CPU time over that of the default setting of the same sweep."""
    default_cpu = summary[summary.default].set_index(["kind", "sweep"]).cpu_s
    ref = default_cpu.reindex(pd.MultiIndex.from_frame(summary[["kind", "sweep"]])).to_numpy()
    return summary.assign(cpu_vs_default=summary.cpu_s.to_numpy() / ref)


def accuracy(summary: pd.DataFrame, cfg: dict, meta: dict, stem) -> None:
    """Markdown and figure of the accuracy sweep (``benchmarking.accuracy_summary``)."""
    acc = cfg["accuracy"]
    summary = with_cpu_vs_default(summary)
    fl, jm = acc["flow"], acc["jam"]
    cols = lambda labels: ["sweep", "value", "default", *[f"{s}_{c}" for c in labels for s in ("max", "med")],  # noqa: E731
                           "cpu_s", "cpu_vs_default", "events", "deterministic"]
    body = (f"Largest (max_) and median (med_) relative error over seeds against the finest (smallest) setting "
            f"of each sweep (that reference "
            f"row is exactly 0), CPU seconds summed over the seeds, each the minimum of {acc['repeats']} repeats; "
            "every other EngineConfig setting at its default; `default` marks the shipped setting; "
            "`deterministic`: the repeats gave bit-identical observables.\n\n"
            f"**Flow** (D = {fl['dim']}, N = {fl['n']}, phi = {fl['phi']}, seeds {fl['seeds']}): means over "
            f"{fl['samples'] + 1} snapshots in strain [{fl['transient']:g}, {fl['transient'] + fl['window']:g}] "
            "(a short window: the dynamics is chaotic, a long one would measure sampling noise); "
            "z_all = 2 Nc / N over the force-carrying contacts of all particles.\n\n"
            + markdown(summary[summary.kind == "flow"], cols(FLOW_LABELS))
            + f"\n\n**Shear jamming** (D = {jm['dim']}, N = {jm['n']}, phi = {jm['phi']}, seeds {jm['seeds']}, "
            f"up to strain {jm['max_strain']}):\n\n" + markdown(summary[summary.kind == "jam"], cols(JAM_LABELS)))
    write_md(stem, "Engine accuracy against CPU time", body, meta)
    sweeps = list(dict.fromkeys(summary.sweep))
    fig, axes = _figure(2, len(sweeps))
    for row, sweep in enumerate(sweeps):
        for col, (kind, labels) in enumerate((("flow", FLOW_LABELS), ("jam", JAM_LABELS))):
            ax = axes[2 * row + col]
            d = summary[(summary.kind == kind) & (summary.sweep == sweep)]
            for c, label in labels.items():
                ok = d[(d[f"max_{c}"] > 0) & np.isfinite(d[f"max_{c}"])]
                line, = ax.plot(ok.cpu_s, ok[f"max_{c}"], "o-", label=label)
                for _, r in ok.iterrows():
                    ax.annotate(f"{r.value:g}", (r.cpu_s, r[f"max_{c}"]), fontsize=6, xytext=(3, 3),
                                textcoords="offset points")
                dflt = ok[ok.default]
                ax.plot(dflt.cpu_s, dflt[f"max_{c}"], "s", mfc="none", mec="k", ms=11)
                if f"med_{c}" in d:
                    med = d[(d[f"med_{c}"] > 0) & np.isfinite(d[f"med_{c}"])]
                    ax.plot(med.cpu_s, med[f"med_{c}"], ".--", color=line.get_color(), lw=0.8, alpha=0.7)
            for _, r in d[d.reference].iterrows():
                ax.axvline(r.cpu_s, color="0.6", ls=":", lw=1)
            _log_axes(ax)
            ax.set_xlabel(f"CPU time summed over {int(d.seeds.max()) if len(d) else 0} seed(s) [s]")
            ax.set_ylabel("largest relative error over seeds [-]")
            unit = " [d]" if sweep in ("max_displacement", "gap_tol") else ""
            ax.set_title(f"{kind}: sweep of {sweep}{unit}", fontsize=8)
            ax.text(0.98, 0.02, "solid: max over seeds, dashed: median\nsquare: default; dotted: reference (error 0)",
                    transform=ax.transAxes,
                    ha="right", va="bottom", fontsize=6, color="0.4")
            if ax.lines:
                ax.legend(fontsize=7, loc="upper right")
    save_figure(fig, stem, meta)


# ----------------------------------------------------------------------------- 2. solver

def solver(df: pd.DataFrame, cfg: dict, meta: dict, stem) -> None:
    """Markdown and figure of the factor-reuse comparison (``benchmarking.solver_comparison`` rows)."""
    body = ("EngineConfig(reuse_factor=False) (a fresh factorisation for every linear solve) against the factor "
            "cache (reuse_factor=True, the default): the same seed sheared over the same window "
            f"[warmup, warmup + strain]. CPU ms per event, minimum of {cfg['solver']['repeats']} repeats; max_dx: "
            "largest distance [d] between the same particle at the end of the two runs.\n\n"
            + markdown(df, ["dim", "n", "phi", "seed", "warmup", "strain", "events_fresh", "events_reuse", "max_dx",
                            "ms_per_event_fresh", "ms_per_event_reuse", "speedup"]))
    write_md(stem, "Solver strategy: factor reuse against fresh factorisations", body, meta)
    fig, (ax,) = _figure(1, size=(6, 3.3))
    pos = np.arange(len(df))
    ax.bar(pos - 0.2, df.ms_per_event_fresh, 0.4, label="fresh factorisation")
    ax.bar(pos + 0.2, df.ms_per_event_reuse, 0.4, label="factor reuse (default)")
    for p, r in zip(pos, df.itertuples()):
        ax.annotate(f"{r.speedup:.2f}x", (p, max(r.ms_per_event_fresh, r.ms_per_event_reuse)), ha="center",
                    fontsize=7, xytext=(0, 2), textcoords="offset points")
    ax.set_xticks(pos, [f"D{r.dim} N{r.n}\nseed {r.seed}" for r in df.itertuples()], fontsize=7)
    ax.set_yscale("log")
    ax.set_ylabel("CPU time per event [ms]")
    ax.legend(fontsize=7)
    save_figure(fig, stem, meta)


# ----------------------------------------------------------------------------- 3. statistics

def statistics(widths: pd.DataFrame, extra: pd.DataFrame, cfg: dict, meta: dict, stem) -> None:
    """Markdown and figure of the CI widths against subsample size and their extrapolation."""
    st = cfg["statistics"]
    units = json.loads(meta.get("units", "{}"))
    unit_line = ", ".join(f"{k}: {v}" for k, v in units.items()) or "none"
    body = (f"Scene `{meta.get('scene')}`. Each Table 1 exponent refitted exactly as the workflow fits it "
            f"(`aggregate.scaling`, `forces.tail_fit`) on random subsets of the independent units ({unit_line}: "
            "jammed states for the constructed configurations and theta, runs for flow), "
            f"{st['subsets']} subsets per size; 95 % group-bootstrap CI with {meta.get('n_boot')} resamples. "
            "width = ci_high - ci_low, median (and quartiles) over the subsets.\n\n"
            + markdown(widths, ["quantity", "n", "width_median", "width_q25", "width_q75", "exponent_mean",
                                "exponent_sd", "subsets"])
            + "\n\nExtrapolation with width = c / sqrt(n) (c fitted to the medians; free_slope: the measured "
            f"log-log slope, -0.5 if the CI shrinks like n^-1/2): the width at n = {st['n_ref']} (the paper's number "
            "of states) and the number of units needed for each target width.\n\n"
            + (markdown(extra) if len(extra) else "(no quantity could be fitted)"))
    write_md(stem, "Statistics: CI width of the Table 1 exponents against the number of states", body, meta)
    groups = sorted({q.split(":")[0] for q in widths.quantity}) or ["(no data)"]
    fig, axes = _figure(len(groups))
    c_of = extra.set_index("quantity").c_sqrt_n if len(extra) else pd.Series(dtype=float)
    for ax, group in zip(axes, groups):
        for q, g in widths[widths.quantity.str.split(":").str[0] == group].groupby("quantity"):
            line, = ax.plot(g.n, g.width_median, "o", label=q.split(": ")[-1])
            ax.vlines(g.n, g.width_q25, g.width_q75, color=line.get_color(), lw=1)
            if q in c_of:
                n = np.geomspace(g.n.min(), max(st["n_ref"], g.n.max()), 30)
                ax.plot(n, c_of[q] / np.sqrt(n), "--", color=line.get_color(), lw=0.8)
        _log_axes(ax)
        ax.set_xlabel("independent states or runs, n [-]")
        ax.set_ylabel("95 % CI width of the exponent [-]")
        ax.set_title(f"{group} (dashed: c n^-1/2)", fontsize=8)
        if ax.lines:
            ax.legend(fontsize=6)
        else:
            ax.text(0.5, 0.5, "no data", ha="center", transform=ax.transAxes)
    save_figure(fig, stem, meta)


# ----------------------------------------------------------------------------- 4. scaling

SCALING_YLABELS = {"s_per_strain": "CPU time per unit strain [s]", "ms_per_event_cpu": "CPU time per event [ms]",
                   "events_per_strain": "events per unit strain [-]"}


def scaling(table: pd.DataFrame, expo: pd.DataFrame, cfg: dict, meta: dict, stem) -> None:
    """Markdown and figure of the cost against N (``benchmarking.scaling_point`` rows, ``growth_exponents``)."""
    sc = cfg["scaling"]
    body = (f"Flow from the isotropic start (seed {sc['seed']}), warm-up to strain {sc['warmup']} (untimed), then "
            f"{sc['windows']} consecutive windows of at least strain {sc['strain']} and {sc['min_events']} events. "
            "ms_per_event_cpu: CPU ms per collision event, minimum over the windows; events_per_strain: pooled; "
            "s_per_strain = ms_per_event_cpu x events_per_strain / 1000 (CPU s per unit strain). warmup_cut / "
            "window_cut: a wall-time cap stopped the warm-up (still in the start transient: events_per_strain "
            "too high) or the window.\n\n"
            + markdown(table, ["dim", "n", "phi", "warmup", "warmup_cut", "strain", "events", "events_per_strain",
                               "ms_per_event_cpu", "s_per_strain", "solve_share", "window_cut"])
            + "\n\nGrowth exponents a of metric = c N^a (least squares in log-log over the sizes; 95 % Student-t "
            "interval of the slope):\n\n" + markdown(expo))
    write_md(stem, "Scaling: cost per event and per unit strain against N", body, meta)
    fig, axes = _figure(3)
    for ax, (metric, ylabel) in zip(axes, SCALING_YLABELS.items()):
        for dim, g in table.groupby("dim"):
            line, = ax.plot(g.n, g[metric], "o", label=f"D = {dim}")
            e = expo[(expo.dim == dim) & (expo.metric == metric)]
            if len(e):
                n = np.geomspace(g.n.min(), g.n.max(), 20)
                ax.plot(n, e.prefactor.iloc[0] * n ** e.exponent.iloc[0], "--", color=line.get_color(),
                        label=f"N^{e.exponent.iloc[0]:.2f}")
        _log_axes(ax)
        ax.set_xlabel("particles N [-]")
        ax.set_ylabel(ylabel)
        ax.legend(fontsize=7)
    save_figure(fig, stem, meta)


# ----------------------------------------------------------------------------- 5. the stepped engine's front

def front_figure(cost: pd.DataFrame, trajectory: pd.DataFrame, meta: dict, stem) -> None:
    """The run-time-versus-error front (jamflow.bench.stepped_front): (a) CPU s per unit strain
    against N, exact engine (step 0) and each strain step, with growth exponents; (b) rms position
    error after each checked strain against the step, exact engine at its default caps as a line."""
    fig, (a, b) = _figure(2)
    for step, g in cost.groupby("step"):
        g = g.sort_values("n")
        slope = np.polyfit(np.log(g.n), np.log(g.cpu_per_strain), 1)[0] if len(g) > 1 else np.nan
        label = "exact" if step == 0 else f"stepped {step:g}"
        a.plot(g.n, g.cpu_per_strain, "o-" if step == 0 else "s--", label=f"{label} (N^{slope:.2f})")
    _log_axes(a)
    a.set_xlabel("particles N [-]")
    a.set_ylabel("CPU per unit strain [s]")
    a.legend(fontsize=7)
    for (n, strain), g in trajectory.groupby(["n", "strain"]):
        stepped = g[g.step > 0].sort_values("step")
        line, = b.plot(stepped.step, stepped.rms, "o-", label=f"N = {n}, strain {strain:g}")
        exact = g[g.step == 0]
        if len(exact):
            b.axhline(exact.rms.iloc[0], color=line.get_color(), ls=":", lw=0.8)
    _log_axes(b)
    b.set_xlabel("strain step [strain]")
    b.set_ylabel("rms position error [d]")
    b.legend(fontsize=7, title="dotted: exact engine, default caps", title_fontsize=6)
    save_figure(fig, stem, meta)


# ----------------------------------------------------------------------------- index

def index(md_paths, config_name: str, out) -> None:
    """One Markdown page gathering the parts' Markdown (the files that exist; missing ones named)."""
    from jamflow.core.table_files import write_text

    parts = [Path(p).read_text().strip() for p in md_paths if Path(p).is_file()]
    missing = [str(p) for p in md_paths if not Path(p).is_file()]
    head = ("# jamflow benchmarks\n\nGenerated by `snakemake --cores 2 benchmarks` from "
            f"`{config_name}`; figures (PDF, PNG) next to each table. Timings on a shared machine vary up to "
            "2x: every time is the minimum of repeats.\n")
    tail = f"\n\n(missing: {', '.join(missing)})\n" if missing else "\n"
    write_text(out, head + "\n\n" + "\n\n".join(parts) + tail)
