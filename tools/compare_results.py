"""Compare two results/<scene> trees of the same scene run by two code versions (or two
executors): HDF5 datasets bitwise, their attributes except timing and provenance, CSV tables
value for value (NaN equal to NaN) except timing columns, JSON/Markdown/LaTeX text except
provenance lines. Figures are not compared.

Usage: python tools/compare_results.py RESULTS_A RESULTS_B   (exit status 1 on a difference)
"""
import sys, re
from pathlib import Path
import h5py, numpy as np
A, B = Path(sys.argv[1]), Path(sys.argv[2])
SKIP_ATTR = re.compile(r"^inputs$|wall|seconds|cpu|time|git_commit|date|host|jamflow_version|machine")
SKIP_LINE = re.compile(r"^# inputs|git_commit|provenance|config_hash|date|wall|seconds")
diffs, n = [], 0
def h5cmp(a, b, where):
    global n
    for k in sorted(set(a.attrs) | set(b.attrs)):
        if SKIP_ATTR.search(k): continue
        va, vb = a.attrs.get(k), b.attrs.get(k)
        if not (np.array_equal(va, vb, equal_nan=va.dtype.kind == "f") if isinstance(va, np.ndarray) else (va == vb or (isinstance(va, float) and va != va and vb != vb))):
            diffs.append(f"{where} attr {k}: {va!r} != {vb!r}")
    if isinstance(a, h5py.Dataset):
        n += 1
        if not np.array_equal(a[()], b[()]): diffs.append(f"{where}: data differ")
        return
    if set(a) != set(b): diffs.append(f"{where}: members {sorted(set(a) ^ set(b))}")
    for k in sorted(set(a) & set(b)):
        h5cmp(a[k], b[k], f"{where}/{k}")
files = sorted(p.relative_to(A) for p in A.rglob("*") if p.is_file())
for rel in files:
    pa, pb = A / rel, B / rel
    if not pb.exists(): diffs.append(f"missing {rel}"); continue
    if rel.suffix == ".h5":
        with h5py.File(pa) as a, h5py.File(pb) as b: h5cmp(a, b, str(rel))
    elif rel.suffix == ".csv":
        import pandas as pd
        try:
            ta, tb = pd.read_csv(pa, comment="#"), pd.read_csv(pb, comment="#")
        except pd.errors.EmptyDataError:
            continue
        keep = [c for c in ta.columns if not SKIP_ATTR.search(c)]
        if list(ta.columns) != list(tb.columns) or not ta[keep].equals(tb[keep]):
            diffs.append(f"{rel}: table differs")
    elif rel.suffix in (".md", ".tex", ".json"):
        la = [l for l in pa.read_text().splitlines() if not SKIP_LINE.search(l)]
        lb = [l for l in pb.read_text().splitlines() if not SKIP_LINE.search(l)]
        if la != lb: diffs.append(f"{rel}: text differs ({sum(x != y for x, y in zip(la, lb))} lines)")
print(f"{len(files)} files, {n} datasets compared; {len(diffs)} differences")
for d in diffs[:30]:
    print(" ", d)
sys.exit(1 if diffs else 0)
