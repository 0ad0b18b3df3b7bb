"""``python -m jamflow.benchmark_cli <part>``: the steps of the ``benchmarks`` target.

Parts: accuracy, solver, statistics, scaling-point, scaling, index. Each writes
``<stem>.csv`` (``# key: value`` provenance header), ``<stem>.md`` and, where it
draws one, ``<stem>.pdf`` / ``<stem>.png``; every file atomically. The numbers come
from ``jamflow.benchmarking``; this module reads the config, writes and draws.

The config is ``config/benchmarks.yaml`` (or the file named by the environment
variable JAMFLOW_BENCHMARKS_CONFIG), validated against
``workflow/schemas/benchmarks.schema.yaml``; a bad key or value is one line.
"""
from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from . import __version__
from . import workflow_config as wfc

SCHEMA = Path("workflow") / "schemas" / "benchmarks.schema.yaml"
CONFIG = Path("config") / "benchmarks.yaml"
CONFIG_ENV = "JAMFLOW_BENCHMARKS_CONFIG"
CODE_ROOT = Path(__file__).resolve().parents[2]


# ----------------------------------------------------------------------------- config, provenance

def config_path(root=CODE_ROOT) -> Path:
    """The benchmarks config: $JAMFLOW_BENCHMARKS_CONFIG, else config/benchmarks.yaml under root."""
    return Path(os.environ.get(CONFIG_ENV) or Path(root) / CONFIG)


def load_config(path, root=CODE_ROOT) -> dict:
    """The validated benchmarks config (schema defaults filled in); ConfigError (one line) otherwise."""
    from snakemake.utils import validate

    path = Path(path)
    if not path.is_file():
        raise wfc.ConfigError(f"{path}: benchmarks config not found")
    try:
        cfg = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as exc:
        raise wfc.ConfigError(f"{path}: not valid YAML ({str(exc).splitlines()[0]})") from None
    if not isinstance(cfg, dict):
        raise wfc.ConfigError(f"{path}: the benchmarks config must be a mapping")
    schema_path = Path(root) / SCHEMA
    try:
        validate(cfg, str(schema_path), set_default=True)
    except Exception:
        raise wfc.ConfigError(wfc._one_line(cfg, yaml.safe_load(schema_path.read_text()), str(path))) from None
    for k, ens in enumerate(cfg["scaling"]["ensembles"]):
        if ens["phi"] >= wfc.PHI_MAX[ens["dim"]]:
            raise wfc.ConfigError(f"{path}: scaling/ensembles/{k}: phi = {ens['phi']} is impossible in D = {ens['dim']}")
    return cfg


def scaling_points(cfg: dict) -> list[dict]:
    """[{dim, n, phi}] of the scaling sweep, in the order of the config."""
    return [{"dim": e["dim"], "n": n, "phi": e["phi"]} for e in cfg["scaling"]["ensembles"] for n in e["sizes"]]


def provenance(cfg: dict, path) -> dict:
    """jamflow version, git commit, config file and hash, machine, date (header of every table)."""
    return {"jamflow_version": __version__, "git_commit": wfc.git_commit(CODE_ROOT), "benchmarks_config": str(path),
            "config_hash": wfc.config_hash(cfg), "machine": f"{platform.machine()}, {os.cpu_count()} cores",
            "python": platform.python_version(), "date": datetime.date.today().isoformat()}


# ----------------------------------------------------------------------------- writing

def _write_table(stem: Path, suffix: str, df: pd.DataFrame, meta: dict) -> None:
    from .analysis_io import write_csv

    write_csv(stem.with_name(stem.name + suffix + ".csv"), df, meta)


def _markdown(df: pd.DataFrame, cols=None) -> str:
    show = df[[c for c in cols if c in df]] if cols else df
    return show.to_markdown(index=False, floatfmt=".3g")


def _write_md(stem: Path, title: str, body: str, meta: dict) -> None:
    from .aggregate import write_text

    foot = ", ".join(f"{k}={v}" for k, v in meta.items())
    write_text(stem.with_suffix(".md"), f"## {title}\n\n{body.strip()}\n\nprovenance: {foot}\n")


def _save_figure(fig, stem: Path, meta: dict) -> None:
    """PDF and PNG of ``fig`` next to ``stem``, atomically, provenance in the footer and metadata."""
    import matplotlib.pyplot as plt

    from .io import atomic_write

    foot = ", ".join(f"{k}={meta[k]}" for k in ("git_commit", "config_hash", "machine", "date"))
    fig.text(0.01, 0.005, foot, fontsize=5, color="0.5")
    fig.tight_layout(rect=(0, 0.02, 1, 1))
    desc = json.dumps(meta)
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


