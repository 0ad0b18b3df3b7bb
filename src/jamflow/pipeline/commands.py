"""``jamflow workflow <step>``: the thin commands the Snakemake rules call.

Steps: warm (numba cache), run (a shear-jam / flow run whose expected failures
become an outcome record), if-ok (an analysis of a run's file unless the run
failed), write-json (the scene's config.json), digest (a stage's sources),
jam-batch (shear-jam runs of several seeds in one folder), outcomes, jamming-strains,
prune-batch (every jammed run of such a folder), aggregate, fits, finite-size, figure, table1,
summary, settings-table (config/README.md's rows of the settings with bounds).
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

from jamflow.pipeline.arguments import ANALYSES, RUNS, add_prune, add_shear_jam


def _expected_failure(call, args) -> Exception | None:
    """Run ``call(args)`` (a jamflow.pipeline.arguments call) and print its report; the
    expected failure it raised, else None. A checkpoint that cannot be continued is
    not the run's outcome: it is raised (the job fails in one line until the user removes it)."""
    from jamflow.core.errors import EXPECTED_ERRORS, CheckpointError

    try:
        print(call(args))
    except CheckpointError:
        raise
    except EXPECTED_ERRORS as exc:
        return exc
    return None


def _message(exc: Exception | None) -> str | None:
    """The one-line error of an expected failure (None for none)."""
    return None if exc is None else str(exc) or type(exc).__name__


def cmd_warm(args) -> int:
    """Compile every numba kernel into the cache: a tiny shear-jam run (dense solves), then the sparse solves."""
    import os
    import tempfile

    from jamflow.core.errors import EXPECTED_ERRORS
    from jamflow.pipeline.runs import shear_jam

    with tempfile.TemporaryDirectory() as tmp:
        try:
            shear_jam(os.path.join(tmp, "warm.h5"), 2, 16, 0.7, 1, min_strain=0.0, max_strain=0.02)
            err = None
        except EXPECTED_ERRORS as exc:
            err = str(exc)
        if err is None:
            from jamflow.engine.simulation import warm_sparse_solves

            warm_sparse_solves()  # the CG and supernodal kernels of large contact sets
        from jamflow.analysis.prune import default_m_grid  # noqa: F401  (imports analysis modules once)
    print(f"numba cache warm ({'ok' if err is None else err})")
    return 0


def _recorded_run(args, out: str, outcome: str) -> None:
    """``args.call(args)`` (a run writing ``out``, its report line printed) and its outcome
    JSON ``outcome``; an expected failure becomes a failed-run marker at ``out`` and the
    outcome says why."""
    from jamflow.core.atomic import atomic_write_all, check_outputs
    from jamflow.core.table_files import json_writer, write_json
    from jamflow.pipeline.aggregate import failed_run_writer, run_record

    check_outputs([out, outcome])  # both, before the run
    request = {"kind": args.kind, "dim": args.dim, "n": args.n, "phi_requested": args.phi, "seed": args.seed}
    failure = _expected_failure(args.call, args)
    error = _message(failure)
    if error is None:
        write_json(outcome, run_record(out, args.kind, error, request))
        return
    record = run_record(out, args.kind, error, request) | getattr(failure, "record", {})
    atomic_write_all([(out, failed_run_writer(error, request)), (outcome, json_writer(record))])
    print(f"jamflow: run failed: {error}", file=sys.stderr)


def cmd_run(args) -> int:
    """A shear-jam or flow run whose expected failure becomes a failed-run marker and an outcome."""
    _recorded_run(args, args.out, args.outcome)
    return 0


def cmd_jam_batch(args) -> int:
    """Shear-jam runs of several seeds in one process, into one batch folder
    (jamflow.pipeline.batches), each recorded as ``workflow run`` records it."""
    from jamflow.pipeline.batches import run_batch

    made, kept = run_batch(args, _recorded_run)
    print(f"{args.dir}: {made} runs made, {kept} kept from an interrupted batch")
    return 0


