"""Command line: ``jamflow <command> ...`` (also ``python -m jamflow``).

Every expected failure (bad arguments, invalid input files, numerical failures
the code detects) ends with one line ``jamflow: error: ...`` and exit code 2.
"""
from __future__ import annotations

import argparse
import sys

from .geometry import GeometryError
from .io import StateFileError

EXPECTED_ERRORS = (StateFileError, GeometryError, ValueError)


def _cmd_inspect(args) -> int:
    from .io import read_header, read_state
    from .observables import state_summary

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


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="jamflow", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("inspect", help="print N, D, phi, strain, Nc, N', z, z_c, p, mu, overlap of a state file")
    p.add_argument("file")
    p.add_argument("--group", default="state", help="group to read: state (default) or samples/<k>")
    p.set_defaults(func=_cmd_inspect)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except EXPECTED_ERRORS as exc:
        print(f"jamflow: error: {exc}", file=sys.stderr)
        return 2
