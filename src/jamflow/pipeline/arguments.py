"""The arguments of the run and analysis commands, shared by ``jamflow <command>`` and
the workflow's ``jamflow workflow run|if-ok <command>``: each ``add_*`` fills a parser
and sets ``call``, the function from the parsed arguments to the jamflow.pipeline.runs
(or .analyses) call (returning its report line). Engine flags are made from EngineConfig's user
settings (jamflow.engine.settings), the others from the settings of jamflow.core.bounds: their
defaults, help and bounds (a value outside is refused in one line, as NaN and infinities are);
bounds between two flags (jamflow.core.bounds.RELATIONS) are checked by ``relation_error``."""
from __future__ import annotations

import argparse
import math
import os

from jamflow.core import bounds
from jamflow.engine.settings import CHECKPOINT_EVERY, EngineConfig, engine_settings, user_settings


def finite_float(text: str) -> float:
    """argparse type: a finite float."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def non_negative_float(text: str) -> float:
    """argparse type: a finite float >= 0."""
    value = finite_float(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r} is negative")
    return value


def positive_float(text: str) -> float:
    """argparse type: a finite float > 0."""
    value = finite_float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"{text!r} is not positive")
    return value


SEED_MAX = 2**63 - 1
"""Seeds are stored as int64 in the state file's header."""


