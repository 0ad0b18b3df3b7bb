"""Run-level robustness: identical files from the same seed, nothing left by a killed run."""
import signal
import subprocess
import sys

import h5py
import numpy as np
import pytest

from processes import wait_for_cpu

TIMING_ATTRS = {"wall_seconds", "time_solve", "time_search"}


def _run(out, *extra):
    cmd = [sys.executable, "-m", "jamflow", "shear-jam", "--dim", "2", "--n", "16", "--phi", "0.78", "--seed", "5",
           "--min-strain", "0", "--out", str(out), *extra]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300)


def _contents(path):
    out = {}
    with h5py.File(path) as h5:
        def visit(name, obj):
            if isinstance(obj, h5py.Dataset):
                out[name] = obj[()]
            for key, value in obj.attrs.items():
                if key not in TIMING_ATTRS:
                    out[f"{name}@{key}"] = value
        h5.visititems(visit)
        for key, value in h5.attrs.items():
            out[f"@{key}"] = value
    return out


def assert_same_state_file(a, b, ignore=TIMING_ATTRS):
    """Two state files with the same datasets and attributes, bit for bit, apart from the
    values of the attributes named in ``ignore`` (at any level)."""
    ca, cb = _contents(a), _contents(b)
    assert ca.keys() == cb.keys(), b
    for key in ca:
        if key.rsplit("@", 1)[-1] in ignore:
            continue
        x, y = np.asarray(ca[key]), np.asarray(cb[key])
        assert np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), (b, key)


def test_same_seed_gives_identical_state_files(tmp_path):
    a, b = tmp_path / "a.h5", tmp_path / "b.h5"
    for path in (a, b):
        assert _run(path, "--max-strain", "0.3").returncode == 0
    assert_same_state_file(a, b)


def test_the_blas_thread_count_does_not_change_a_run(tmp_path):
    """The same flow run with OpenBLAS allowed 1 or 2 threads: the same positions, bit for bit
    (they differed by 3e-14 d after 510 events before jamflow pinned its BLAS to one thread)."""
    import os

    runs = []
    for threads in ("1", "2"):
        out = tmp_path / f"blas{threads}.h5"
        env = os.environ | {"OPENBLAS_NUM_THREADS": threads, "OMP_NUM_THREADS": threads}
        cmd = [sys.executable, "-m", "jamflow", "flow", "--dim", "2", "--n", "256", "--phi", "0.8", "--seed", "1",
               "--strain", "0.05", "--transient", "0.05", "--sample-every", "0.05", "--out", str(out)]
        assert subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env).returncode == 0
        runs.append(_contents(out))
    for key in runs[0]:
        if key.endswith("positions"):
            assert np.array_equal(runs[0][key], runs[1][key]), key


BLAS_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
PINNED = """
import json, os
import numpy
from threadpoolctl import threadpool_info

def blas():  # by library path: threadpool_info's order changes from run to run
    return {i["filepath"]: i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"}

import jamflow.pipeline.runs
from jamflow.engine.blas_threads import pinned_blas

variables = {k: os.environ.get(k) for k in %r}
before = blas()
with pinned_blas():
    inside = blas()
after = blas()
print(json.dumps({"variables": variables, "before": before, "inside": inside, "after": {k: after[k] for k in before}}))
""" % (BLAS_VARIABLES,)


def test_importing_jamflow_sets_no_thread_count_and_a_run_pins_one():
    """Importing jamflow leaves the thread variables and the BLAS limits alone (a notebook keeps its
    own); pinned_blas, around every run and analysis, limits each BLAS library it loads (numpy's,
    scipy's, CHOLMOD's) to one thread and gives the previous limits back."""
    import json
    import os

    env = {k: v for k, v in os.environ.items() if k not in BLAS_VARIABLES and k != "JAMFLOW_BLAS_THREADS"}
    proc = subprocess.run([sys.executable, "-c", PINNED], capture_output=True, text=True, timeout=120, env=env)
    assert proc.returncode == 0, proc.stderr
    seen = json.loads(proc.stdout)
    assert seen["variables"] == dict.fromkeys(BLAS_VARIABLES)
    assert seen["after"] == seen["before"] and len(seen["inside"]) >= 3 and set(seen["inside"].values()) == {1}


def test_the_thread_count_variable_is_checked(monkeypatch):
    from jamflow.engine.blas_threads import blas_threads

    monkeypatch.setenv("JAMFLOW_BLAS_THREADS", "2")
    assert blas_threads() == 2
    for bad in ("0", "-1", "two", ""):
        monkeypatch.setenv("JAMFLOW_BLAS_THREADS", bad)
        with pytest.raises(ValueError, match="JAMFLOW_BLAS_THREADS"):
            blas_threads()

def test_killed_run_leaves_no_file(tmp_path):
    out = tmp_path / "killed.h5"
    cmd = [sys.executable, "-m", "jamflow", "shear-jam", "--dim", "2", "--n", "32", "--phi", "0.70", "--seed", "1",
           "--min-strain", "0", "--max-strain", "200", "--out", str(out)]  # ~15 CPU s, 0.7 of them start-up
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wait_for_cpu(proc, 2.0)  # mid-run however loaded the machine is (a 4 s sleep may not reach the run)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    assert list(tmp_path.iterdir()) == []


def test_pruning_gives_the_same_bits_every_call():
    """Lanczos used ARPACK's own random start: two calls differed in the last bits of omega_min2
    (and two `jamflow prune` processes in their CSVs)."""
    from jamflow.analysis.prune import prune_state
    from synthetic import soft_packing

    state = soft_packing(32, 2, 0.86, seed=2)
    for warm in (False, True):
        a, b = (prune_state(state, [0, 5, 10, 15, 20], warm_start=warm).drop(columns="seconds") for _ in range(2))
        for col in a.columns:
            x, y = a[col].to_numpy(), b[col].to_numpy()
            assert np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), col
