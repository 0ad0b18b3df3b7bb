"""``jamflow workflow <step>``: the thin commands the Snakemake rules call.

Steps: warm (numba cache), run (a shear-jam / flow run whose expected failures
become an outcome record), if-ok (run an analysis command unless the run
failed), outcomes, spectra-m, aggregate, fits, figure, table1, summary.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def _run_inner(command: list[str]) -> str | None:
    """Run ``jamflow <command>`` in-process; the error line of an expected failure, else None."""
    from jamflow.cli import build_parser
    from jamflow.core.errors import EXPECTED_ERRORS

    args = build_parser().parse_args(command)
    try:
        rc = args.func(args)
    except EXPECTED_ERRORS as exc:
        return str(exc) or type(exc).__name__
    if rc:
        raise SystemExit(rc)
    return None


def cmd_warm(args, rest) -> int:
    """Compile every numba kernel into the cache: a tiny shear-jam run (dense solves), then the sparse solves."""
    import os
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "warm.h5")
        err = _run_inner(["shear-jam", "--dim", "2", "--n", "16", "--phi", "0.7", "--seed", "1", "--min-strain", "0",
                          "--max-strain", "0.02", "--out", out])
        if err is None:
            from jamflow.engine.simulation import warm_sparse_solves

            warm_sparse_solves()  # the CG and supernodal kernels of large contact sets
        from jamflow.analysis.prune import default_m_grid  # noqa: F401  (imports analysis modules once)
    print(f"numba cache warm ({'ok' if err is None else err})")
    return 0


def cmd_run(args, rest) -> int:
    from jamflow.core.table_files import write_json
    from jamflow.pipeline.aggregate import run_record, write_failed_run

    kind = rest[0]
    opts = dict(zip(rest[1::2], rest[2::2]))
    request = {"kind": kind, "dim": int(opts["--dim"]), "n": int(opts["--n"]), "phi": float(opts["--phi"]),
               "seed": int(opts["--seed"])}
    error = _run_inner(rest + ["--out", args.out])
    if error is not None:
        print(f"jamflow: run failed: {error}", file=sys.stderr)
        write_failed_run(args.out, error, request)
    write_json(args.outcome, run_record(args.out, kind, error, request))
    return 0


def cmd_if_ok(args, rest) -> int:
    from jamflow.core.table_files import write_csv

    outcome = json.loads(Path(args.outcome).read_text())
    if outcome.get("outcome") != "failed":
        error = _run_inner(rest)
        if error is None:
            return 0
        outcome = {"outcome": "failed", "error": error}
    import pandas as pd

    from jamflow.core.table_files import write_spectra

    meta = {"skipped": f"run failed: {outcome.get('error')}"}
    write_csv(args.csv, pd.DataFrame(), meta)
    if args.spectra:
        write_spectra(args.spectra, {}, meta)
    print(meta["skipped"])
    return 0


def cmd_outcomes(args, rest) -> int:
    from jamflow.core.table_files import read_json as load_config
    from jamflow.core.table_files import write_csv
    from jamflow.pipeline.aggregate import (
        outcome_counts,
        outcomes_table,
        provenance_meta,
    )

    df = outcomes_table(args.runs)
    meta = provenance_meta(load_config(args.config)) | {"counts": json.dumps(outcome_counts(df))}
    write_csv(args.out, df, meta)
    print(meta["counts"])
    return 0


def cmd_spectra_m(args, rest) -> int:
    """Print the comma-separated m values closest to the requested delta z (delta z = 2 m / N')."""
    from jamflow.analysis.prune import jammed_network
    from jamflow.core.state_file import read_state

    _, state = read_state(args.state)
    jn = jammed_network(state)
    ms = sorted({min(max(1, round(dz * jn.n_prime / 2)), jn.f0.size - 1) for dz in args.delta_z})
    print(",".join(str(m) for m in ms))
    return 0


def cmd_aggregate(args, rest) -> int:
    from jamflow.core import table_files as tf
    from jamflow.pipeline import aggregate as ag

    cfg = tf.read_json(args.config)
    meta = ag.provenance_meta(cfg) | {"inputs": len(args.inputs)}
    out = Path(args.out)
    if args.what in ("constructed", "flow"):
        tf.write_csv(out, ag.concat_runs(args.inputs), meta)
        return 0
    if args.what == "jammed-forces":
        table, stats = ag.jammed_forces(args.inputs, cfg)
    elif args.what == "flow-forces":
        table, stats = ag.flow_forces(args.inputs, tf.read_table(args.table), cfg)
    else:
        table, stats = ag.dos_table(args.inputs, cfg)
    tf.write_csv(out, table, meta)
    tf.write_json(out.with_suffix(".json"), stats | {"provenance": meta})
    return 0


def cmd_fits(args, rest) -> int:
    from jamflow.analysis import table1
    from jamflow.core import table_files as tf
    from jamflow.pipeline import aggregate as ag

    cfg = tf.read_json(args.config)
    fits = table1.scaling(tf.read_table(args.constructed), tf.read_table(args.flow), cfg)
    tf.write_json(args.out, fits | {"provenance": ag.provenance_meta(cfg)})
    return 0


def cmd_table1(args, rest) -> int:
    from jamflow.analysis import table1
    from jamflow.core import table_files as tf
    from jamflow.pipeline import aggregate as ag

    cfg = tf.read_json(args.config)
    load = tf.read_json
    df = table1.table1_frame(load(args.fits), load(args.jammed), load(args.flow_forces))
    table1.write_table1(df, ag.provenance_meta(cfg), args.csv, args.md, args.tex)
    return 0


def cmd_summary(args, rest) -> int:
    from jamflow.core import table_files as tf
    from jamflow.pipeline import aggregate as ag

    cfg = tf.read_json(args.config)
    load = tf.read_json
    dos = {Path(p).stem: load(p) for p in args.dos}
    out = ag.summary(tf.read_table(args.outcomes), load(args.jammed), load(args.fits), load(args.flow_forces),
                     dos, [load(p) for p in args.flow_runs], cfg)
    tf.write_json(args.out, out)
    return 0


def cmd_figure(args, rest) -> int:
    from jamflow.core import table_files as tf
    from jamflow.pipeline.figures import draw

    named = dict(item.split("=", 1) for item in args.inputs)
    draw(args.name, named, tf.read_json(args.config), args.pdf, args.png)
    return 0


def add_workflow_parser(sub) -> None:
    """Register ``jamflow workflow ...`` on the main parser's subparsers."""
    p = sub.add_parser("workflow", help="steps called by the Snakemake workflow (see Snakefile)")
    p.set_defaults(func=_dispatch)
    steps = p.add_subparsers(dest="step", required=True)
    s = steps.add_parser("warm", help="compile the numba kernels once")
    s.set_defaults(step_func=cmd_warm)
    s = steps.add_parser("run", help="run `-- shear-jam|flow ...`, recording an outcome JSON (failures too)")
    s.add_argument("--outcome", required=True)
    s.add_argument("--out", required=True)
    s.add_argument("tail", nargs=argparse.REMAINDER, help="-- shear-jam|flow <arguments>")
    s.set_defaults(step_func=cmd_run)
    s = steps.add_parser("if-ok", help="run `-- <jamflow command>` unless the run's outcome is 'failed'")
    s.add_argument("--outcome", required=True, help="outcome JSON of the run")
    s.add_argument("--csv", required=True, help="table written empty when skipped")
    s.add_argument("--spectra", help="spectra file written empty when skipped")
    s.add_argument("tail", nargs=argparse.REMAINDER, help="-- <jamflow command>")
    s.set_defaults(step_func=cmd_if_ok)
    s = steps.add_parser("outcomes", help="table of shear-jam outcomes")
    s.add_argument("runs", nargs="*")
    s.add_argument("--config", required=True)
    s.add_argument("--out", required=True)
    s.set_defaults(step_func=cmd_outcomes)
    s = steps.add_parser("spectra-m", help="m values for the requested delta z of a jammed state")
    s.add_argument("state")
    s.add_argument("--delta-z", required=True, type=lambda t: [float(v) for v in t.split(",")])
    s.set_defaults(step_func=cmd_spectra_m)
    s = steps.add_parser("aggregate", help="collect per-run files into one table (+ JSON statistics)")
    s.add_argument("what", choices=("constructed", "flow", "jammed-forces", "flow-forces", "dos"))
    s.add_argument("--config", required=True)
    s.add_argument("--out", required=True)
    s.add_argument("--inputs", nargs="*", default=[])
    s.add_argument("--table", help="flow table (flow-forces)")
    s.set_defaults(step_func=cmd_aggregate)
    s = steps.add_parser("fits", help="scaling fits of the constructed and flow tables")
    for name in ("--constructed", "--flow", "--config", "--out"):
        s.add_argument(name, required=True)
    s.set_defaults(step_func=cmd_fits)
    s = steps.add_parser("table1", help="Table 1 as CSV, Markdown and LaTeX")
    for name in ("--fits", "--jammed", "--flow-forces", "--config", "--csv", "--md", "--tex"):
        s.add_argument(name, required=True)
    s.set_defaults(step_func=cmd_table1)
    s = steps.add_parser("summary", help="summary.json")
    for name in ("--outcomes", "--jammed", "--fits", "--flow-forces", "--config", "--out"):
        s.add_argument(name, required=True)
    s.add_argument("--dos", nargs="*", default=[])
    s.add_argument("--flow-runs", nargs="*", default=[])
    s.set_defaults(step_func=cmd_summary)
    s = steps.add_parser("figure", help="draw one figure (fig1..fig4) as PDF and PNG")
    s.add_argument("name", choices=("fig1", "fig2", "fig3", "fig4"))
    s.add_argument("--config", required=True)
    s.add_argument("--pdf", required=True)
    s.add_argument("--png", required=True)
    s.add_argument("--in", dest="inputs", nargs="*", default=[], help="name=path of the figure's inputs")
    s.set_defaults(step_func=cmd_figure)


def _dispatch(args) -> int:
    rest = list(getattr(args, "tail", None) or [])
    return args.step_func(args, rest[1:] if rest[:1] == ["--"] else rest)
