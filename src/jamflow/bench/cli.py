"""``jamflow bench <step>``: the steps of the ``benchmarks`` target.

Measuring steps (accuracy, solver, statistics, scaling-point) write CSV tables
with a ``# key: value`` provenance header; ``report <part>`` turns the tables into
``<stem>.md`` and ``<stem>.pdf`` / ``.png`` (``jamflow.bench.report``), so that
a figure can be redrawn without rerunning a timed benchmark; ``index`` gathers the
Markdown. Every file is written atomically. The numbers come from
``jamflow.bench.measure``; this module reads the config and writes.

The config is ``config/benchmarks.yaml`` (or the file named by the environment
variable JAMFLOW_BENCHMARKS_CONFIG), validated against
``workflow/schemas/benchmarks.schema.yaml``; a bad key or value is one line.
"""
from __future__ import annotations

import datetime
import json
import os
import platform
from pathlib import Path
from typing import TYPE_CHECKING

from jamflow.core.provenance import CODE_ROOT, config_hash, provenance
from jamflow.engine.blas_threads import pinned_blas
from jamflow.pipeline import scenes

SCHEMA = Path("workflow") / "schemas" / "benchmarks.schema.yaml"
CONFIG = Path("config") / "benchmarks.yaml"
CONFIG_ENV = "JAMFLOW_BENCHMARKS_CONFIG"

if TYPE_CHECKING:
    import pandas as pd


# ----------------------------------------------------------------------------- config, provenance

def config_path(root=CODE_ROOT) -> Path:
    """The benchmarks config: $JAMFLOW_BENCHMARKS_CONFIG, else config/benchmarks.yaml under root."""
    return Path(os.environ.get(CONFIG_ENV) or Path(root) / CONFIG)


def load_config(path, root=CODE_ROOT) -> dict:
    """The validated benchmarks config (schema defaults filled in); ConfigError (one line)
    otherwise. The accuracy sweeps may only name EngineConfig's user settings."""
    from jamflow.engine.settings import user_settings

    path = Path(path)
    cfg = scenes.read_yaml(path, "the benchmarks config")
    scenes.validate_config(cfg, Path(root) / SCHEMA, str(path))
    settings = {f.name for f in user_settings()}
    unknown = sorted(set(cfg["accuracy"]["sweeps"]) - settings)
    if unknown:
        raise scenes.ConfigError(f"{path}: accuracy/sweeps: {', '.join(unknown)} not an engine setting "
                              f"(allowed: {', '.join(sorted(settings))})")
    for k, ens in enumerate(cfg["scaling"]["ensembles"]):
        if ens["phi"] >= scenes.PHI_MAX[ens["dim"]]:
            raise scenes.ConfigError(f"{path}: scaling/ensembles/{k}: phi = {ens['phi']} is impossible "
                                  f"in D = {ens['dim']}")
    return cfg


def scaling_points(cfg: dict) -> list[dict]:
    """[{dim, n, phi}] of the scaling sweep, in the order of the config."""
    return [{"dim": e["dim"], "n": n, "phi": e["phi"]} for e in cfg["scaling"]["ensembles"] for n in e["sizes"]]


def run_provenance(cfg: dict, path) -> dict:
    """jamflow version, git commit, config file and hash, machine, date (header of every table)."""
    return provenance(config=cfg) | {"benchmarks_config": str(path),
                                     "machine": f"{platform.machine()}, {os.cpu_count()} cores",
                                     "python": platform.python_version(), "date": datetime.date.today().isoformat()}


# ----------------------------------------------------------------------------- measuring

def _csv(stem, suffix: str = "") -> Path:
    return Path(str(stem) + suffix + ".csv")


def _write(path, df: pd.DataFrame, meta: dict) -> None:
    from jamflow.core.table_files import write_csv

    write_csv(path, df, meta)


def _log(msg: str) -> None:
    print(msg, flush=True)


def cmd_accuracy(args, cfg, meta) -> int:
    """Accuracy sweep: <stem>.csv (per setting), <stem>.runs.csv (per run)."""
    import pandas as pd

    from jamflow.bench import measure

    acc = cfg["accuracy"]
    measure.warm_engine()
    runs = pd.concat([measure.accuracy_runs(acc["flow"], acc["sweeps"], "flow", acc["repeats"], _log),
                      measure.accuracy_runs(acc["jam"], acc["sweeps"], "jam", acc["repeats"], _log)], ignore_index=True)
    summary = measure.accuracy_summary(runs)
    _write(_csv(args.out, ".runs"), runs, meta | {"table": "accuracy runs"})
    _write(_csv(args.out), summary, meta | {"table": "accuracy"})
    print(summary.to_string())
    return 0


