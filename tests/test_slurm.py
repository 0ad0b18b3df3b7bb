"""The SLURM profile against a real SLURM (opt-in: `tools/slurm-local.sh start`, then
`pytest --run-slurm tests/test_slurm.py`, or `make test-slurm`): the smoke scene submitted
through sbatch gives the local run's outputs (state files bitwise, tables equal), and a run
whose jobs are cancelled with scancel mid-way is finished by the rerun; a run cut by its job's
time limit continues from its checkpoint in the job Snakemake resubmits."""
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from test_workflow import ROOT, _copy_repo, _snakemake

SLURM_FLAGS = ("--profile", "profiles/slurm", "--slurm-status-command", "squeue",
               "--slurm-init-seconds-before-status-checks", "5")
"""No accounting database on the local SLURM: the plugin queries job states with squeue."""

pytestmark = pytest.mark.slurm


def _repo(dest: Path) -> Path:
    repo = _copy_repo(dest)
    (repo / ".venv").symlink_to(Path(sys.executable).parents[1], target_is_directory=True)
    return repo


def _compare(a: Path, b: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(ROOT / "tools" / "compare_results.py"), str(a), str(b)],
                          capture_output=True, text=True)


@pytest.fixture(scope="module")
def slurm_up():
    if shutil.which("sinfo") is None or subprocess.run(["sinfo"], capture_output=True).returncode:
        pytest.fail("no SLURM: start one with tools/slurm-local.sh start")


@pytest.fixture(scope="module")
def local_smoke(tmp_path_factory, slurm_up):
    repo = _repo(tmp_path_factory.mktemp("local"))
    _snakemake(repo, "--config", "scene=smoke")
    return repo / "results" / "smoke"


def test_smoke_scene_through_sbatch_equals_the_local_run(tmp_path, local_smoke):
    repo = _repo(tmp_path / "slurm")
    proc = _snakemake(repo, *SLURM_FLAGS, "--config", "scene=smoke", python=repo / ".venv" / "bin" / "python")
    assert "has been submitted with SLURM jobid" in proc.stdout + proc.stderr
    compared = _compare(local_smoke, repo / "results" / "smoke")
    assert compared.returncode == 0, compared.stdout


def test_jobs_cancelled_mid_run_are_finished_by_the_rerun(tmp_path, local_smoke):
    """The controller stopped (SIGTERM) and every job of it scancelled mid-run: the rerun
    (the profile has rerun-incomplete) finishes the scene with the local run's outputs. (A job
    scancelled while the controller runs is resubmitted by it: the profile's retries.)"""
    import signal

    repo = _repo(tmp_path / "cancelled")
    python = repo / ".venv" / "bin" / "python"
    command = [str(python), "-m", "snakemake", "--cores", "2", *SLURM_FLAGS, "--config", "scene=smoke"]
    proc = subprocess.Popen(command, cwd=repo, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    runs = repo / "results" / "smoke" / "runs" / "jam"
    deadline = time.time() + 300
    while time.time() < deadline and not list(runs.rglob("*.h5")):
        time.sleep(1)  # until the first runs have finished, so that some remain to cancel
    proc.send_signal(signal.SIGTERM)
    subprocess.run(["scancel", "--user", "root"], check=True)
    proc.wait(timeout=300)
    assert not (repo / "results" / "smoke" / "summary.json").exists(), "nothing was left to cancel"
    _snakemake(repo, "--unlock", "--config", "scene=smoke")
    _snakemake(repo, *SLURM_FLAGS, "--config", "scene=smoke", python=python)
    compared = _compare(local_smoke, repo / "results" / "smoke")
    assert compared.returncode == 0, compared.stdout


SLOW_RUN = """\
description: one 3D N = 256 shear-jam run of ~2-3 CPU min, to outlast a 1-minute SLURM time limit
shear_jam:
  ensembles:
    - {dim: 3, n: 256, phi: 0.61, seeds: [1]}
  min_strain: 2.0
  max_strain: 6.0
"""
SLOW_TARGET = "results/slowrun/runs/jam/D3_N256_phi0.61/seeds1-1"


def _slow_scene(repo: Path) -> Path:
    smoke = (repo / "config" / "scenes" / "smoke.yaml").read_text()
    rest = smoke[smoke.index("snapshot:"):]  # the smoke scene's analysis sections
    (repo / "config" / "scenes" / "slowrun.yaml").write_text(SLOW_RUN + rest)
    return repo


def test_a_run_cut_by_its_time_limit_continues_in_its_next_job(tmp_path, slurm_up, monkeypatch):
    """One run of ~2-3 CPU minutes under a 1-minute SLURM time limit (SIGTERM, then SIGKILL):
    each job continues from the checkpoint of the one before (JAMFLOW_CHECKPOINT_EVERY = 5 CPU s),
    Snakemake resubmits it (retries), and the state file equals a local, uninterrupted run's."""
    from test_runs_robustness import assert_same_state_file

    monkeypatch.setenv("JAMFLOW_CHECKPOINT_EVERY", "5")
    local = _slow_scene(_repo(tmp_path / "local"))
    _snakemake(local, SLOW_TARGET, "--config", "scene=slowrun")
    wall = float((local / "results/slowrun/benchmarks/jam/D3_N256_phi0.61/seeds1-1.tsv").read_text()
                 .splitlines()[1].split("\t")[0])  # Snakemake's benchmark: s (wall), the first column
    assert wall > 90, f"the run took {wall:.0f} s: too short to be cut by a 1-minute limit"
    slurm = _slow_scene(_repo(tmp_path / "slurm"))
    python = slurm / ".venv" / "bin" / "python"
    proc = subprocess.run([str(python), "-m", "snakemake", "--cores", "2", *SLURM_FLAGS,
                           SLOW_TARGET, "--set-resources", "shear_jam:runtime=1", "--config", "scene=slowrun"],
                          cwd=slurm, capture_output=True, text=True, timeout=1500)
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0, log[-3000:]
    assert log.count("Trying to restart job") >= 1, log[-3000:]
    assert not (slurm / (SLOW_TARGET + ".partial")).exists()  # the work folder, with its checkpoints
    assert_same_state_file(local / SLOW_TARGET / "seed1.h5", slurm / SLOW_TARGET / "seed1.h5")