def _log(msg: str) -> None:
    print(msg, flush=True)


# ----------------------------------------------------------------------------- 1. accuracy

FLOW_LABELS = {"err_p": "mean p", "err_mu": "mean mu", "err_z_all": "mean z_all"}
JAM_LABELS = {"err_jam_strain": "jamming strain", "err_mu_star": "mu*"}


def cmd_accuracy(args, cfg, meta) -> int:
    from . import benchmarking as bm

    acc = cfg["accuracy"]
    bm.warm_engine()
    runs = pd.concat([bm.accuracy_runs(acc["flow"], acc["sweeps"], "flow", acc["repeats"], _log),
                      bm.accuracy_runs(acc["jam"], acc["sweeps"], "jam", acc["repeats"], _log)], ignore_index=True)
    summary = bm.accuracy_summary(runs)
    default_cpu = summary[summary.default].set_index(["kind", "sweep"]).cpu_s
    summary["cpu_vs_default"] = summary.cpu_s.to_numpy() / default_cpu.reindex(
        pd.MultiIndex.from_frame(summary[["kind", "sweep"]])).to_numpy()
    stem = Path(args.out)
    _write_table(stem, "", summary, meta)
    _write_table(stem, ".runs", runs, meta)
    fl, jm = acc["flow"], acc["jam"]
    body = (f"Largest relative error over seeds against the finest setting of each sweep (reference row: exactly 0), "
            f"CPU seconds summed over the seeds, each the minimum of {acc['repeats']} repeats. Every other "
            f"EngineConfig setting at its default; `default` marks the shipped setting.\n\n"
            f"**Flow** (D = {fl['dim']}, N = {fl['n']}, phi = {fl['phi']}, seeds {fl['seeds']}): means over "
            f"{fl['samples'] + 1} snapshots in strain [{fl['transient']}, {fl['transient'] + fl['window']}]; "
            f"z_all = 2 Nc / N over force-carrying contacts.\n\n"
            + _markdown(summary[summary.kind == "flow"], ["sweep", "value", "default", *[f"max_{c}" for c in FLOW_LABELS],
                                                          "cpu_s", "cpu_vs_default", "events", "deterministic"])
            + f"\n\n**Shear jamming** (D = {jm['dim']}, N = {jm['n']}, phi = {jm['phi']}, seeds {jm['seeds']}, "
            f"up to strain {jm['max_strain']}):\n\n"
            + _markdown(summary[summary.kind == "jam"], ["sweep", "value", "default", *[f"max_{c}" for c in JAM_LABELS],
                                                         "cpu_s", "cpu_vs_default", "events", "deterministic"]))
    _write_md(stem, "Engine accuracy against CPU time", body, meta)
    _accuracy_figure(summary, stem, meta)
    print(summary.to_string())
    return 0


def _accuracy_figure(summary: pd.DataFrame, stem: Path, meta: dict) -> None:
    sweeps = list(dict.fromkeys(summary.sweep))
    fig, axes = _figure(2, len(sweeps))
    for row, sweep in enumerate(sweeps):
        for col, (kind, labels) in enumerate((("flow", FLOW_LABELS), ("jam", JAM_LABELS))):
            ax = axes[2 * row + col]
            d = summary[(summary.kind == kind) & (summary.sweep == sweep)]
            for c, label in labels.items():
                ok = d[(d[f"max_{c}"] > 0) & np.isfinite(d[f"max_{c}"])]
                ax.plot(ok.cpu_s, ok[f"max_{c}"], "o-", label=label)
                for _, r in ok.iterrows():
                    ax.annotate(f"{r.value:g}", (r.cpu_s, r[f"max_{c}"]), fontsize=6, xytext=(3, 3),
                                textcoords="offset points")
                dflt = ok[ok.default]
                ax.plot(dflt.cpu_s, dflt[f"max_{c}"], "s", mfc="none", mec="k", ms=11)
            for _, r in d[d.reference].iterrows():
                ax.axvline(r.cpu_s, color="0.6", ls=":", lw=1)
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel(f"CPU time, {int(d.seeds.max()) if len(d) else 0} seeds [s]")
            ax.set_ylabel("largest relative error [-]")
            ax.set_title(f"{kind}: {sweep} (square: default, dotted: reference)", fontsize=8)
            if ax.lines:
                ax.legend(fontsize=7)
    _save_figure(fig, stem, meta)


