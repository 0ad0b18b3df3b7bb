"""Command line: ``jamflow <command> ...`` (also ``python -m jamflow``).

Every expected failure (bad arguments, invalid input files, numerical failures
the code detects) ends with one line ``jamflow: error: ...`` and exit code 2.
"""
from __future__ import annotations

import argparse
import math
import signal
import sys
import threading
from pathlib import Path

from jamflow.core.errors import (
    CholmodError,
    CholmodUnavailable,
    EngineError,
    GeometryError,
    LCPError,
    StateFileError,
)


def finite_float(text: str) -> float:
    """argparse type: a finite float (NaN and infinities are refused in one line)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


EXPECTED_ERRORS = (StateFileError, GeometryError, ValueError, EngineError, LCPError, CholmodUnavailable, CholmodError,
                   OSError)  # a file that cannot be read or written (after check_outputs' checks) is one line too


def _cmd_inspect(args) -> int:
    from jamflow.analysis.observables import state_summary
    from jamflow.core.state_file import read_header, read_state

    header = read_header(args.file)
    group = args.group
    _, state = read_state(args.file, group)
    summary = state_summary(state, header.get("phi"))
    print(f"{args.file} [/{group}]")
    for key, value in summary.items():
        print(f"  {key:22s} {value:.10g}" if isinstance(value, float) else f"  {key:22s} {value}")
    for key in sorted(set(state.attrs)):
        print(f"  attr {key:17s} {state.attrs[key]}")
    return 0


def _engine_config(args):
    from jamflow.engine.simulation import EngineConfig

    return EngineConfig(max_strain_step=args.max_strain_step, max_displacement=args.max_displacement,
                        gap_tol=args.gap_tol, overlap_tol=args.overlap_tol)


def _start(args):
    """Isotropic start and a Simulation from the common run arguments."""
    from jamflow.core.state_file import check_outputs
    from jamflow.engine.packing import isotropic_packing
    from jamflow.engine.simulation import Simulation

    check_outputs([args.out])  # before the run, not after it
    x, radii, box, phi = isotropic_packing(args.dim, args.n, args.phi, args.seed)
    return Simulation(x, radii, box, _engine_config(args)), phi


def _run_header(args, phi_actual) -> dict:
    header = {"phi": phi_actual, "phi_requested": args.phi, "seed": args.seed,
              "units": "d=1 (small diameter), xi0=1, gammadot=1; p = p_p d^(D-2)/(gammadot xi0)"}
    for key in ("max_strain_step", "max_displacement", "gap_tol", "overlap_tol"):
        header[f"engine_{key}"] = getattr(args, key)
    return header


def _cmd_shear_jam(args) -> int:
    from jamflow.core.state_file import write_states
    from jamflow.engine.protocols import TIMESERIES_COLUMNS, Progress, shear_to_jam

    if args.max_strain <= 0 or args.min_strain < 0:
        raise ValueError("need max_strain > 0 and min_strain >= 0")
    sim, phi = _start(args)
    state, attrs, series = shear_to_jam(sim, args.min_strain, args.max_strain, Progress(f"shear-jam seed {args.seed}"))
    header = _run_header(args, phi) | {"min_strain": args.min_strain, "max_strain": args.max_strain,
                                       "timeseries_columns": ",".join(TIMESERIES_COLUMNS)}
    write_states(args.out, header, state=state, tables={"timeseries": series})
    where = f"at strain {attrs['jam_strain']:.4f}" if attrs["jammed"] else f"by strain {args.max_strain:g}"
    print(f"{args.out}: {attrs['outcome']} {where}, {attrs['events']} events, {attrs['wall_seconds']:.1f} s")
    return 0


def _cmd_flow(args) -> int:
    from jamflow.core.state_file import write_states
    from jamflow.engine.protocols import (
        TIMESERIES_COLUMNS,
        Progress,
        check_flow_request,
        sample_flow,
    )

    check_flow_request(args.strain, args.transient, args.sample_every)  # before the packing is built
    sim, phi = _start(args)
    samples, attrs, series = sample_flow(sim, args.strain, args.transient, args.sample_every,
                                         Progress(f"flow seed {args.seed}"))
    if not samples:
        raise ValueError(f"flow run produced no sample (jammed={attrs['jammed']}); lower phi or the transient")
    header = _run_header(args, phi) | {k: v for k, v in attrs.items()} | {
        "strain": args.strain, "timeseries_columns": ",".join(TIMESERIES_COLUMNS)}
    write_states(args.out, header, samples=samples, tables={"timeseries": series})
    print(f"{args.out}: {len(samples)} samples, jammed={attrs['jammed']}, {attrs['events']} events, "
          f"{attrs['wall_seconds']:.1f} s")
    return 0


def _add_run_arguments(p) -> None:
    p.add_argument("--dim", type=int, required=True, choices=(2, 3), help="dimension D")
    p.add_argument("--n", type=int, required=True, help="number of particles (even)")
    p.add_argument("--phi", type=finite_float, required=True, help="packing fraction")
    p.add_argument("--seed", type=int, required=True, help="random seed of the isotropic start")
    p.add_argument("--out", required=True, help="output state file (.h5)")
    from jamflow.engine.simulation import (
        EngineConfig as E,  # defaults live in one place
    )

    p.add_argument("--max-strain-step", type=finite_float, default=E.max_strain_step,
                   help=f"cap on one step's strain (default {E.max_strain_step:g})")
    p.add_argument("--max-displacement", type=finite_float, default=E.max_displacement,
                   help=f"cap on one step's largest relative displacement [d] (default {E.max_displacement:g})")
    p.add_argument("--gap-tol", type=finite_float, default=E.gap_tol,
                   help=f"gap below which a pair is in contact [d] (default {E.gap_tol:g})")
    p.add_argument("--overlap-tol", type=finite_float, default=E.overlap_tol,
                   help=f"overlap that aborts the run [d] (default {E.overlap_tol:g})")


def _int_list(text: str) -> list[int]:
    return [int(v) for v in text.split(",") if v.strip()] if text else []


def _cmd_prune(args) -> int:
    import json

    from jamflow.analysis.prune import default_m_grid, jammed_network, prune_file
    from jamflow.core.state_file import check_outputs, read_state
    from jamflow.core.table_files import provenance, write_outputs

    check_outputs([args.out, args.spectra_out], [args.file])
    _, state = read_state(args.file)
    jn = jammed_network(state)
    grid = _int_list(args.m) or default_m_grid(jn.f0.size, jn.n_prime, args.m_dense, args.n_log, args.delta_z_max)
    params = {"m_grid": [int(m) for m in grid], "spectra_m": _int_list(args.spectra_m),
              "singular_tol": args.singular_tol, "warm_start": not args.no_warm_start}
    table, spectra, attrs = prune_file(args.file, grid, params["spectra_m"], singular_tol=args.singular_tol,
                                       warm_start=not args.no_warm_start)
    meta = provenance(args.file, params)
    meta["state_attrs"] = json.dumps({k: attrs[k] for k in ("jammed", "jam_strain", "long_enough") if k in attrs})
    write_outputs(args.out, args.spectra_out, table, spectra, meta, "m")
    print(f"{args.out}: {len(table)} configurations, {int(table.singular.sum())} singular")
    return 0


def _cmd_flow_analysis(args) -> int:
    from jamflow.analysis.flow_snapshots import flow_analysis
    from jamflow.core.state_file import check_outputs
    from jamflow.core.table_files import provenance, write_outputs

    check_outputs([args.out, args.spectra_out], [args.file])
    params = {"spectra_every": args.spectra_every, "force_tol": args.force_tol}
    table, spectra = flow_analysis(args.file, args.spectra_every, args.force_tol)
    meta = provenance(args.file, params)
    write_outputs(args.out, args.spectra_out, table, spectra, meta, "sample")
    print(f"{args.out}: {len(table)} samples")
    return 0


def _add_analysis_parsers(sub) -> None:
    p = sub.add_parser("prune", help="constructed configurations: remove the m weakest contacts of a jammed state")
    p.add_argument("file", help="jammed state file (/state forces = f0~)")
    p.add_argument("--out", required=True, help="CSV table, one row per m")
    p.add_argument("--spectra-out", help="HDF5 file with full spectra of N for --spectra-m")
    p.add_argument("--spectra-m", default="", help="comma-separated m values for full spectra")
    p.add_argument("--m", default="", help="comma-separated m grid (default: 0..m-dense, then log-spaced)")
    p.add_argument("--m-dense", type=int, default=20, help="every m up to this (default 20)")
    p.add_argument("--n-log", type=int, default=25, help="log-spaced m values above m-dense (default 25)")
    p.add_argument("--delta-z-max", type=finite_float, default=1.0, help="largest delta z of the grid (default 1)")
    p.add_argument("--singular-tol", type=finite_float, default=1e-12, help="omega_min^2 / lambda_max below which N is singular")
    p.add_argument("--no-warm-start", action="store_true", help="do not warm-start Lanczos from the previous m")
    p.set_defaults(func=_cmd_prune)
    p = sub.add_parser("flow-analysis", help="per-snapshot p, z, delta z, omega_min of a flow file")
    p.add_argument("file", help="flow file (/samples/<k>)")
    p.add_argument("--out", required=True, help="CSV table, one row per sample")
    p.add_argument("--spectra-out", help="HDF5 file with full spectra every --spectra-every samples")
    p.add_argument("--spectra-every", type=int, default=0, help="full spectrum every k-th sample (0: none)")
    p.add_argument("--force-tol", type=finite_float, default=1e-12, help="contacts with f <= tol * max f do not bear force")
    p.set_defaults(func=_cmd_flow_analysis)


def _system(text: str) -> tuple[int, int, float]:
    """'D,N,phi' -> (D, N, phi)."""
    try:
        d, n, phi = text.split(",")
        return int(d), int(n), float(phi)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected D,N,phi (e.g. 2,32,0.82), got {text!r}") from None


def _cmd_precision(args) -> int:
    import json

    from jamflow.bench.precision import markdown, run, summarize
    from jamflow.core.state_file import atomic_write
    from jamflow.core.table_files import write_csv
    from jamflow.engine.packing import validate_request

    seeds = _int_list(args.seeds)
    if not seeds:
        raise ValueError("--seeds: give at least one seed")
    for dim, n, phi in args.system:
        validate_request(dim, n, phi)
    table = run(args.system, seeds)
    summary = summarize(table)
    meta = {"what": "float64 (sparse, dense) vs longdouble QR reference for p and omega_min^2 of N = T^t T",
            "systems": json.dumps(args.system), "seeds": json.dumps(seeds), "summary": json.dumps(summary)}
    write_csv(args.out, table, meta)
    text = markdown(table, summary)
    atomic_write(args.md, lambda tmp: Path(tmp).write_text(text))
    print(f"{args.out}: {len(table)} networks; float64 p within {summary['rel_tol']:g} up to cond "
          f"{summary['cond_at_tol']:.3g}")
    return 0


def _add_precision_parser(sub) -> None:
    p = sub.add_parser("precision", help="numerical stress test: float64 vs longdouble p, omega_min near jamming")
    p.add_argument("--system", type=_system, action="append", required=True,
                   help="D,N,phi of a shear-jammed system (repeatable), e.g. 2,32,0.82")
    p.add_argument("--seeds", required=True, help="comma-separated seeds of every system")
    p.add_argument("--out", required=True, help="CSV table, one row per network")
    p.add_argument("--md", required=True, help="markdown summary")
    p.set_defaults(func=_cmd_precision)


def _add_workflow_parsers(sub) -> None:
    from jamflow.pipeline.commands import add_workflow_parser

    add_workflow_parser(sub)


class _OneLineParser(argparse.ArgumentParser):
    """argparse with its errors as one ``jamflow: error:`` line and exit status 2 (no usage)."""

    def error(self, message):
        print(f"jamflow: error: {self.prog.split()[-1]}: {message}", file=sys.stderr)
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    parser = _OneLineParser(prog="jamflow", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("inspect", help="print N, D, phi, strain, Nc, N', z, z_c, p, mu, overlap of a state file")
    p.add_argument("file")
    p.add_argument("--group", default="state", help="group to read: state (default) or samples/<k>")
    p.set_defaults(func=_cmd_inspect)
    p = sub.add_parser("shear-jam", help="shear an isotropic packing until it shear-jams (or max strain)")
    _add_run_arguments(p)
    p.add_argument("--min-strain", type=finite_float, default=2.0, help="jams before this strain are flagged (paper: 2)")
    p.add_argument("--max-strain", type=finite_float, default=20.0, help="give up (unjammed) after this strain")
    p.set_defaults(func=_cmd_shear_jam)
    p = sub.add_parser("flow", help="steady shear flow below jamming, snapshots every --sample-every")
    _add_run_arguments(p)
    p.add_argument("--strain", type=finite_float, required=True, help="sampled strain after the transient")
    p.add_argument("--transient", type=finite_float, default=1.0, help="strain discarded first (default 1)")
    p.add_argument("--sample-every", type=finite_float, required=True, help="strain between snapshots")
    p.set_defaults(func=_cmd_flow)
    _add_analysis_parsers(sub)
    _add_precision_parser(sub)
    _add_workflow_parsers(sub)
    return parser


def _exit_on_sigterm(signum, frame):
    """SIGTERM (e.g. from Snakemake or a scheduler) unwinds like an exception, so the atomic
    writers remove their temporary files; exit status 128 + 15."""
    raise SystemExit(128 + signal.SIGTERM)


def _sigterm_in(exc: BaseException | None) -> bool:
    """Whether the exception chain of ``exc`` holds the SystemExit of _exit_on_sigterm:
    a SIGTERM that lands while numba's dispatcher runs Python code reaches us wrapped
    in SystemError."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, SystemExit) and exc.code == 128 + signal.SIGTERM:
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


def main(argv=None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # a bad argument (one line printed) or --help
        return int(exc.code or 0)
    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _exit_on_sigterm) if main_thread else None
    try:
        return args.func(args)
    except EXPECTED_ERRORS as exc:
        print(f"jamflow: error: {exc}", file=sys.stderr)
        return 2
    except SystemError as exc:
        if not _sigterm_in(exc):
            raise
        print("jamflow: terminated (SIGTERM)", file=sys.stderr)
        return 128 + signal.SIGTERM
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, previous)
