"""Checkpoints (issue 19): a run killed (SIGKILL) after a checkpoint and run again ends in
the state file of an uninterrupted run, bit for bit (timers aside); a checkpoint written by
another run, or damaged, is refused in one line; none is left once the output is written."""
import subprocess
import sys

import pytest

from test_runs_robustness import assert_same_state_file

RESYNC = 50
"""Steps between resync points in these runs (the default, 2000, is longer than they are)."""
KILL_AT = 8
"""The run is killed after its KILL_AT-th checkpoint (step 400 of ~650): 2D N = 256 at phi 0.83
has ~400 closed contacts there, above DENSE_LIMIT, so the trajectory goes through the factor
cache and the warm starts that a resync forgets (smaller sets are solved densely afresh, and a
run that did not resync would still pass)."""

STEPPED_STEP = 4e-5
"""The stepped engine's strain step in these runs: 750 steps over their strain 0.03."""

SCRIPT = f"STEPPED_STEP = {STEPPED_STEP!r}\n" + """
import os, signal, sys
from jamflow.engine.checkpoint import Checkpoints
from jamflow.engine.settings import EngineConfig
from jamflow.engine.simulation import Simulation
from jamflow.engine.stepped import SteppedSimulation
from jamflow.pipeline import runs

kind, out, kill_after, resync, kill_at = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5])
engine_name = sys.argv[6]
saved = []  # steps at which checkpoints were written
windows = []  # runs of steps (Simulation.advance) ended after the kill_at-th checkpoint

def save_and_count(self, sim, progress):
    save(self, sim, progress)
    saved.append(sim.steps)

def advance_or_die(self, *args):  # SIGKILL at the end of the (kill_after + 1)-th window after the kill_at-th checkpoint
    info = advance(self, *args)
    if kill_after >= 0 and len(saved) >= kill_at:
        windows.append(self.steps)
        if len(windows) > kill_after:
            os.kill(os.getpid(), signal.SIGKILL)
    return info

moved_by = SteppedSimulation if engine_name == "stepped" else Simulation
save, advance = Checkpoints.save, moved_by.advance
Checkpoints.save, moved_by.advance = save_and_count, advance_or_die
step = {"strain_step": STEPPED_STEP} if engine_name == "stepped" else {}
engine = EngineConfig(resync_steps=resync, engine=engine_name, **step)
if kind == "shear-jam":
    print(runs.shear_jam(out, 2, 256, 0.83, 5, 0.0, 0.03, engine, checkpoint_every=0))
else:
    print(runs.flow(out, 2, 256, 0.83, 5, 0.02, 0.01, 0.01, engine, checkpoint_every=0))
print("checkpoints", len(saved))
"""


def _run(kind, out, kill_after, resync=RESYNC, kill_at=KILL_AT, engine="exact"):
    return subprocess.run([sys.executable, "-c", SCRIPT, kind, str(out), str(kill_after), str(resync), str(kill_at),
                           engine], capture_output=True, text=True, timeout=600)


@pytest.mark.parametrize("kind,kill_after,engine", [("shear-jam", 0, "exact"), ("shear-jam", 2, "exact"),
                                                    ("flow", 0, "exact"), ("flow", 2, "exact"),
                                                    ("shear-jam", 2, "stepped"), ("flow", 0, "stepped")])
def test_a_killed_run_resumes_to_the_uninterrupted_result(tmp_path, kind, kill_after, engine):
    whole, resumed = tmp_path / "whole.h5", tmp_path / "resumed.h5"
    done = _run(kind, whole, -1, engine=engine)
    assert done.returncode == 0, done.stderr
    assert int(done.stdout.split()[-1]) > KILL_AT, "too short a run to test a resume"
    killed = _run(kind, resumed, kill_after, engine=engine)
    assert killed.returncode == -9, killed.stderr  # SIGKILL
    assert not resumed.exists() and resumed.with_suffix(".h5.ckpt").exists()
    again = _run(kind, resumed, -1, engine=engine)
    assert again.returncode == 0, again.stderr
    assert not resumed.with_suffix(".h5.ckpt").exists()
    assert_same_state_file(whole, resumed)


def _cli(out, *extra):
    cmd = [sys.executable, "-m", "jamflow", "shear-jam", "--dim", "2", "--n", "256", "--phi", "0.83", "--seed", "5",
           "--min-strain", "0", "--max-strain", "0.03", "--out", str(out), *extra]  # SCRIPT's shear-jam run
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300)


def test_a_checkpoint_of_another_run_or_a_damaged_one_is_refused(tmp_path):
    out = tmp_path / "run.h5"
    killed = _run("shear-jam", out, 0, kill_at=1)
    assert killed.returncode == -9
    ckpt = out.with_suffix(".h5.ckpt")
    # other arguments (the seed; the checkpoint's resync_steps also differs from the CLI's default)
    other = _cli(out, "--seed", "6")
    assert other.returncode == 2 and not out.exists()
    assert other.stderr.count("\n") == 1, other.stderr
    assert "differs in args seed, engine resync_steps);" in other.stderr, other.stderr
    ckpt.write_bytes(ckpt.read_bytes()[:200])  # truncated
    damaged = _cli(out)
    assert damaged.returncode == 2 and damaged.stderr.count("\n") == 1 and "cannot be read" in damaged.stderr
    assert ckpt.exists(), "a refused checkpoint is left for the user to inspect or delete"


def test_checkpoint_interval_must_be_a_non_negative_number(tmp_path):
    for bad in ("-1", "nan", "x"):
        res = _cli(tmp_path / "x.h5", "--checkpoint-every", bad)
        assert res.returncode == 2 and "checkpoint-every" in res.stderr
    assert list(tmp_path.iterdir()) == []