# ----------------------------------------------------------------------------- 2. solver

def cmd_solver(args, cfg, meta) -> int:
    from . import benchmarking as bm

    sv = cfg["solver"]
    bm.warm_engine()
    rows = []
    for case in sv["cases"]:
        for seed in case["seeds"]:
            rows.append(bm.solver_comparison(case["dim"], case["n"], case["phi"], seed, case["warmup"],
                                             case["strain"], sv["repeats"]))
            _log(" ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in rows[-1].items()))
    df = pd.DataFrame(rows)
    stem = Path(args.out)
    _write_table(stem, "", df, meta)
    body = ("EngineConfig(reuse_factor=False) (a fresh factorisation for every linear solve) against the factor "
            "cache (reuse_factor=True, the default): the same seed sheared over the same window "
            f"[warmup, warmup + strain]. CPU ms per event, minimum of {sv['repeats']} repeats; max_dx: largest "
            "distance [d] between the same particle at the end of the two runs.\n\n"
            + _markdown(df, ["dim", "n", "phi", "seed", "warmup", "strain", "events_fresh", "events_reuse", "max_dx",
                             "ms_per_event_fresh", "ms_per_event_reuse", "speedup"]))
    _write_md(stem, "Solver strategy: factor reuse against fresh factorisations", body, meta)
    fig, (ax,) = _figure(1, size=(6, 3.3))
    labels = [f"D{r.dim} N{r.n}\nseed {r.seed}" for r in df.itertuples()]
    pos = np.arange(len(df))
    ax.bar(pos - 0.2, df.ms_per_event_fresh, 0.4, label="fresh factorisation")
    ax.bar(pos + 0.2, df.ms_per_event_reuse, 0.4, label="factor reuse (default)")
    for p, r in zip(pos, df.itertuples()):
        ax.annotate(f"{r.speedup:.2f}x", (p, max(r.ms_per_event_fresh, r.ms_per_event_reuse)), ha="center",
                    fontsize=7, xytext=(0, 2), textcoords="offset points")
    ax.set_xticks(pos, labels, fontsize=7)
    ax.set_yscale("log")
    ax.set_ylabel("CPU time per event [ms]")
    ax.legend(fontsize=7)
    _save_figure(fig, stem, meta)
    print(df.to_string())
    return 0


# ----------------------------------------------------------------------------- 3. statistics

def _jammed_samples(paths) -> dict:
    """{dim: {'ens/seedK': f0~ / <f0~> over the non-rattler contacts}} of jammed state files."""
    from .forces import jammed_contacts
    from .io import read_state

    out: dict = {}
    for path in paths:
        _, state = read_state(path)
        out.setdefault(state.dim, {})[f"{Path(path).parent.name}/{Path(path).stem}"] = jammed_contacts(state)[0]
    return out


def cmd_statistics(args, cfg, meta) -> int:
    from . import benchmarking as bm
    from .aggregate import load_config as load_scene_json, read_table

    st = cfg["statistics"]
    scene = load_scene_json(args.scene_config)
    if st["n_boot"]:
        scene["fits"]["n_boot"] = st["n_boot"]
    meta = meta | {"scene": scene["scene"], "scene_config_hash": wfc.config_hash(scene)}
    sources = bm.table1_sources(read_table(args.constructed), read_table(args.flow), _jammed_samples(args.jammed),
                                scene)
    parts, units = [], {}
    for name, (labels, fit) in sources.items():
        sizes = bm.size_grid(len(labels), st["n_min"], st["n_sizes"])
        units[name] = len(labels)
        _log(f"{name}: {len(labels)} independent units, subsample sizes {sizes}")
        parts.append(bm.subsample_fits(labels, fit, sizes, st["subsets"], st["seed"]).assign(source=name))
    fits = pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(columns=["quantity", "n", "width", "source"])
    widths = bm.ci_width_table(fits) if len(fits) else pd.DataFrame(columns=["quantity", "n", "width_median"])
    extra = bm.precision_extrapolation(widths, st["targets"], st["n_ref"])
    stem = Path(args.out)
    _write_table(stem, "", widths, meta)
    _write_table(stem, ".extrapolation", extra, meta)
    _write_table(stem, ".subsets", fits, meta)
    unit_line = ", ".join(f"{k}: {v}" for k, v in units.items()) or "none"
    body = (f"Scene `{scene['scene']}`. Each Table 1 exponent refitted on random subsets of the independent units "
            f"({unit_line}: jammed states for the constructed configurations and theta, runs for flow), "
            f"{st['subsets']} subsets per size, 95 % group-bootstrap CI ({scene['fits']['n_boot']} resamples) as in "
            "the workflow's fits. width = ci_high - ci_low, median over subsets.\n\n"
            + _markdown(widths, ["quantity", "n", "width_median", "width_q25", "width_q75", "exponent_mean",
                                 "exponent_sd", "subsets"])
            + f"\n\nExtrapolation with width = c / sqrt(n) (c fitted to the medians; free_slope: the measured "
            f"log-log slope, -0.5 when the CI shrinks like n^-1/2): the width at n = {st['n_ref']} (the paper's "
            "number of states) and the number of units needed for each target width.\n\n"
            + (_markdown(extra) if len(extra) else "(no quantity could be fitted)"))
    _write_md(stem, "Statistics: CI width of the Table 1 exponents against the number of states", body, meta)
    _statistics_figure(widths, extra, stem, meta, st["n_ref"])
    print(widths.to_string())
    print(extra.to_string())
    return 0


def _statistics_figure(widths: pd.DataFrame, extra: pd.DataFrame, stem: Path, meta: dict, n_ref: int) -> None:
    groups = sorted({q.split(":")[0] for q in widths.quantity}) or ["(no data)"]
    fig, axes = _figure(len(groups))
    c_of = extra.set_index("quantity").c_sqrt_n if len(extra) else pd.Series(dtype=float)
    for ax, group in zip(axes, groups):
        for q, g in widths[widths.quantity.str.split(":").str[0] == group].groupby("quantity"):
            line, = ax.plot(g.n, g.width_median, "o", label=q.split(": ")[-1])
            ax.vlines(g.n, g.width_q25, g.width_q75, color=line.get_color(), lw=1)
            if q in c_of:
                n = np.geomspace(g.n.min(), max(n_ref, g.n.max()), 30)
                ax.plot(n, c_of[q] / np.sqrt(n), "--", color=line.get_color(), lw=0.8)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("independent states or runs, n [-]")
        ax.set_ylabel("95 % CI width of the exponent [-]")
        ax.set_title(f"{group} (dashed: c n^-1/2)", fontsize=8)
        if ax.lines:
            ax.legend(fontsize=6)
        else:
            ax.text(0.5, 0.5, "no data", ha="center", transform=ax.transAxes)
    _save_figure(fig, stem, meta)


# ----------------------------------------------------------------------------- 4. scaling

def cmd_scaling_point(args, cfg, meta) -> int:
    from . import benchmarking as bm

    sc = cfg["scaling"]
    phi = next(e["phi"] for e in sc["ensembles"] if e["dim"] == args.dim and args.n in e["sizes"])
    bm.warm_engine()
    row = bm.scaling_point(args.dim, args.n, phi, sc["seed"], sc["warmup"], sc["strain"], sc["min_events"],
                           sc["windows"], sc.get("max_seconds", float("inf")),
                           sc.get("warmup_max_seconds", float("inf")))
    from .analysis_io import write_csv

    write_csv(args.out, pd.DataFrame([row]), meta)
    print(" ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in row.items()))
    return 0


def cmd_scaling(args, cfg, meta) -> int:
    from . import benchmarking as bm
    from .aggregate import read_table

    table = pd.concat([read_table(p) for p in args.points], ignore_index=True).sort_values(["dim", "n"])
    expo = bm.growth_exponents(table)
    stem = Path(args.out)
    _write_table(stem, "", table, meta)
    _write_table(stem, ".exponents", expo, meta)
    sc = cfg["scaling"]
    body = (f"Flow from the isotropic start (seed {sc['seed']}), warm-up to strain {sc['warmup']} (untimed), then "
            f"{sc['windows']} consecutive windows of at least strain {sc['strain']} and {sc['min_events']} events. "
            "ms_per_event: CPU ms per collision event, minimum over the windows; events_per_strain: pooled; "
            "s_per_strain = ms_per_event x events_per_strain (CPU s per unit strain). warmup_cut / window_cut: a "
            "wall-time cap stopped the warm-up (still in the start transient) or the window.\n\n"
            + _markdown(table, ["dim", "n", "phi", "warmup", "warmup_cut", "strain", "events", "events_per_strain",
                                "ms_per_event_cpu", "s_per_strain", "solve_share", "window_cut"])
            + "\n\nGrowth exponents, metric = c N^a (least squares in log-log over the sizes; CI: bootstrap over "
            "the sizes):\n\n" + _markdown(expo))
    _write_md(stem, "Scaling: cost per event and per unit strain against N", body, meta)
    fig, axes = _figure(3)
    ylabels = {"s_per_strain": "CPU time per unit strain [s]", "ms_per_event_cpu": "CPU time per event [ms]",
               "events_per_strain": "events per unit strain [-]"}
    for ax, (metric, ylabel) in zip(axes, ylabels.items()):
        for dim, g in table.groupby("dim"):
            line, = ax.plot(g.n, g[metric], "o", label=f"D = {dim}")
            e = expo[(expo.dim == dim) & (expo.metric == metric)]
            if len(e):
                n = np.geomspace(g.n.min(), g.n.max(), 20)
                ax.plot(n, e.prefactor.iloc[0] * n ** e.exponent.iloc[0], "--", color=line.get_color(),
                        label=f"N^{e.exponent.iloc[0]:.2f}")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("particles N [-]")
        ax.set_ylabel(ylabel)
        ax.legend(fontsize=7)
    _save_figure(fig, stem, meta)
    print(table.to_string())
    print(expo.to_string())
    return 0


# ----------------------------------------------------------------------------- index

def cmd_index(args, cfg, meta) -> int:
    """One Markdown page gathering the parts' Markdown tables (the files that exist)."""
    from .aggregate import write_text

    parts = [Path(p).read_text().strip() for p in args.md if Path(p).is_file()]
    missing = [p for p in args.md if not Path(p).is_file()]
    head = ("# jamflow benchmarks\n\nGenerated by `snakemake --cores 2 benchmarks` from "
            f"`{meta['benchmarks_config']}`; figures (PDF, PNG) next to each table. Timings on a shared machine "
            "vary up to 2x: every time is the minimum of repeats.\n")
    tail = f"\n\n(missing: {', '.join(missing)})\n" if missing else "\n"
    write_text(args.out, head + "\n\n" + "\n\n".join(parts) + tail)
    return 0


# ----------------------------------------------------------------------------- command line

def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m jamflow.benchmark_cli", description=__doc__.splitlines()[0])
    parser.add_argument("--config", help=f"benchmarks config (default: ${CONFIG_ENV} or {CONFIG})")
    sub = parser.add_subparsers(dest="part", required=True)
    for name, func, helptext in (("accuracy", cmd_accuracy, "engine error against CPU time (step cap, gap_tol)"),
                                 ("solver", cmd_solver, "factor reuse against fresh factorisations"),
                                 ("scaling", cmd_scaling, "gather scaling points, fit growth exponents")):
        p = sub.add_parser(name, help=helptext)
        p.add_argument("--out", required=True, help="output stem: writes <stem>.csv, .md, .pdf, .png")
        p.set_defaults(func=func)
    p.add_argument("--points", nargs="+", required=True, help="CSV files of scaling-point")
    p = sub.add_parser("statistics", help="CI width of the Table 1 exponents against the number of states")
    p.add_argument("--scene-config", required=True, help="results/<scene>/config.json")
    p.add_argument("--constructed", required=True, help="results/<scene>/tables/constructed.csv")
    p.add_argument("--flow", required=True, help="results/<scene>/tables/flow.csv")
    p.add_argument("--jammed", nargs="*", default=[], help="state files of the jammed runs")
    p.add_argument("--out", required=True)
    p.set_defaults(func=cmd_statistics)
    p = sub.add_parser("scaling-point", help="cost of one (D, N) flow window")
    p.add_argument("--dim", type=int, required=True)
    p.add_argument("--n", type=int, required=True)
    p.add_argument("--out", required=True, help="CSV of one row")
    p.set_defaults(func=cmd_scaling_point)
    p = sub.add_parser("index", help="gather the Markdown tables into one page")
    p.add_argument("--md", nargs="*", default=[])
    p.add_argument("--out", required=True)
    p.set_defaults(func=cmd_index)
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    path = Path(args.config) if args.config else config_path()
    try:
        cfg = load_config(path)
        if args.part == "scaling-point" and not any(p["dim"] == args.dim and p["n"] == args.n
                                                    for p in scaling_points(cfg)):
            raise wfc.ConfigError(f"{path}: D = {args.dim}, N = {args.n} is not in scaling/ensembles")
        return args.func(args, cfg, provenance(cfg, path))
    except (wfc.ConfigError, ValueError, RuntimeError, OSError) as exc:
        print(f"jamflow: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
