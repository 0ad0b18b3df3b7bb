"""Shear-jam batches (jamflow.pipeline.batches): several seeds in one process, one folder."""
import argparse
import json
import subprocess
import sys
from pathlib import Path

import pytest

from jamflow.pipeline import scenes
from jamflow.pipeline.batches import run_batch
from test_runs_robustness import assert_same_state_file

RUN = ["--dim", "2", "--n", "16", "--phi", "0.78", "--min-strain", "0", "--max-strain", "0.3"]


def _batch(folder, seeds, *extra, run=RUN):
    cmd = [sys.executable, "-m", "jamflow", "workflow", "jam-batch", "--dir", str(folder), "--seeds", seeds,
           *run, *extra]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300)


def test_a_batch_holds_what_single_runs_give(tmp_path):
    """Each seed of a batch: the state file and outcome of `workflow run` of that seed alone."""
    folder = tmp_path / "D2_N16_phi0.78" / "seeds5-6"
    proc = _batch(folder, "5,6")
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in folder.iterdir()) == ["seed5.h5", "seed5.json", "seed6.h5", "seed6.json"]
    assert not (tmp_path / "D2_N16_phi0.78" / "seeds5-6.partial").exists()
    for seed in (5, 6):
        alone = tmp_path / f"alone{seed}.h5"
        cmd = [sys.executable, "-m", "jamflow", "workflow", "run", "--outcome", str(alone.with_suffix(".json")),
               "shear-jam", "--seed", str(seed), "--out", str(alone), *RUN]
        assert subprocess.run(cmd, capture_output=True, text=True, timeout=300).returncode == 0
        assert_same_state_file(alone, folder / f"seed{seed}.h5")
        ours = json.loads((folder / f"seed{seed}.json").read_text())
        theirs = json.loads(alone.with_suffix(".json").read_text())
        assert {k: v for k, v in ours.items() if k != "wall_seconds"} == {
            k: v for k, v in theirs.items() if k != "wall_seconds"}
        assert ours["seed"] == seed


def test_an_existing_batch_folder_is_refused(tmp_path):
    folder = tmp_path / "seeds1-1"
    folder.mkdir()
    proc = _batch(folder, "1")
    assert proc.returncode != 0
    assert "exists" in proc.stderr and "Traceback" not in proc.stderr


def _namespace(folder, seeds, **request):
    return argparse.Namespace(dir=str(folder), seeds=seeds, kind="shear-jam", dim=2, n=16, phi=0.78, **request)


def test_a_crashed_batch_continues_from_its_work_folder(tmp_path):
    """A batch whose second run crashes: its folder does not appear, the first run stays in
    the work folder, and the same request finishes the batch without making it again."""
    folder, work = tmp_path / "seeds1-2", tmp_path / "seeds1-2.partial"
    made = []

    def run_one(args, out, outcome, crash_at=None):
        if args.seed == crash_at:
            raise KeyboardInterrupt  # as a kill would end it: nothing recorded
        made.append(args.seed)
        Path(out).write_text(f"state {args.seed}")
        Path(outcome).write_text(json.dumps({"seed": args.seed}))

    with pytest.raises(KeyboardInterrupt):
        run_batch(_namespace(folder, [1, 2], max_strain=1.0), lambda *a: run_one(*a, crash_at=2))
    assert not folder.exists() and (work / "seed1.json").is_file()
    assert run_batch(_namespace(folder, [1, 2], max_strain=1.0), run_one) == (1, 1)
    assert made == [1, 2]
    assert sorted(p.name for p in folder.iterdir()) == ["seed1.h5", "seed1.json", "seed2.h5", "seed2.json"]
    assert not work.exists()


def test_a_work_folder_of_another_request_is_discarded(tmp_path):
    folder, work = tmp_path / "seeds3-3", tmp_path / "seeds3-3.partial"
    work.mkdir()
    (work / "batch.json").write_text(json.dumps({"max_strain": 99}))
    (work / "seed3.json").write_text("{}")  # a finished run of the other request
    proc = _batch(folder, "3")
    assert proc.returncode == 0, proc.stderr
    assert "1 runs made, 0 kept" in proc.stdout
    assert json.loads((folder / "seed3.json").read_text())["seed"] == 3


def test_scene_batches_cover_every_seed_once():
    cfg = {"shear_jam": {"runs_per_job": 4, "ensembles": [
        {"dim": 3, "n": 64, "phi": 0.62, "seeds": {"first": 1, "count": 10}},
        {"dim": 2, "n": 32, "phi": 0.8, "seeds": [7, 3, 9]}]}}
    batches = scenes.jam_batches(cfg)
    assert [b["batch"] for b in batches] == ["1-4", "5-8", "9-10", "7-9"]
    assert [b["seeds"] for b in batches][-1] == [7, 3, 9]
    runs = scenes.shear_jam_runs(cfg)
    assert [(r["ens"], r["seed"]) for r in runs] == (
        [("D3_N64_phi0.62", s) for s in range(1, 11)] + [("D2_N32_phi0.8", s) for s in (7, 3, 9)])
    assert scenes.ensemble_of("results/x/runs/jam/D3_N64_phi0.62/seeds1-4/seed2.json") == "D3_N64_phi0.62"


def test_a_batch_analysis_sees_the_jammed_runs_only(tmp_path):
    """prune-batch hands each jammed run (and only those) of a batch folder to the analysis,
    with its outputs in the output folder, which appears whole at the end."""
    from jamflow.pipeline.batches import analyse_batch

    batch = tmp_path / "runs" / "seeds1-3"
    batch.mkdir(parents=True)
    for seed, outcome in ((1, "jammed"), (2, "unjammed"), (3, "jammed")):
        (batch / f"seed{seed}.json").write_text(json.dumps({"outcome": outcome}))
    seen = []

    def call(args):
        seen.append((Path(args.file).name, Path(args.out).name, Path(args.spectra_out).name))
        Path(args.out).write_text("table")
        return "ok"

    out = tmp_path / "prune" / "seeds1-3"
    args = argparse.Namespace(batch=str(batch), dir=str(out), spectra=True)
    assert analyse_batch(args, call) == 2
    assert seen == [("seed1.h5", "seed1.csv", "seed1.h5"), ("seed3.h5", "seed3.csv", "seed3.h5")]
    assert sorted(p.name for p in out.iterdir()) == ["seed1.csv", "seed3.csv"]
    with pytest.raises(ValueError, match="exists"):
        analyse_batch(args, call)
