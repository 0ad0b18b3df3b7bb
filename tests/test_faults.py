"""Faults: a shear-jam run killed by SIGTERM leaves nothing at (or next to) its output path
(SIGKILL: test_runs_robustness.py); a Snakemake run of the smoke scene killed mid-run
finishes with --rerun-incomplete and reproduces an uninterrupted run (slow: --run-slow)."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from processes import wait_for_cpu, wait_for_handler
from test_runs_robustness import TIMING_ATTRS, assert_same_state_file
from test_workflow import SNAKEMAKE, _copy_repo, _snakemake


def _start_long_run(out):
    """A shear-jam run of ~15 CPU s (0.7 of them start-up)."""
    cmd = [sys.executable, "-m", "jamflow", "shear-jam", "--dim", "2", "--n", "32", "--phi", "0.70", "--seed", "1",
           "--min-strain", "0", "--max-strain", "200", "--out", str(out)]
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


@pytest.mark.parametrize("stop", [signal.SIGTERM, signal.SIGINT])
def test_stopped_run_leaves_no_file_and_no_traceback(tmp_path, stop):
    """A scheduler's SIGTERM and a user's Ctrl-C alike: exit 128 + signal, no traceback
    (KeyboardInterrupt's among them), nothing written."""
    out = tmp_path / "stopped.h5"
    proc = _start_long_run(out)
    # not a fixed sleep: under load, 4 s once ended before the handlers were installed (exit -2)
    wait_for_handler(proc)
    wait_for_cpu(proc, 2.0)  # mid-run
    proc.send_signal(stop)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + stop
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert list(tmp_path.iterdir()) == []


def test_sigterm_during_the_write_removes_the_temporary_file(tmp_path, monkeypatch):
    """The handler turns SIGTERM into SystemExit, which atomic_write cleans up after."""
    from jamflow import cli
    from jamflow.core import atomic, state_file

    def slow_write(tmp):
        with open(tmp, "w") as fh:
            fh.write("partial")
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)

    monkeypatch.setattr(state_file, "write_states", lambda path, *a, **k: atomic.atomic_write(path, slow_write))
    out = tmp_path / "x.h5"
    with pytest.raises(SystemExit) as exc:
        cli.main(["shear-jam", "--dim", "2", "--n", "16", "--phi", "0.82", "--seed", "1", "--min-strain", "0",
                  "--max-strain", "1", "--out", str(out)])
    assert exc.value.code == 128 + signal.SIGTERM
    assert list(tmp_path.iterdir()) == []
    assert signal.getsignal(signal.SIGTERM) is not cli._exit_on_signal  # restored after main
    assert signal.getsignal(signal.SIGINT) is not cli._exit_on_signal


def test_sigterm_wrapped_by_numba_exits_quietly(tmp_path, monkeypatch, capsys):
    """A SIGTERM landing in Python code that numba's dispatcher runs (e.g. unpickling a cached
    function) comes back as SystemError from SystemExit(143): one line and exit 143, and the
    atomic writer still removes its temporary file."""
    from jamflow import cli
    from jamflow.core import atomic, state_file

    def terminated_inside_numba(tmp):
        with open(tmp, "w") as fh:
            fh.write("partial")
        try:
            cli._exit_on_signal(signal.SIGTERM, None)
        except SystemExit as exit_:
            raise SystemError("CPUDispatcher returned a result with an exception set") from exit_

    monkeypatch.setattr(state_file, "write_states",
                        lambda path, *a, **k: atomic.atomic_write(path, terminated_inside_numba))
    code = cli.main(["shear-jam", "--dim", "2", "--n", "16", "--phi", "0.82", "--seed", "1", "--min-strain", "0",
                     "--max-strain", "1", "--out", str(tmp_path / "x.h5")])
    assert code == 128 + signal.SIGTERM
    assert capsys.readouterr().err.strip() == "jamflow: terminated (SIGTERM)"
    assert list(tmp_path.iterdir()) == []
    # any other SystemError is a bug and keeps its traceback
    monkeypatch.setattr(state_file, "write_states", lambda *a, **k: (_ for _ in ()).throw(SystemError("other")))
    with pytest.raises(SystemError):
        cli.main(["shear-jam", "--dim", "2", "--n", "16", "--phi", "0.82", "--seed", "1", "--min-strain", "0",
                  "--max-strain", "1", "--out", str(tmp_path / "y.h5")])


def _tables(out):
    """Numeric content of the smoke scene's tables, without timing columns and provenance."""
    tables = {}
    for path in sorted((out / "tables").glob("*.csv")):
        df = pd.read_csv(path, comment="#")
        tables[path.name] = df.drop(columns=[c for c in df.columns if "second" in c or "wall" in c or "time" in c])
    return tables


