"""Command line: ``jamflow <command> ...`` (also ``python -m jamflow``).

Every expected failure (bad arguments, invalid input files, numerical failures
the code detects) ends with one line ``jamflow: error: ...`` and exit code 2.
"""
from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
import threading
from pathlib import Path

from jamflow._signals import STOP_SIGNALS
from jamflow._signals import exit_on_signal as _exit_on_signal
from jamflow.bench.cli import add_bench_parser
from jamflow.core.errors import EXPECTED_ERRORS
from jamflow.pipeline.arguments import ANALYSES, RUNS, add_scan_arguments, relation_error, seed_list_arg
from jamflow.pipeline.commands import add_workflow_parser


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


def _report(args) -> int:
    """Run the command's call (jamflow.pipeline.arguments) and print its report line."""
    print(args.call(args))
    return 0


def _cmd_plan(args) -> int:
    from jamflow.core.provenance import CODE_ROOT
    from jamflow.pipeline.plan import load_costs, plan, summary_line
    from jamflow.pipeline.scenes import load_scene

    root = Path(args.root) if args.root else CODE_ROOT
    cfg = load_scene({"scene": args.scene}, root)
    table = plan(cfg, load_costs(args.costs or root / "config" / "costs.yaml"))
    print(f"scene {args.scene}: {summary_line(table, cfg)}")
    print(table.to_markdown(index=False, floatfmt=".3g"))
    return 0


def _cmd_scan(args) -> int:
    from jamflow.analysis.jamming_strains import outcome_fractions
    from jamflow.core.atomic import check_outputs
    from jamflow.core.table_files import write_csv
    from jamflow.pipeline.arguments import engine_config
    from jamflow.pipeline.scan import jamming_scan

    check_outputs([args.out])
    runs = jamming_scan(args.dim, args.n, args.phi, args.seeds, args.min_strain, args.max_strain,
                        engine_config(args), args.jobs, log=lambda line: print(line, file=sys.stderr))
    summary = outcome_fractions(runs, by=("phi",))
    write_csv(args.out, runs, {"what": "jamming-strain scan (jamflow scan)", "min_strain": args.min_strain,
                               "max_strain": args.max_strain})
    print(summary.to_markdown(index=False, floatfmt=".3g"))
    return 0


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
    from jamflow.core.atomic import atomic_write_all, check_outputs
    from jamflow.core.table_files import csv_writer, text_writer
    from jamflow.engine.packing import validate_request

    seeds = args.seeds
    if not seeds:
        raise ValueError("--seeds: give at least one seed")
    check_outputs([args.out, args.md])  # before the work
    for dim, n, phi in args.system:
        validate_request(dim, n, phi)
    table = run(args.system, seeds)
    summary = summarize(table)
    meta = {"what": "float64 (sparse, dense) vs longdouble QR reference for p and omega_min^2 of N = T^t T",
            "systems": json.dumps(args.system), "seeds": json.dumps(seeds), "summary": json.dumps(summary)}
    text = markdown(table, summary)
    atomic_write_all([(args.out, csv_writer(table, meta)), (args.md, text_writer(text))])
    print(f"{args.out}: {len(table)} networks; float64 p within {summary['rel_tol']:g} up to cond "
          f"{summary['cond_at_tol']:.3g}")
    return 0


