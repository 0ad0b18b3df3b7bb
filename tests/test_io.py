import h5py
import numpy as np
import pytest

from jamflow.cli import main
from jamflow.core.errors import StateFileError
from jamflow.core.geometry import Box
from jamflow.core.state_file import State, read_samples, read_state, write_states

EXAMPLE_PHI = 8 * np.pi * 0.5**2 / 6.0**2
"""Packing fraction of example_state: 8 disks of radius 0.5 in a 6 x 6 box."""


def example_state(n=8, dim=2):
    rng = np.random.default_rng(0)
    box = Box(np.full(dim, 6.0), 0.7)
    x = rng.uniform(0, 6, (n, dim))
    pairs = np.array([[0, 1], [1, 2], [2, 5]])
    return State(x, np.full(n, 0.5), box, pairs, np.array([1.0, 0.5, 0.25]), {"jammed": True})


def test_round_trip(tmp_path):
    s = example_state()
    path = write_states(tmp_path / "a.h5", {"phi": EXAMPLE_PHI, "seed": 3}, state=s, samples=[s, s])
    header, back = read_state(path)
    assert header["format"] == "jamflow-state/1" and header["seed"] == 3 and header["dim"] == 2
    assert np.array_equal(back.positions, s.positions) and np.array_equal(back.pairs, s.pairs)
    assert back.box.strain == s.box.strain and back.attrs["jammed"] is True
    with h5py.File(path) as h5:
        assert h5["state"].attrs["le_offset"] == pytest.approx(s.box.le_offset)
    _, samples = read_samples(path)
    assert len(samples) == 2
    assert not list(tmp_path.glob(".*tmp"))


