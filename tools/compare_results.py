"""Compare two results/<scene> trees of the same scene run by two code versions (or two
executors): HDF5 datasets bitwise, their attributes except timing and provenance, CSV tables
value for value (NaN equal to NaN) except timing columns, JSON/Markdown/LaTeX text except
provenance lines. Figures are not compared.

Usage: python tools/compare_results.py RESULTS_A RESULTS_B   (exit status 1 on a difference)
"""
import re
import sys
from pathlib import Path

import h5py
import numpy as np
import pandas as pd

TIMING = re.compile(r"^inputs$|wall|seconds|cpu|time|git_commit|date|host|jamflow_version|machine")
"""Attributes and columns that differ between identical runs (timings, provenance; the
inputs' sha256 covers files with timing attributes)."""
PROVENANCE_LINE = re.compile(r"^# inputs|git_commit|provenance|config_hash|date|wall|seconds")


def same(a, b) -> bool:
    """Equal values, NaN equal to NaN."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        return a.shape == b.shape and np.array_equal(a, b, equal_nan=a.dtype.kind == "f" and b.dtype.kind == "f")
    return a == b or (isinstance(a, float) and isinstance(b, float) and a != a and b != b)


def compare_h5(a, b, where: str, diffs: list) -> int:
    """Append the differences of two HDF5 objects to diffs; the number of datasets compared."""
    for key in sorted(set(a.attrs) | set(b.attrs)):
        if not TIMING.search(key) and not same(a.attrs.get(key), b.attrs.get(key)):
            diffs.append(f"{where} attr {key}: {a.attrs.get(key)!r} != {b.attrs.get(key)!r}")
    if isinstance(a, h5py.Dataset):
        if not same(a[()], b[()]):
            diffs.append(f"{where}: data differ")
        return 1
    if set(a) != set(b):
        diffs.append(f"{where}: members {sorted(set(a) ^ set(b))}")
    return sum(compare_h5(a[k], b[k], f"{where}/{k}", diffs) for k in sorted(set(a) & set(b)))


def compare_csv(pa: Path, pb: Path) -> bool:
    try:
        ta, tb = pd.read_csv(pa, comment="#"), pd.read_csv(pb, comment="#")
    except pd.errors.EmptyDataError:
        return pa.read_text() == pb.read_text() or not pd.read_csv(pb, comment="#").shape[0]
    keep = [c for c in ta.columns if not TIMING.search(c)]
    return list(ta.columns) == list(tb.columns) and ta[keep].equals(tb[keep])


def compare_text(pa: Path, pb: Path) -> bool:
    def lines(p):
        return [line for line in p.read_text().splitlines() if not PROVENANCE_LINE.search(line)]
    return lines(pa) == lines(pb)


def main(a_root: Path, b_root: Path) -> int:
    diffs, datasets = [], 0
    files = sorted(p.relative_to(a_root) for p in a_root.rglob("*") if p.is_file())
    for rel in files:
        pa, pb = a_root / rel, b_root / rel
        if not pb.exists():
            diffs.append(f"missing {rel}")
        elif rel.suffix == ".h5":
            with h5py.File(pa) as a, h5py.File(pb) as b:
                datasets += compare_h5(a, b, str(rel), diffs)
        elif rel.suffix == ".csv" and not compare_csv(pa, pb):
            diffs.append(f"{rel}: table differs")
        elif rel.suffix in (".md", ".tex", ".json") and not compare_text(pa, pb):
            diffs.append(f"{rel}: text differs")
    print(f"{len(files)} files, {datasets} datasets compared; {len(diffs)} differences")
    for d in diffs[:30]:
        print(" ", d)
    return 1 if diffs else 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1]), Path(sys.argv[2])))