def cmd_if_ok(args) -> int:
    """An analysis of a run's file, unless the run failed (or the analysis fails with an
    expected error): then its outputs are written empty, with the reason in their header."""
    import pandas as pd

    from jamflow.core.atomic import check_outputs
    from jamflow.core.table_files import read_json, write_csv, write_spectra

    check_outputs([args.out, args.spectra_out], [args.outcome, args.file])
    outcome = read_json(args.outcome)
    if outcome.get("outcome") != "failed":
        error = _message(_expected_failure(args.call, args))
        if error is None:
            return 0
        outcome = {"outcome": "failed", "error": error}
    meta = {"skipped": f"run failed: {outcome.get('error')}"}
    write_csv(args.out, pd.DataFrame(), meta)
    if args.spectra_out:
        write_spectra(args.spectra_out, {}, meta)
    print(meta["skipped"])
    return 0


def cmd_write_json(args) -> int:
    """Write the JSON text given on the command line to a file, atomically and indented."""
    from jamflow.core.table_files import write_json

    try:
        data = json.loads(args.json)
    except (json.JSONDecodeError, RecursionError) as exc:
        raise ValueError(f"write-json: not JSON ({type(exc).__name__})") from None
    write_json(args.out, data)
    return 0


def cmd_digest(args) -> int:
    """The source digest (jamflow.core.sources.source_digest) of the files given, named from
    the package folder ``--root`` on: a stage's digest."""
    from jamflow.core.sources import source_digest
    from jamflow.core.table_files import write_text

    write_text(args.out, source_digest(args.files, args.root) + "\n")
    return 0


def cmd_outcomes(args) -> int:
    from jamflow.core.table_files import read_scene_json, write_csv
    from jamflow.pipeline.aggregate import outcome_counts, outcomes_table, provenance_meta
    from jamflow.pipeline.scenes import ensembles

    cfg = read_scene_json(args.config)
    df = outcomes_table(args.runs, ensembles(cfg))
    meta = provenance_meta(cfg) | {"counts": json.dumps(outcome_counts(df))}
    write_csv(args.out, df, meta)
    print(meta["counts"])
    return 0


def cmd_jamming_strains(args) -> int:
    """The jamming-strain distribution of a scene's shear-jam runs (CSV and Markdown)."""
    import pandas as pd

    from jamflow.analysis import jamming_strains
    from jamflow.core.table_files import provenance_line, read_scene_json, read_table, write_csv, write_text
    from jamflow.pipeline.aggregate import provenance_meta, with_phi_requested
    from jamflow.pipeline.scenes import ensembles

    cfg = read_scene_json(args.config)
    sj = cfg["shear_jam"]
    # one row per ensemble: grouped on the phi the scene asked for; phi is the mean of the phi
    # the runs reached (state file headers; NaN when none reached a state)
    runs = with_phi_requested(read_table(args.outcomes), ensembles(cfg))
    keys = ["dim", "n", "phi_requested"]
    table = jamming_strains.outcome_fractions(runs, by=keys)
    reached = runs.assign(phi=pd.to_numeric(runs.phi, errors="coerce")).groupby(keys, as_index=False).phi.mean()
    table = table.merge(reached, on=keys, how="left")
    table = table[keys + ["phi"] + [c for c in table.columns if c not in keys + ["phi"]]]
    prov = provenance_meta(cfg)
    write_csv(args.csv, table, prov | {"min_strain": sj["min_strain"], "max_strain": sj["max_strain"]})
    md = jamming_strains.markdown(table, sj["min_strain"], sj["max_strain"])
    write_text(args.md, md + f"\nprovenance: {provenance_line(prov)}\n")
    return 0


def cmd_finite_size(args) -> int:
    """The finite-size table (CSV and Markdown) from the fits and jammed-force statistics."""
    from jamflow.analysis.finite_size import finite_size_table, markdown
    from jamflow.core.table_files import provenance_line, read_json, read_scene_json, write_csv, write_text
    from jamflow.pipeline.aggregate import provenance_meta

    meta = provenance_meta(read_scene_json(args.config))
    table = finite_size_table(read_json(args.jammed), read_json(args.fits))
    write_csv(args.csv, table, meta)
    write_text(args.md, markdown(table) + f"\nprovenance: {provenance_line(meta)}\n")
    return 0


def cmd_prune_batch(args) -> int:
    """The prune command on every jammed run of a shear-jam batch folder, into one folder."""
    from jamflow.pipeline.batches import analyse_batch

    print(f"{args.dir}: {analyse_batch(args, args.call)} jammed runs pruned")
    return 0