def seed_int(text: str) -> int:
    """argparse type: a random seed, an integer in 0..SEED_MAX."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid seed: {text!r}") from None
    if not 0 <= value <= SEED_MAX:
        raise argparse.ArgumentTypeError(f"seed {text} is outside 0..2**63-1")
    return value


def seed_list_arg(text: str) -> list[int]:
    """argparse type: comma-separated seeds, each in 0..SEED_MAX, at least one and none twice
    (a repeated seed is the same run again)."""
    seeds = [seed_int(v) for v in text.split(",") if v.strip()]
    if not seeds:
        raise argparse.ArgumentTypeError(f"no seed in {text!r}")
    repeated = sorted({s for s in seeds if seeds.count(s) > 1})
    if repeated:
        raise argparse.ArgumentTypeError(f"seed {repeated[0]} is given twice (the same run)")
    return seeds


def setting_type(setting: bounds.Setting):
    """argparse type of ``setting``: an integer, a finite float or one of its choices, within its
    bounds; ArgumentTypeError (one line naming the setting) otherwise."""
    def parse(text: str):
        if setting.bound.kind == "integer":
            try:
                value = int(text)
            except ValueError:
                raise argparse.ArgumentTypeError(f"invalid int value: {text!r}") from None
        else:
            value = finite_float(text) if setting.bound.kind == "number" else text
        problem = setting.bound.problem(value)
        if problem:
            raise argparse.ArgumentTypeError(f"{setting.name} = {text}: {problem}")
        return value

    return parse


def setting_list_type(setting: bounds.Setting):
    """argparse type: comma-separated values of ``setting`` (setting_type), at least one."""
    parse = setting_type(setting)

    def parse_list(text: str) -> list:
        values = [parse(v) for v in text.split(",") if v.strip()]
        if not values:
            raise argparse.ArgumentTypeError(f"expected comma-separated values of {setting.name}, got {text!r}")
        return values

    return parse_list


def add_setting(p, setting: bounds.Setting, required: bool = False, as_list: bool = False) -> None:
    """The flag ``--<setting name>`` of ``setting`` (with ``as_list``: comma-separated values):
    its type and bounds, its default unless ``required``, its help with unit and bounds."""
    default = None if required else setting.default
    shown = "" if default is None else f"; default {default:g}" if isinstance(default, float) else \
        f"; default {default}"
    unit = f" [{setting.unit}]" if setting.unit else ""
    p.add_argument(_flag(setting.name), type=(setting_list_type if as_list else setting_type)(setting),
                   required=required, default=default,
                   help=f"{setting.help.replace('`', '')}{unit} ({setting.bound.text()}{shown})")


def relation_error(args) -> str | None:
    """The first broken bound between two of the parsed ``args`` (jamflow.core.bounds.RELATIONS,
    e.g. min_strain below max_strain) as one line, None when there is none."""
    problems = bounds.relation_problems(vars(args))
    return problems[0] if problems else None


def int_list(text: str) -> list[int]:
    """argparse type: comma-separated integers ('' is the empty list)."""
    try:
        return [int(v) for v in text.split(",") if v.strip()] if text else []
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r}") from None


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def engine_config(args) -> EngineConfig:
    """EngineConfig from the engine flags of ``args`` (see add_run_arguments)."""
    return EngineConfig(**{f.name: getattr(args, f.name) for f in user_settings()})


def _engine_flags(p) -> None:
    for setting in engine_settings():
        add_setting(p, setting)


def add_scan_arguments(p) -> None:
    """``jamflow scan``: D, N, the phi and seeds to try, the strain window, workers, the CSV."""
    p.add_argument("--dim", type=int, required=True, choices=(2, 3), help="dimension D")
    add_setting(p, bounds.N, required=True)
    add_setting(p, bounds.PHI, required=True, as_list=True)
    p.add_argument("--seeds", type=seed_list_arg, required=True, help="comma-separated seeds (each phi)")
    add_setting(p, bounds.MIN_STRAIN)
    add_setting(p, bounds.MAX_STRAIN, required=True)
    add_setting(p, bounds.JOBS)
    p.add_argument("--out", required=True, help="CSV, one row per run")
    _engine_flags(p)


def add_run_arguments(p, batch: bool = False) -> None:
    """The start of a run (D, N, phi, seed), its output, and one flag per engine user setting;
    with ``batch``, several seeds (--seeds) into one folder (--dir) instead of --seed, --out."""
    p.add_argument("--dim", type=int, required=True, choices=(2, 3), help="dimension D")
    add_setting(p, bounds.N, required=True)
    add_setting(p, bounds.PHI, required=True)
    if batch:
        p.add_argument("--seeds", type=seed_list_arg, required=True, help="comma-separated seeds, one run each")
        p.add_argument("--dir", required=True, help="batch folder (jamflow.pipeline.batches), must not exist")
    else:
        p.add_argument("--seed", type=seed_int, required=True,
                       help="random seed of the isotropic start (0..2**63-1)")
        p.add_argument("--out", required=True, help="output state file (.h5)")
    # a string default goes through type=, so a bad JAMFLOW_CHECKPOINT_EVERY is refused like a bad flag
    p.add_argument("--checkpoint-every", type=non_negative_float, metavar="SECONDS",
                   default=os.environ.get("JAMFLOW_CHECKPOINT_EVERY", str(CHECKPOINT_EVERY)),
                   help="CPU seconds between checkpoints OUT.ckpt, from which the same command continues "
                        f"(default: $JAMFLOW_CHECKPOINT_EVERY, else {CHECKPOINT_EVERY:g}; 0: at every resync point)")
    _engine_flags(p)


def _shear_jam(args) -> str:
    from jamflow.pipeline.runs import shear_jam

    return shear_jam(args.out, args.dim, args.n, args.phi, args.seed, args.min_strain, args.max_strain,
                     engine_config(args), args.checkpoint_every)


def add_shear_jam(p, batch: bool = False) -> None:
    add_run_arguments(p, batch)
    add_setting(p, bounds.MIN_STRAIN)
    add_setting(p, bounds.MAX_STRAIN)
    p.set_defaults(call=_shear_jam, kind="shear-jam")


def _flow(args) -> str:
    from jamflow.pipeline.runs import flow

    return flow(args.out, args.dim, args.n, args.phi, args.seed, args.strain, args.transient, args.sample_every,
                engine_config(args), args.checkpoint_every)


def add_flow(p) -> None:
    add_run_arguments(p)
    add_setting(p, bounds.STRAIN, required=True)
    add_setting(p, bounds.TRANSIENT)
    add_setting(p, bounds.SAMPLE_EVERY, required=True)
    p.set_defaults(call=_flow, kind="flow")


def _prune(args) -> str:
    from jamflow.pipeline.analyses import prune

    return prune(args.file, args.out, args.spectra_out, args.m, args.spectra_m, args.m_dense, args.n_log,
                 args.delta_z_max, args.singular_tol, not args.no_warm_start, args.spectra_delta_z)


def add_prune(p, batch: bool = False) -> None:
    """The prune command's arguments; with ``batch``, the jammed runs of a shear-jam batch
    folder (--batch) into one folder (--dir) instead of a file and --out, --spectra-out."""
    if batch:
        p.add_argument("--batch", required=True, help="shear-jam batch folder (jamflow.pipeline.batches)")
        p.add_argument("--dir", required=True, help="output folder: seed<s>.csv (+ .h5 with --spectra) per jammed run")
        p.add_argument("--spectra", action="store_true", help="also write the full spectra (seed<s>.h5)")
    else:
        p.add_argument("file", help="jammed state file (/state forces = f0~)")
        p.add_argument("--out", required=True, help="CSV table, one row per m")
        p.add_argument("--spectra-out", help="HDF5 file with full spectra of N for --spectra-m")
    p.add_argument("--spectra-m", type=int_list, default=[], help="comma-separated m values for full spectra")
    p.add_argument("--spectra-delta-z", type=setting_list_type(bounds.DELTA_Z), default=[],
                   help=f"comma-separated delta z, each a {bounds.DELTA_Z.bound.text()}: the m nearest to each is both "
                        "the grid and --spectra-m")
    p.add_argument("--m", type=int_list, default=[],
                   help="comma-separated m grid (default: 0..m-dense, then log-spaced)")
    for setting in (bounds.M_DENSE, bounds.N_LOG, bounds.DELTA_Z_MAX, bounds.SINGULAR_TOL):
        add_setting(p, setting)
    p.add_argument("--no-warm-start", action="store_true", help="do not warm-start Lanczos from the previous m")
    p.set_defaults(call=_prune)


def _flow_analysis(args) -> str:
    from jamflow.pipeline.analyses import flow_analysis

    return flow_analysis(args.file, args.out, args.spectra_out, args.spectra_every, args.force_tol)


def add_flow_analysis(p) -> None:
    p.add_argument("file", help="flow file (/samples/<k>)")
    p.add_argument("--out", required=True, help="CSV table, one row per sample")
    p.add_argument("--spectra-out", help="HDF5 file with full spectra every --spectra-every samples")
    p.add_argument("--spectra-every", type=int, default=0, help="full spectrum every k-th sample (0: none)")
    p.add_argument("--force-tol", type=finite_float, default=1e-12,
                   help="contacts with f <= tol * max f do not bear force")
    p.set_defaults(call=_flow_analysis)


RUNS = {"shear-jam": (add_shear_jam, "shear an isotropic packing until it shear-jams (or max strain)"),
        "flow": (add_flow, "steady shear flow below jamming, snapshots every --sample-every")}
ANALYSES = {"prune": (add_prune, "constructed configurations: remove the m weakest contacts of a jammed state"),
            "flow-analysis": (add_flow_analysis, "per-snapshot p, z, delta z, omega_min of a flow file")}
"""command name -> (function filling its parser, help line)."""