@pytest.mark.slow
def test_killed_snakemake_resumes_with_rerun_incomplete(tmp_path):
    (tmp_path / "ref").mkdir()
    (tmp_path / "run").mkdir()
    ref = _copy_repo(tmp_path / "ref")
    _snakemake(ref, "--config", "scene=smoke")
    run = _copy_repo(tmp_path / "run")
    proc = subprocess.Popen([str(SNAKEMAKE), "--cores", "2", "--config", "scene=smoke"], cwd=run,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    jam = run / "results" / "smoke" / "runs" / "jam"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(list(jam.rglob("*.h5"))) < 2:
        time.sleep(0.5)
    assert proc.poll() is None, "the workflow finished before it could be killed"
    os.killpg(proc.pid, signal.SIGKILL)  # snakemake and every running job
    proc.wait(timeout=30)
    assert not (run / "results" / "smoke" / "summary.json").exists()
    _snakemake(run, "--unlock", "--config", "scene=smoke")
    _snakemake(run, "--rerun-incomplete", "--config", "scene=smoke")
    a, b = ref / "results" / "smoke", run / "results" / "smoke"
    states = sorted(p.relative_to(a) for p in a.rglob("*.h5"))
    assert states == sorted(p.relative_to(b) for p in b.rglob("*.h5"))
    for rel in states:
        # timing attrs differ, and so does the sha256 of an input file that holds them
        assert_same_state_file(a / rel, b / rel, ignore=TIMING_ATTRS | {"inputs"})
    ta, tb = _tables(a), _tables(b)
    assert ta.keys() == tb.keys() and ta
    for name in ta:
        pd.testing.assert_frame_equal(ta[name], tb[name], check_exact=False, rtol=1e-12, obj=name)
    for k in range(1, 5):
        assert (b / f"fig{k}.pdf").stat().st_size > 1000
    leftovers = [p for p in b.rglob(".*.tmp")]
    assert leftovers == []


def _mount_tmpfs(where, options):
    """Mount a tmpfs at ``where`` (root only); skip the test where that is not allowed."""
    where.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(where)], capture_output=True).returncode:
        pytest.skip("cannot mount a tmpfs here (needs root)")


def _one_error_line(proc) -> str:
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("jamflow: error:"), proc.stderr[-2000:]
    return lines[0]


def test_full_disk_is_one_line_and_leaves_nothing(tmp_path):
    """A flow file larger than the disk: HDF5 used to crash in its close (exit 139) and leave
    its temporary behind, keeping the disk full."""
    disk = tmp_path / "disk"
    _mount_tmpfs(disk, "size=200k")
    try:
        proc = subprocess.run([sys.executable, "-m", "jamflow", "flow", "--dim", "2", "--n", "64", "--phi", "0.7",
                               "--seed", "1", "--strain", "0.5", "--transient", "0", "--sample-every", "0.005",
                               "--out", str(disk / "f.h5")], capture_output=True, text=True, timeout=600)
        assert proc.returncode == 2
        assert "No space left on device" in _one_error_line(proc) and str(disk / "f.h5") in proc.stderr
        assert list(disk.iterdir()) == []
    finally:
        subprocess.run(["umount", str(disk)], capture_output=True)


@pytest.mark.parametrize("where", ["read-only", "proc"])
def test_unwritable_file_systems_are_refused_before_the_run(tmp_path, where):
    """A read-only mount and /proc (where access() says yes as root) are refused at once: the
    run below would take minutes."""
    if where == "read-only":
        disk = tmp_path / "ro"
        _mount_tmpfs(disk, "size=100k,ro")
        out = disk / "sub" / "x.h5"
    else:
        out = Path("/proc") / f"jamflow-{os.getpid()}.h5"
    try:
        proc = subprocess.run([sys.executable, "-m", "jamflow", "shear-jam", "--dim", "2", "--n", "32", "--phi", "0.70",
                               "--seed", "1", "--min-strain", "0", "--max-strain", "50", "--out", str(out)],
                              capture_output=True, text=True, timeout=60)
        assert proc.returncode == 2 and str(out) in _one_error_line(proc)
    finally:
        if where == "read-only":
            subprocess.run(["umount", str(tmp_path / "ro")], capture_output=True)


def test_a_stop_inside_numbas_compiler_ends_at_once():
    """A stop landing in numba's compiler (a first call on a cold cache) used to end in a
    RuntimeError traceback from its cache writer, or be swallowed by an llvmlite callback
    ('Exception ignored on calling ctypes callback function') while the run went on. Stands in
    for the compiler: code of a file in a folder named numba that swallows every exception."""
    compiler = ("import os, signal, time\n"
                "def compile_kernel():\n"
                "    try:\n"
                "        os.kill(os.getpid(), signal.SIGTERM)\n"
                "        time.sleep(5)\n"
                "    except BaseException:\n"
                "        pass\n")
    script = ("import signal\nfrom jamflow._signals import STOP_SIGNALS, exit_on_signal\n"
              "for s in STOP_SIGNALS:\n    signal.signal(s, exit_on_signal)\n"
              f"space = {{}}\nexec(compile({compiler!r}, '/site-packages/numba/core/compiler.py', 'exec'), space)\n"
              "space['compile_kernel']()\nprint('the run went on')\n")
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 128 + signal.SIGTERM and "went on" not in proc.stdout
    assert proc.stderr.strip() == "jamflow: terminated (SIGTERM)", proc.stderr