def cmd_aggregate(args) -> int:
    from jamflow.core.table_files import read_scene_json, read_table, write_csv, write_json
    from jamflow.pipeline import aggregate
    from jamflow.pipeline.scenes import ensembles

    cfg = read_scene_json(args.config)
    meta = aggregate.provenance_meta(cfg) | {"inputs": len(args.inputs)}
    out = Path(args.out)
    if args.what in ("constructed", "flow"):
        write_csv(out, aggregate.concat_runs(args.inputs, ensembles=ensembles(cfg)), meta)
        return 0
    if args.what == "jammed-forces":
        table, stats = aggregate.jammed_forces(args.inputs, cfg)
    elif args.what == "flow-forces":
        table, stats = aggregate.flow_forces(args.inputs, read_table(args.table), cfg)
    else:
        table, stats = aggregate.dos_table(args.inputs, cfg)
    write_csv(out, table, meta)
    write_json(out.with_suffix(".json"), stats | {"provenance": meta})
    return 0


def cmd_fits(args) -> int:
    from jamflow.analysis import table1
    from jamflow.core.table_files import read_scene_json, read_table, write_json
    from jamflow.pipeline.aggregate import provenance_meta

    cfg = read_scene_json(args.config)
    fits = table1.scaling(read_table(args.constructed), read_table(args.flow), cfg)
    write_json(args.out, fits | {"provenance": provenance_meta(cfg)})
    return 0


def cmd_table1(args) -> int:
    from jamflow.analysis import table1, table1_notes
    from jamflow.analysis.flow_regime import REGIME_TOLERANCE
    from jamflow.core.table_files import read_json, read_scene_json
    from jamflow.pipeline.aggregate import provenance_meta

    cfg = read_scene_json(args.config)
    fits, jammed, flow_forces = read_json(args.fits), read_json(args.jammed), read_json(args.flow_forces)
    dos = {Path(d).stem.removeprefix("dos_"): read_json(d) for d in args.dos or []}
    df = table1.table1_frame(fits, jammed, flow_forces)
    table1.write_table1(df, provenance_meta(cfg), args.csv, args.md, args.tex,
                        table1.sources_markdown(fits, jammed, cfg.get("engine", {}))
                        + table1_notes.theta_markdown(jammed, table1.theta_for_table(jammed))
                        + table1_notes.fstar_markdown(flow_forces)
                        + table1_notes.window_scans_markdown(fits)
                        + table1_notes.delta_markdown(dos)
                        + table1_notes.regime_markdown(fits, jammed, REGIME_TOLERANCE)
                        + table1.coordination_markdown(fits.get("flow_coordination", [])))
    return 0


def cmd_summary(args) -> int:
    from jamflow.core.table_files import read_json, read_scene_json, read_table, write_json
    from jamflow.pipeline.aggregate import summary

    cfg = read_scene_json(args.config)
    dos = {Path(p).stem: read_json(p) for p in args.dos}
    out = summary(read_table(args.outcomes), read_json(args.jammed), read_json(args.fits), read_json(args.flow_forces),
                  dos, [read_json(p) for p in args.flow_runs], cfg)
    write_json(args.out, out)
    return 0


def cmd_figure(args) -> int:
    from jamflow.core.table_files import read_scene_json
    from jamflow.pipeline.figures import draw

    named = dict(item.split("=", 1) for item in args.inputs)
    draw(args.name, named, read_scene_json(args.config), args.pdf, args.png)
    return 0


def cmd_settings_table(args) -> int:
    """Print config/README.md's table rows of every bounded setting (jamflow.pipeline.scenes.settings_rows)."""
    from jamflow.pipeline.scenes import settings_rows

    print("\n".join(settings_rows(args.root)))
    return 0


def _add_step(steps, name: str, helptext: str, func, required=()):
    """A ``jamflow workflow`` step whose options ``required`` are all required."""
    s = steps.add_parser(name, help=helptext)
    for flag in required:
        s.add_argument(flag, required=True)
    s.set_defaults(step_func=func)
    return s