def _add_precision_parser(sub) -> None:
    p = sub.add_parser("precision", help="numerical stress test: float64 vs longdouble p, omega_min near jamming")
    p.add_argument("--system", type=_system, action="append", required=True,
                   help="D,N,phi of a shear-jammed system (repeatable), e.g. 2,32,0.82")
    p.add_argument("--seeds", type=seed_list_arg, required=True, help="comma-separated seeds of every system")
    p.add_argument("--out", required=True, help="CSV table, one row per network")
    p.add_argument("--md", required=True, help="markdown summary")
    p.set_defaults(func=_cmd_precision)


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
    for name, (add, helptext) in (RUNS | ANALYSES).items():
        p = sub.add_parser(name, help=helptext)
        add(p)
        p.set_defaults(func=_report)
    _add_precision_parser(sub)
    p = sub.add_parser("scan", help="where a (D, N) shear-jams: outcome fractions at a few phi, a few seeds each")
    add_scan_arguments(p)
    p.set_defaults(func=_cmd_scan)
    p = sub.add_parser("plan", help="jobs, CPU hours and memory of a scene, per stage, from the measured costs")
    p.add_argument("--scene", required=True, help="a scene of config/scenes (smoke, default, paper, ...)")
    p.add_argument("--costs", help="measured costs (default: config/costs.yaml of the checkout)")
    p.add_argument("--root", help="the checkout holding config/ (default: this package's)")
    p.set_defaults(func=_cmd_plan)
    add_workflow_parser(sub)
    add_bench_parser(sub)
    return parser


def _signal_exit_in(exc: BaseException | None) -> int | None:
    """The exit status of _exit_on_signal's SystemExit in the exception chain of ``exc``
    (a signal that lands while numba's dispatcher runs Python code reaches us wrapped in
    SystemError), None when there is none."""
    codes = {128 + s for s in STOP_SIGNALS}
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, SystemExit) and exc.code in codes:
            return int(exc.code)
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None


def _quiet_stdout() -> None:
    """After a reader closed our stdout (``jamflow inspect F | head``): send what is left
    to /dev/null, so that the interpreter's final flush does not fail again."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)


COMPILING = "[jamflow] compiling the numba kernels once (up to ~1 min; later runs load them from the cache)..."
"""What a command that runs the engine prints (stderr) when numba starts compiling (a cold cache:
a first use, or the first run after a source edit), so that a first use does not look like a hang."""


def compile_notice(args):
    """A context in which numba's first compilation prints COMPILING on stderr, once: for the
    warm-up (`jamflow workflow warm`, whose work is compiling), and for a run (shear-jam, flow, the
    workflow's runs) on a terminal; kernels loaded from the cache compile nothing and print nothing.
    A null context otherwise: a script or a log sees only a run's own lines (an error's one line)."""
    run = getattr(args, "kind", None) in RUNS and sys.stderr.isatty()
    if not run and getattr(args, "step", None) != "warm":
        return contextlib.nullcontext()
    from numba.core import event

    class Notice(event.Listener):
        said = False

        def on_start(self, _event):
            if not self.said:
                self.said = True
                print(COMPILING, file=sys.stderr, flush=True)

        def on_end(self, _event):
            pass

    return event.install_listener("numba:compile", Notice())


def main(argv=None) -> int:
    if sys.stdout is None:  # started with stdout closed (`jamflow inspect F >&-`): reports go nowhere
        sys.stdout = open(os.devnull, "w")
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # a bad argument (one line printed) or --help
        return int(exc.code or 0)
    problem = relation_error(args)  # two flags that bound each other, before any work
    if problem:
        print(f"jamflow: error: {args.command}: {problem}", file=sys.stderr)
        return 2
    main_thread = threading.current_thread() is threading.main_thread()
    previous = {s: signal.signal(s, _exit_on_signal) for s in STOP_SIGNALS} if main_thread else {}
    try:
        with compile_notice(args):
            code = args.func(args)
        sys.stdout.flush()  # a closed pipe shows here, not in the interpreter's exit
        return code
    except BrokenPipeError:  # an OSError, but the reader's choice, not an error of ours
        _quiet_stdout()
        return 128 + signal.SIGPIPE
    except EXPECTED_ERRORS as exc:
        print(f"jamflow: error: {exc}", file=sys.stderr)
        return 2
    except SystemError as exc:
        code = _signal_exit_in(exc)
        if code is None:
            raise
        print(f"jamflow: terminated ({signal.Signals(code - 128).name})", file=sys.stderr)
        return code
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