def test_truncated_and_foreign_files(tmp_path):
    path = write_states(tmp_path / "a.h5", {"phi": EXAMPLE_PHI, "seed": 3}, state=example_state())
    raw = path.read_bytes()
    (tmp_path / "trunc.h5").write_bytes(raw[: len(raw) // 2])
    with pytest.raises(StateFileError, match="not a valid jamflow state file"):
        read_state(tmp_path / "trunc.h5")
    with h5py.File(tmp_path / "foreign.h5", "w") as h5:
        h5["x"] = 1
    with pytest.raises(StateFileError, match="format"):
        read_state(tmp_path / "foreign.h5")
    (tmp_path / "text.h5").write_text("hello")
    with pytest.raises(StateFileError):
        read_state(tmp_path / "text.h5")


@pytest.mark.parametrize("mutate", ["nan", "pair_out_of_range", "shape", "duplicate"])
def test_corrupt_content(tmp_path, mutate):
    path = write_states(tmp_path / "a.h5", {"phi": EXAMPLE_PHI, "seed": 3}, state=example_state())
    with h5py.File(path, "r+") as h5:
        if mutate == "nan":
            h5["state/positions"][0, 0] = np.nan
        elif mutate == "pair_out_of_range":
            h5["state/contacts/pairs"][0, 1] = 99
        elif mutate == "shape":
            del h5["state/radii"]
            h5["state/radii"] = np.ones(3)
        elif mutate == "duplicate":
            h5["state/contacts/pairs"][1] = h5["state/contacts/pairs"][0]
    with pytest.raises(StateFileError):
        read_state(path)


def test_failed_write_leaves_nothing(tmp_path):
    s = example_state()
    s.forces = object()  # not writable as a dataset
    with pytest.raises(TypeError):  # h5py cannot store an object
        write_states(tmp_path / "a.h5", {"phi": EXAMPLE_PHI, "seed": 1}, state=s)
    assert list(tmp_path.iterdir()) == []


def test_cli_inspect(tmp_path, capsys):
    path = write_states(tmp_path / "a.h5", {"phi": EXAMPLE_PHI, "seed": 3}, state=example_state())
    assert main(["inspect", str(path)]) == 0
    out = capsys.readouterr().out
    for key in ("N ", "phi", "strain", "Nc", "N_prime", "z_c", "mu", "max_overlap"):
        assert key in out
    (tmp_path / "bad.h5").write_text("x")
    assert main(["inspect", str(tmp_path / "bad.h5")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("jamflow: error:")


def test_outputs_never_replace_an_input_a_device_or_each_other(tmp_path, capsys):
    # prune X --out X used to exit 0 having replaced its own input; a FIFO stands in for a device
    import os

    from jamflow.cli import main
    from jamflow.core.atomic import atomic_write, check_outputs
    state = tmp_path / "run.h5"
    assert main(["shear-jam", "--dim", "2", "--n", "16", "--phi", "0.84", "--seed", "1", "--min-strain", "0",
                 "--max-strain", "1", "--out", str(state)]) == 0
    before = state.read_bytes()
    capsys.readouterr()
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    cases = [(["prune", str(state), "--out", str(state)], "same file as an input"),
             (["prune", str(state), "--out", str(tmp_path / "a.csv"), "--spectra-out", str(tmp_path / "a.csv")],
              "same file as another output"),
             (["flow-analysis", str(state), "--out", str(tmp_path / "b.csv"), "--spectra-out", str(state)],
              "same file as an input"),
             (["prune", str(state), "--out", str(fifo)], "not a regular file"),
             (["shear-jam", "--dim", "2", "--n", "16", "--phi", "0.8", "--seed", "1", "--out", str(tmp_path)],
              "not a regular file")]
    for argv, needle in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and needle in err, (argv, err)
    assert state.read_bytes() == before and fifo.exists() and not fifo.is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pipe", "run.h5"]
    # a hard link is the same file too
    os.link(state, tmp_path / "link.h5")
    with pytest.raises(ValueError, match="same file"):
        check_outputs([tmp_path / "link.h5"], [str(state)])
    # the mode of a written file follows the umask, not mkstemp's 0600
    old = os.umask(0o022)
    try:
        out = atomic_write(tmp_path / "m.txt", lambda tmp: open(tmp, "w").write("x"))
    finally:
        os.umask(old)
    assert (out.stat().st_mode & 0o777) == 0o644


def test_a_write_removes_the_temporaries_of_dead_writers_only(tmp_path):
    # a SIGKILL mid-write leaves .<name>.<host>.<pid>.*.tmp behind; the next write of the same file
    # removes it if that process is gone, and leaves a live writer's (and other names') alone
    import os
    import socket
    import subprocess
    import sys

    from jamflow.core.atomic import atomic_write
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    dead_pid = int(dead.stdout)
    host = socket.gethostname()
    orphan = tmp_path / f".out.txt.{host}.{dead_pid}.abc.tmp"
    live = tmp_path / f".out.txt.{host}.{os.getppid()}.def.tmp"
    other = tmp_path / f".other.txt.{host}.{dead_pid}.ghi.tmp"
    for p in (orphan, live, other):
        p.write_text("partial")
    atomic_write(tmp_path / "out.txt", lambda tmp: open(tmp, "w").write("done"))
    assert not orphan.exists() and live.exists() and other.exists()
    assert (tmp_path / "out.txt").read_text() == "done"


def test_an_output_that_cannot_be_written_is_refused_before_the_run(tmp_path, capsys, monkeypatch):
    import os

    import jamflow.engine.packing
    from jamflow.cli import main

    def no_run(*args, **kwargs):
        raise AssertionError("the run started before its output path was checked")

    monkeypatch.setattr(jamflow.engine.packing, "isotropic_packing", no_run)
    regular = tmp_path / "plain"
    regular.write_text("x")
    locked = tmp_path / "locked"
    locked.mkdir()
    os.chmod(locked, 0o500)
    cases = [(regular / "run.h5", "is not a directory"), (tmp_path / ("n" * 250 + ".h5"), "name is too long")]
    if os.geteuid() != 0:  # root writes anywhere
        cases.append((locked / "run.h5", "not writable"))
    for out, needle in cases:
        assert main(["shear-jam", "--dim", "2", "--n", "32", "--phi", "0.8", "--seed", "1", "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and needle in err, err
    os.chmod(locked, 0o700)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["locked", "plain"]


def test_the_outputs_of_one_command_appear_together_or_not_at_all(tmp_path):
    # prune --spectra-out to an unwritable place used to leave the CSV at --out
    from jamflow.core.atomic import atomic_write_all

    def fails(tmp):
        open(tmp, "w").write("half")
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        atomic_write_all([(tmp_path / "a.csv", lambda tmp: open(tmp, "w").write("table")), (tmp_path / "b.h5", fails)])
    assert list(tmp_path.iterdir()) == []
    paths = atomic_write_all([(tmp_path / "a.csv", lambda tmp: open(tmp, "w").write("table")),
                              (tmp_path / "b.h5", lambda tmp: open(tmp, "w").write("spectra"))])
    assert [p.read_text() for p in paths] == ["table", "spectra"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv", "b.h5"]


@pytest.mark.parametrize("change, needle", [
    (lambda header, s: header.update(phi=5.0), "header phi = 5"),
    (lambda header, s: header.update(phi=EXAMPLE_PHI * (1 + 1e-4)), "fill phi"),
    (lambda header, s: setattr(s, "forces", np.array([1.0, -0.5, 0.25])), "negative contact force"),
    (lambda header, s: setattr(s, "forces", np.zeros(3)), "carries no force"),
])
def test_physically_invalid_states_are_refused(tmp_path, change, needle):
    """A header inconsistent with its particles, a repulsive force below zero, or a jammed state
    without a self-stress is refused in one line by every reader (prune used to accept them)."""
    from jamflow.cli import main

    header, s = {"phi": EXAMPLE_PHI, "seed": 1}, example_state()
    change(header, s)
    path = write_states(tmp_path / "bad.h5", header, state=s)
    with pytest.raises(StateFileError, match=needle):
        read_state(path)
    assert main(["prune", str(path), "--out", str(tmp_path / "x.csv")]) == 2
    assert not (tmp_path / "x.csv").exists()


def test_a_flowing_state_may_carry_no_force(tmp_path):
    s = example_state()
    s.forces, s.attrs = np.zeros(3), {"jammed": False}
    read_state(write_states(tmp_path / "f.h5", {"phi": EXAMPLE_PHI, "seed": 1}, state=s))