def add_workflow_parser(sub) -> None:
    """Register ``jamflow workflow ...`` on the main parser's subparsers."""
    p = sub.add_parser("workflow", help="steps called by the Snakemake workflow (see Snakefile)")
    p.set_defaults(func=_dispatch)
    steps = p.add_subparsers(dest="step", required=True)
    s = steps.add_parser("warm", help="compile the numba kernels once")
    s.set_defaults(step_func=cmd_warm)
    for step, func, commands, helptext, outcome in (
            ("run", cmd_run, RUNS, "a shear-jam or flow run, recording an outcome JSON (failures too)",
             "outcome JSON written in any case"),
            ("if-ok", cmd_if_ok, ANALYSES, "an analysis of a run's file unless the run's outcome is 'failed'",
             "outcome JSON of the run")):
        s = steps.add_parser(step, help=helptext)
        s.add_argument("--outcome", required=True, help=outcome)
        s.set_defaults(step_func=func)
        kinds = s.add_subparsers(dest="command_name", required=True)
        for name, (add, command_help) in commands.items():
            add(kinds.add_parser(name, help=command_help))
    add_shear_jam(_add_step(steps, "jam-batch", "shear-jam runs of several seeds into one folder (outcome JSON each)",
                            cmd_jam_batch), batch=True)
    s = steps.add_parser("write-json", help="write a JSON document (the scene's config.json)")
    s.add_argument("--out", required=True)
    s.add_argument("--json", required=True, help="the JSON text")
    s.set_defaults(step_func=cmd_write_json)
    s = steps.add_parser("digest", help="the source digest of files (a stage's digest)")
    s.add_argument("files", nargs="+")
    s.add_argument("--root", required=True, help="the package folder the files are in (src/jamflow)")
    s.add_argument("--out", required=True)
    s.set_defaults(step_func=cmd_digest)
    s = steps.add_parser("outcomes", help="table of shear-jam outcomes")
    s.add_argument("runs", nargs="*")
    s.add_argument("--config", required=True)
    s.add_argument("--out", required=True)
    s.set_defaults(step_func=cmd_outcomes)
    _add_step(steps, "jamming-strains", "fractions jammed early / after min_strain / not, per (D, N, phi)",
              cmd_jamming_strains, ("--outcomes", "--config", "--csv", "--md"))
    _add_step(steps, "finite-size", "each measured quantity per system size (D, N), beside the paper's",
              cmd_finite_size, ("--fits", "--jammed", "--config", "--csv", "--md"))
    add_prune(_add_step(steps, "prune-batch", "prune every jammed run of a shear-jam batch folder", cmd_prune_batch),
              batch=True)
    s = steps.add_parser("aggregate", help="collect per-run files into one table (+ JSON statistics)")
    s.add_argument("what", choices=("constructed", "flow", "jammed-forces", "flow-forces", "dos"))
    s.add_argument("--config", required=True)
    s.add_argument("--out", required=True)
    s.add_argument("--inputs", nargs="*", default=[])
    s.add_argument("--table", help="flow table (flow-forces)")
    s.set_defaults(step_func=cmd_aggregate)
    _add_step(steps, "fits", "scaling fits of the constructed and flow tables", cmd_fits,
              ("--constructed", "--flow", "--config", "--out"))
    s = _add_step(steps, "table1", "Table 1 as CSV, Markdown and LaTeX", cmd_table1,
                  ("--fits", "--jammed", "--flow-forces", "--config", "--csv", "--md", "--tex"))
    s.add_argument("--dos", nargs="*", default=[], help="dos_<kind>.json of the spectra (delta's threshold scan)")
    s = _add_step(steps, "summary", "summary.json", cmd_summary,
                  ("--outcomes", "--jammed", "--fits", "--flow-forces", "--config", "--out"))
    s.add_argument("--dos", nargs="*", default=[])
    s.add_argument("--flow-runs", nargs="*", default=[])
    s = steps.add_parser("figure", help="draw one figure (fig1..fig4, jamming_strains, finite_size) as PDF and PNG")
    s.add_argument("name", choices=("fig1", "fig2", "fig3", "fig4", "jamming_strains", "finite_size"))
    s.add_argument("--config", required=True)
    s.add_argument("--pdf", required=True)
    s.add_argument("--png", required=True)
    s.add_argument("--in", dest="inputs", nargs="*", default=[], help="name=path of the figure's inputs")
    s.set_defaults(step_func=cmd_figure)
    s = steps.add_parser("settings-table", help="config/README.md's rows of the settings: bounds, help, default")
    s.add_argument("--root", default=".", help="the checkout holding workflow/schemas (default: .)")
    s.set_defaults(step_func=cmd_settings_table)


def _dispatch(args) -> int:
    return args.step_func(args)
