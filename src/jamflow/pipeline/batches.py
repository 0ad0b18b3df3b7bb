"""Several shear-jam runs of one ensemble in one process, into one folder.

A process costs ~3 CPU s before its first event (imports, numba's cache), as much as a
3D N = 64 run itself, so the workflow runs a scene's seeds in batches (scene key
``shear_jam.runs_per_job``). A batch's folder ``DIR`` (a Snakemake ``directory()``
output) holds ``seed<s>.h5`` and ``seed<s>.json`` for each of its seeds, the files one
``jamflow workflow run`` would write.

The runs are made in the work folder ``DIR.partial``, which Snakemake does not know
about: after a crash it keeps the finished runs and the checkpoints of the unfinished
one, and the same command continues from there. It is renamed to ``DIR`` once every
run is done, so ``DIR`` never holds half a batch. A work folder made by another request
(other seeds, strains, engine settings) is discarded, not continued.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
from pathlib import Path

STAMP = "batch.json"
"""The request a work folder was made for (its arguments, JSON) inside DIR.partial."""

_NOT_REQUEST = ("dir", "checkpoint_every", "call", "func", "step_func", "command_name", "step")


def seed_file(folder, seed: int, suffix: str) -> Path:
    """``folder``/seed<seed><suffix>: a run's state file (.h5) or outcome (.json) in a batch."""
    return Path(folder) / f"seed{int(seed)}{suffix}"


def work_folder(folder) -> Path:
    """The folder in which the batch ``folder`` is made."""
    folder = Path(folder)
    return folder.with_name(folder.name + ".partial")


def _request(args: argparse.Namespace) -> dict:
    return {k: v for k, v in sorted(vars(args).items()) if k not in _NOT_REQUEST}


def _refuse_existing(folder: Path, again: str) -> None:
    """ValueError if the output folder exists (a batch folder is written once, whole)."""
    if os.path.lexists(folder):
        raise ValueError(f"{folder} exists: remove it to {again}")


def _empty_folder(work: Path) -> None:
    """``work`` as a new empty folder, whatever was there (a folder, a file, a link)."""
    if work.is_dir() and not work.is_symlink():
        shutil.rmtree(work)
    elif os.path.lexists(work):
        work.unlink()
    work.mkdir(parents=True)


def _prepare(work: Path, request: dict) -> None:
    """Make ``work``, or keep it when it was made for ``request``; anything else there goes."""
    stamp = work / STAMP
    if work.is_dir() and stamp.is_file():
        try:
            same = json.loads(stamp.read_text()) == request
        except (OSError, ValueError):
            same = False
        if same:
            return
    _empty_folder(work)
    from jamflow.core.table_files import write_json

    write_json(stamp, request)


def run_batch(args: argparse.Namespace, run_one) -> tuple[int, int]:
    """The runs ``args.seeds`` into the folder ``args.dir``; ``run_one(args, out, outcome)``
    makes one run from a copy of ``args`` with its ``seed`` set (it records expected
    failures in the outcome, as ``jamflow workflow run`` does). Returns (runs made, runs
    kept from an interrupted batch). ``args.dir`` must not exist yet (ValueError): a batch
    is written once, whole."""
    folder = Path(args.dir)
    _refuse_existing(folder, "run the batch again")
    work = work_folder(folder)
    _prepare(work, _request(args))
    made = kept = 0
    for seed in args.seeds:
        h5, outcome = seed_file(work, seed, ".h5"), seed_file(work, seed, ".json")
        if outcome.is_file():  # written last: the run finished before a crash
            kept += 1
            continue
        run_args = argparse.Namespace(**(vars(args) | {"seed": seed, "out": str(h5)}))
        run_one(run_args, str(h5), str(outcome))
        made += 1
    (work / STAMP).unlink()
    os.rename(work, folder)
    return made, kept


def jammed_seeds(batch) -> list[int]:
    """The seeds of a batch folder whose outcome is 'jammed', ascending."""
    seeds = []
    for outcome in Path(batch).glob("seed*.json"):
        if json.loads(outcome.read_text()).get("outcome") == "jammed":
            seeds.append(int(outcome.stem.removeprefix("seed")))
    return sorted(seeds)


def analyse_batch(args: argparse.Namespace, call) -> int:
    """``call`` (the prune command's) on each jammed run of the batch folder ``args.batch``,
    into the folder ``args.dir``: seed<s>.csv, and seed<s>.h5 with ``args.spectra``. Made in
    a work folder renamed at the end (a left-over one is discarded); returns the number of
    runs analysed. ``args.batch`` must be a folder and ``args.dir`` must not exist yet
    (ValueError, before anything is made)."""
    if not Path(args.batch).is_dir():
        raise ValueError(f"batch folder {args.batch} not found")
    folder = Path(args.dir)
    _refuse_existing(folder, "analyse the batch again")
    work = work_folder(folder)
    _empty_folder(work)
    seeds = jammed_seeds(args.batch)
    for seed in seeds:
        one = {"file": str(seed_file(args.batch, seed, ".h5")), "out": str(seed_file(work, seed, ".csv")),
               "spectra_out": str(seed_file(work, seed, ".h5")) if args.spectra else None}
        print(call(argparse.Namespace(**(vars(args) | one))))
    os.rename(work, folder)
    return len(seeds)