def cmd_solver(args, cfg, meta) -> int:
    """Factor reuse against fresh factorisations: <stem>.csv, one row per case and seed."""
    import pandas as pd

    from jamflow.bench import measure

    sv = cfg["solver"]
    measure.warm_engine()
    rows = []
    for case in sv["cases"]:
        for seed in case["seeds"]:
            rows.append(measure.solver_comparison(case["dim"], case["n"], case["phi"], seed, case["warmup"],
                                             case["strain"], sv["repeats"]))
            _log(" ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in rows[-1].items()))
    _write(_csv(args.out), pd.DataFrame(rows), meta | {"table": "solver"})
    return 0


def _jammed_samples(paths) -> dict:
    """{dim: {'ens/seedK': f0~ / <f0~> over the non-rattler contacts}} of jammed state files."""
    from jamflow.analysis.forces import jammed_contacts
    from jamflow.core.state_file import read_state

    out: dict = {}
    for path in paths:
        _, state = read_state(path)
        out.setdefault(state.dim, {})[f"{scenes.ensemble_of(path)}/{Path(path).stem}"] = jammed_contacts(state)[0]
    return out


def cmd_statistics(args, cfg, meta) -> int:
    """CI widths against subsample size: <stem>.csv, <stem>.extrapolation.csv, <stem>.subsets.csv."""
    import pandas as pd

    from jamflow.bench import measure
    from jamflow.core.table_files import read_scene_json as load_scene_json
    from jamflow.core.table_files import read_table

    st = cfg["statistics"]
    scene = load_scene_json(args.scene_config)
    if st["n_boot"]:
        scene["fits"]["n_boot"] = st["n_boot"]
    sources = measure.table1_sources(read_table(args.constructed), read_table(args.flow), _jammed_samples(args.jammed),
                                scene)
    parts, units = [], {}
    for name, (labels, fit) in sources.items():
        sizes = measure.size_grid(len(labels), st["n_min"], st["n_sizes"])
        units[name] = len(labels)
        _log(f"{name}: {len(labels)} independent units, subsample sizes {sizes}")
        parts.append(measure.subsample_fits(labels, fit, sizes, st["subsets"], st["seed"]).assign(source=name))
    fits = pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(columns=["quantity", "n", "width", "source"])
    widths = measure.ci_width_table(fits) if len(fits) else pd.DataFrame(columns=["quantity", "n", "width_median"])
    extra = measure.precision_extrapolation(widths, st["targets"], st["n_ref"])
    meta = meta | {"scene": scene["scene"], "scene_config_hash": config_hash(scene),
                   "n_boot": scene["fits"]["n_boot"], "units": json.dumps(units)}
    _write(_csv(args.out, ".subsets"), fits, meta | {"table": "statistics subsets"})
    _write(_csv(args.out, ".extrapolation"), extra, meta | {"table": "statistics extrapolation"})
    _write(_csv(args.out), widths, meta | {"table": "statistics"})
    print(widths.to_string())
    print(extra.to_string())
    return 0


def cmd_scaling_point(args, cfg, meta) -> int:
    """Cost of one (D, N) flow window: a CSV of one row."""
    import pandas as pd

    from jamflow.bench import measure

    sc = cfg["scaling"]
    phi = next(e["phi"] for e in sc["ensembles"] if e["dim"] == args.dim and args.n in e["sizes"])
    measure.warm_engine()
    row = measure.scaling_point(args.dim, args.n, phi, sc["seed"], sc["warmup"], sc["strain"], sc["min_events"],
                           sc["windows"], sc.get("max_seconds", float("inf")),
                           sc.get("warmup_max_seconds", float("inf")))
    _write(args.out, pd.DataFrame([row]), meta | {"table": "scaling point"})
    print(" ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in row.items()))
    return 0


# ----------------------------------------------------------------------------- reporting

REPORT_INPUTS = {"accuracy": ("accuracy",), "solver": ("solver",),
                 "statistics": ("statistics", "statistics extrapolation"), "scaling": ("scaling point",),
                 "front": ("front cost", "front trajectory")}
"""The tables (their ``table`` header line) each report part draws, in --in order."""


def cmd_report(args, cfg, meta) -> int:
    """<stem>.md, .pdf, .png of a part from its tables (scaling also gathers its points:
    <stem>.csv and <stem>.exponents.csv)."""
    import pandas as pd

    from jamflow.bench import measure, report
    from jamflow.core.table_files import read_csv_meta

    tables = [read_csv_meta(p) for p in args.inputs]
    expected = REPORT_INPUTS[args.part]
    kinds = [m.get("table") for _, m in tables]
    if (kinds != list(expected)) if args.part != "scaling" else (not kinds or set(kinds) != set(expected)):
        raise ValueError(f"bench report {args.part}: needs the tables {', '.join(expected)} written by the "
                         f"measuring step, got {', '.join(str(k) for k in kinds) or 'none'}")
    measured = tables[0][1] if tables else meta
    stem = Path(args.out)
    if args.part == "front":
        report.front_figure(tables[0][0], tables[1][0], measured, stem)
    elif args.part == "accuracy":
        report.accuracy(tables[0][0], cfg, measured, stem)
    elif args.part == "solver":
        report.solver(tables[0][0], cfg, measured, stem)
    elif args.part == "statistics":
        report.statistics(tables[0][0], tables[1][0], cfg, measured, stem)
    else:
        table = pd.concat([t for t, _ in tables], ignore_index=True).sort_values(["dim", "n"])
        expo = measure.growth_exponents(table)
        measured = meta | {"git_commit": ";".join(sorted({m.get("git_commit", "?") for _, m in tables}))}
        _write(_csv(stem), table, measured)
        _write(_csv(stem, ".exponents"), expo, measured)
        report.scaling(table, expo, cfg, measured, stem)
        print(table.to_string())
        print(expo.to_string())
    return 0


def cmd_estimators(args, cfg, meta) -> int:
    """The estimators' error table on synthetic draws: <stem>.csv and <stem>.md; with --docs,
    also the generated section 'estimators' of that Markdown page."""
    from jamflow.bench.docs_sections import replace_section
    from jamflow.bench.estimator_errors import error_markdown, error_table
    from jamflow.core.table_files import write_text

    if args.draws < 2:
        raise ValueError(f"bench estimators: --draws must be >= 2 (a bias and a spread), got {args.draws}")
    table = error_table(args.draws, args.seed, log=_log)
    _write(_csv(args.out), table, meta | {"table": "estimator errors"})
    md = error_markdown(table, meta)
    write_text(f"{args.out}.md", md)
    if args.docs:
        replace_section(args.docs, "estimators", md, "The estimators' own errors")
    print(table.drop(columns=["sizes"]).to_string(index=False, float_format=lambda v: f"{v:.3g}"))
    return 0


def cmd_front(args, cfg, meta) -> int:
    """One part of the stepped engine's run-time-versus-error front (jamflow.bench.stepped_front):
    <stem>.csv and <stem>.md; with --docs, also the generated section 'front-<part>' of that page."""
    from jamflow.bench.docs_sections import replace_section
    from jamflow.bench.stepped_front import front_markdown, front_table
    from jamflow.core.table_files import write_text

    table = front_table(args.part, args.dim, args.n, args.phi, args.steps, args.seeds, args.strain, args.transient,
                        log=_log)
    meta = meta | {"table": f"front {args.part}", "load": f"{os.getloadavg()[0]:.1f}"}
    _write(_csv(args.out), table, meta)
    md = front_markdown(args.part, table, meta)
    write_text(f"{args.out}.md", md)
    if args.docs:
        replace_section(args.docs, f"front-{args.part}", md, f"Stepped engine against exact: {args.part}")
    print(table.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    return 0


def cmd_index(args, cfg, meta) -> int:
    from jamflow.bench.report import index
    from jamflow.core.atomic import check_outputs

    missing = [p for p in args.md if not Path(p).is_file()]
    if missing:
        raise ValueError(f"bench index: {missing[0]} is not a file")
    check_outputs([args.out], args.md)

    index(args.md, meta["benchmarks_config"], args.out)
    return 0


# ----------------------------------------------------------------------------- command line

def add_bench_parser(commands) -> None:
    """Register ``jamflow bench [--config PATH] <step> ...`` on the main parser's subparsers."""
    parser = commands.add_parser("bench", help="benchmarks of the engine (steps of `snakemake benchmarks`)",
                                 description=__doc__.splitlines()[0])
    parser.add_argument("--config", help=f"benchmarks config (default: ${CONFIG_ENV} or {CONFIG})")
    parser.set_defaults(func=run_step)
    sub = parser.add_subparsers(dest="step", required=True)
    for name, func, helptext in (("accuracy", cmd_accuracy, "engine error against CPU time (step cap, gap_tol)"),
                                 ("solver", cmd_solver, "factor reuse against fresh factorisations")):
        p = sub.add_parser(name, help=helptext)
        p.add_argument("--out", required=True, help="output stem: writes <stem>.csv (and more, see --help)")
        p.set_defaults(step_func=func)
    p = sub.add_parser("statistics", help="CI width of the Table 1 exponents against the number of states")
    p.add_argument("--scene-config", required=True, help="results/<scene>/config.json")
    p.add_argument("--constructed", required=True, help="results/<scene>/tables/constructed.csv")
    p.add_argument("--flow", required=True, help="results/<scene>/tables/flow.csv")
    p.add_argument("--jammed", nargs="*", default=[], help="state files of the jammed runs")
    p.add_argument("--out", required=True, help="output stem")
    p.set_defaults(step_func=cmd_statistics)
    p = sub.add_parser("scaling-point", help="cost of one (D, N) flow window")
    p.add_argument("--dim", type=int, required=True)
    p.add_argument("--n", type=int, required=True)
    p.add_argument("--out", required=True, help="CSV of one row")
    p.set_defaults(step_func=cmd_scaling_point)
    p = sub.add_parser("report", help="Markdown and figures of a part from its tables")
    p.add_argument("part", choices=("accuracy", "solver", "statistics", "scaling", "front"))
    p.add_argument("--in", dest="inputs", nargs="+", required=True,
                   help="accuracy/solver: <stem>.csv; statistics: <stem>.csv <stem>.extrapolation.csv; "
                        "scaling: the scaling-point CSVs; front: the front's cost and trajectory CSVs")
    p.add_argument("--out", required=True, help="output stem")
    p.set_defaults(step_func=cmd_report)
    p = sub.add_parser("estimators", help="the estimators' bias and CI on synthetic data of known answer")
    p.add_argument("--draws", type=int, default=10, help="synthetic draws per estimator (default 10)")
    p.add_argument("--seed", type=int, default=0, help="seed of the first draw (default 0)")
    p.add_argument("--out", required=True, help="output stem: writes <stem>.csv and <stem>.md")
    p.add_argument("--docs", help="a Markdown page whose generated section 'estimators' is replaced")
    p.set_defaults(step_func=cmd_estimators)
    _add_front_parser(sub)
    p = sub.add_parser("index", help="gather the Markdown tables into one page")
    p.add_argument("--md", nargs="*", default=[])
    p.add_argument("--out", required=True)
    p.set_defaults(step_func=cmd_index)


def _add_front_parser(sub) -> None:
    """``jamflow bench front <part>``: the stepped engine against the exact one."""
    from jamflow.bench.stepped_front import PARTS
    from jamflow.core import bounds
    from jamflow.engine.settings import engine_settings
    from jamflow.pipeline.arguments import (
        non_negative_float,
        positive_float,
        seed_list_arg,
        setting_list_type,
        setting_type,
    )

    step = next(s for s in engine_settings() if s.name == "strain_step")
    p = sub.add_parser("front", help="the stepped engine's run time against its error (exact engine beside it)")
    p.add_argument("part", choices=PARTS)
    p.add_argument("--dim", type=int, choices=(2, 3), default=3, help="dimension D (default 3)")
    p.add_argument("--n", type=setting_list_type(bounds.N), required=True, help="comma-separated system sizes N")
    p.add_argument("--phi", type=setting_type(bounds.PHI), required=True, help="packing fraction")
    p.add_argument("--steps", type=setting_list_type(step), required=True,
                   help="comma-separated strain steps of the stepped engine")
    p.add_argument("--seeds", type=seed_list_arg, default=[1], help="comma-separated seeds (default 1)")
    p.add_argument("--strain", type=positive_float, required=True,
                   help="cost: window length; trajectory: last strain; flow: sampled strain; jamming: max strain")
    p.add_argument("--transient", type=non_negative_float, default=0.1,
                   help="strain before the window (default 0.1)")
    p.add_argument("--out", required=True, help="output stem: writes <stem>.csv and <stem>.md")
    p.add_argument("--docs", help="a Markdown page whose generated section 'front-<part>' is replaced")
    p.set_defaults(step_func=cmd_front)


@pinned_blas()
def run_step(args) -> int:
    """Load and check the benchmarks config, then run the step with one BLAS thread
    (jamflow.engine.blas_threads; errors: ConfigError, one line)."""
    path = Path(args.config) if args.config else config_path()
    cfg = load_config(path)
    if args.step == "scaling-point" and not any(p["dim"] == args.dim and p["n"] == args.n
                                                for p in scaling_points(cfg)):
        raise scenes.ConfigError(f"{path}: D = {args.dim}, N = {args.n} is not in scaling/ensembles")
    from jamflow.core.atomic import check_outputs

    outputs = {"accuracy": (".runs", ""), "solver": ("",), "statistics": (".subsets", ".extrapolation", ""),
               "estimators": ("",), "front": ("",)}
    if args.step in outputs:
        check_outputs([_csv(args.out, suffix) for suffix in outputs[args.step]])
    elif args.step in ("scaling-point", "index"):
        check_outputs([args.out])
    return args.step_func(args, cfg, run_provenance(cfg, path))
