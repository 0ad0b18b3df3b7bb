"""The Snakemake workflow: DAG per scene (dry runs), a corrupt config gives one clear
error, and the smoke scene end to end in a temporary copy of the repository
(results/ of the checkout is never touched)."""
from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[1]
SNAKEMAKE = Path(sys.executable).with_name("snakemake")
COPY = ("Snakefile", "config", "workflow", "profiles", "src")


def _copy_repo(dest: Path) -> Path:
    dest.mkdir(parents=True, exist_ok=True)
    for name in COPY:
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, dest / name, ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
        else:
            shutil.copy2(src, dest / name)
    return dest


def _snakemake(workdir: Path, *args, check=True, python: Path | None = None) -> subprocess.CompletedProcess:
    """Snakemake in workdir (through ``python -m snakemake`` when given: the rules then run that
    interpreter, whose path may need quoting)."""
    command = [str(python), "-m", "snakemake"] if python else [str(SNAKEMAKE)]
    proc = subprocess.run([*command, "--cores", "2", *args], cwd=workdir, capture_output=True, text=True,
                          timeout=600)
    if check and proc.returncode != 0:
        raise AssertionError(f"snakemake {' '.join(args)} failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")
    return proc


def _job_counts(text: str) -> dict:
    """{rule: count} from the job stats table of a dry run."""
    counts = {}
    block = text.split("Job stats:", 1)[1] if "Job stats:" in text else ""
    for line in block.splitlines():
        m = re.match(r"^(\w+)\s+(\d+)\s*$", line.strip())
        if m and m.group(1) != "total":
            counts[m.group(1)] = int(m.group(2))
        elif line.strip().startswith("total"):
            break
    return counts


def _dry(workdir: Path, *args) -> dict:
    proc = _snakemake(workdir, "-n", *args)
    return _job_counts(proc.stdout + proc.stderr)


@pytest.fixture(scope="module")
def repo(tmp_path_factory):
    return _copy_repo(tmp_path_factory.mktemp("wf"))


@pytest.mark.parametrize("scene", ["smoke", "default", "large", "paper"])
def test_dag_of_each_scene(repo, scene):
    from jamflow.pipeline import scenes

    cfg = scenes.load_scene({"scene": scene}, ROOT)
    counts = _dry(repo, "--config", f"scene={scene}")
    assert counts["shear_jam"] == len(scenes.jam_batches(cfg))  # one job per batch of runs_per_job seeds
    assert counts["flow_run"] == len(scenes.flow_runs(cfg))
    assert counts["flow_analysis"] == counts["spectra_flow"] == counts["flow_run"]
    for rule in ("outcomes", "warm_numba", "fig1", "fig2", "fig3", "fig4", "table1", "summary", "fits",
                 "jamming_strains", "fig_jamming_strains", "finite_size", "fig_finite_size"):
        assert counts[rule] == 1, rule
    # pruning waits for the outcomes checkpoint: not in the DAG before the runs exist
    assert "prune" not in counts


def test_benchmarks_target_builds(repo):
    # its rules name their sources through stage_sources too (a hand-written list of moved files
    # broke this DAG once)
    counts = _dry(repo, "benchmarks", "--config", "scene=smoke")
    assert {"bench_accuracy", "bench_solver", "precision"} <= set(counts), counts


def test_figure_target_pulls_only_what_it_needs(repo):
    counts = _dry(repo, "results/smoke/fig3.pdf")
    assert "spectra_flow" not in counts and "agg_dos" not in counts
    assert "fig1" not in counts and "table1" not in counts
    assert counts["fig3"] == 1 and counts["flow_analysis"] == 2


@pytest.mark.parametrize("scene_text, expected", [
    ("shear_jam: {ensembles: [], min_strain: 0, max_strain: 1}\nbogus_key: 1\n", "bogus_key"),
    ("shear_jam: {ensembles: [{dim: 2, n: 32, phi: 0.95, seeds: [1]}], min_strain: 0, max_strain: 1}\n", "impossible"),
    ("shear_jam: {ensembles: [{dim: 2, n: 32, phi: 0.8, seeds: [1]}], min_strain: 0, max_strain: one}\n",
     "max_strain"),
])
def test_corrupt_config_gives_one_clear_error(tmp_path, scene_text, expected):
    repo = _copy_repo(tmp_path)
    smoke = (repo / "config/scenes/smoke.yaml").read_text()
    # replace the shear_jam block of the smoke scene by the corrupt text
    rest = re.sub(r"(?ms)^shear_jam:.*?(?=^\w)", "", smoke)
    (repo / "config/scenes/broken.yaml").write_text(scene_text + rest)
    proc = _snakemake(repo, "-n", "--config", "scene=broken", check=False)
    assert proc.returncode != 0
    lines = [line for line in (proc.stdout + proc.stderr).splitlines() if "jamflow config error" in line]
    assert len(lines) == 1, proc.stdout + proc.stderr
    assert expected in lines[0] and "broken.yaml" in lines[0]
    assert "Traceback" not in proc.stderr


def test_unknown_scene(repo):
    proc = _snakemake(repo, "-n", "--config", "scene=nope", check=False)
    assert proc.returncode != 0 and "unknown scene 'nope'" in proc.stdout + proc.stderr


@pytest.mark.smoke
def test_smoke_scene_end_to_end(tmp_path):
    # a checkout whose path holds a space and a command substitution, with its venv inside: every
    # interpolated path of the rules' shell commands must be quoted (nothing may run `touch`)
    repo = _copy_repo(tmp_path / "My Projects $(touch PWNED)")
    (repo / ".venv").symlink_to(Path(sys.executable).parents[1], target_is_directory=True)
    python = repo / ".venv" / "bin" / "python"
    t0 = time.perf_counter()
    _snakemake(repo, "--config", "scene=smoke", python=python)
    wall = time.perf_counter() - t0
    out = repo / "results" / "smoke"
    print(f"smoke scene wall time: {wall:.1f} s")  # reported, not asserted: it depends on the machine's load
    for k in range(1, 5):
        for ext in ("pdf", "png"):
            assert (out / f"fig{k}.{ext}").stat().st_size > 1000
    from matplotlib.image import imread

    assert imread(out / "fig3.png").ndim == 3
    t1 = pd.read_csv(out / "table1.csv", comment="#")
    assert {"scaling", "theta", "predicted_theta", "predicted_theta0", "measured", "ci_low", "ci_high",
            "paper_observed"} <= set(t1.columns)
    assert len(t1) == 6 and {"theta_route", "measured_rma", "measured_constructed"} <= set(t1.columns)
    md = (out / "table1.md").read_text()
    assert "provenance" in md
    for section in ("theta three ways", "f* by the collapse", "against their window's upper edge", "onset threshold",
                    "Where the flows sit"):
        assert section in md, section
    assert (out / "table1.tex").read_text().startswith("% provenance")
    summary = json.loads((out / "summary.json").read_text())
    counts = summary["counts"]
    assert summary["flow_jammed"]["runs"] == 2  # the flow runs, and which of them shear-jammed
    assert counts["total"] == 4
    assert counts["jammed"] + counts["jammed_early"] + counts["unjammed"] + counts["failed"] == 4
    assert counts["jammed_early"] >= 1  # smoke seed 1 jams before min_strain: recorded, not dropped
    # the worst numerics of the scene's runs: overlaps within overlap_tol, forces at rounding
    for kind in ("shear_jam", "flow"):
        worst = summary["numerics"][kind]
        assert worst["max_overlap"] < 1e-7 and worst["kkt_backward"] < 1e-8
    prov = summary["provenance"]
    assert prov["jamflow_version"] and prov["git_commit"] and prov["config_hash"] and prov["seeds"]["shear_jam"]
    outcomes = pd.read_csv(out / "tables/outcomes.csv", comment="#")
    assert set(outcomes.outcome) <= {"jammed", "jammed_early", "unjammed", "failed"}
    strains = pd.read_csv(out / "tables/jamming_strains.csv", comment="#")
    assert strains.runs.sum() == counts["total"] and strains.count_jammed.sum() == counts["jammed"]
    assert len(strains) == outcomes.ens.nunique()  # one row per ensemble, whatever phi each run reached
    fractions = strains[[f"fraction_{o}" for o in ("jammed_early", "jammed", "unjammed", "failed")]].sum(axis=1)
    assert np.allclose(fractions, 1.0) and (out / "jamming_strains.pdf").stat().st_size > 1000
    sizes = pd.read_csv(out / "finite_size.csv", comment="#")
    assert {"theta", "mu*"} <= set(sizes.quantity) and (out / "finite_size.pdf").stat().st_size > 1000
    pruned = sorted(p.stem for p in (out / "prune").rglob("*.csv"))
    assert len(pruned) == counts["jammed"]  # only 'jammed' states go downstream
    constructed = pd.read_csv(out / "tables/constructed.csv", comment="#")
    assert {"state", "m", "delta_z", "p", "omega_min", "rayleigh_bound"} <= set(constructed.columns)
    flow = pd.read_csv(out / "tables/flow.csv", comment="#")
    assert {"state", "phi", "p", "z", "delta_z", "omega_min"} <= set(flow.columns)

    assert not list(tmp_path.rglob("PWNED")), "a path in a shell command was not quoted"
    # every run and analysis job's CPU time and peak memory, measured by Snakemake (benchmark:)
    usage = pd.concat([pd.read_csv(f, sep="\t") for f in (out / "benchmarks").rglob("*.tsv")])
    assert len(usage) == 4 + 2 + 2 + 2 + 3 + 3 and (usage.max_rss > 50).all()

    report = _snakemake(repo, "--config", "scene=smoke", "--report", str(out / "report.html"))
    assert report.returncode == 0 and (out / "report.html").stat().st_size > 10000

    # nothing to do on a second run; a figure target after removing derived files runs no spectrum
    again = _snakemake(repo, "-n", "--config", "scene=smoke")
    assert "Nothing to be done" in again.stdout + again.stderr
    # a scene key reruns only the stages that read it (jamflow.pipeline.scenes.CONFIG_PARTS): the
    # description only summary.json (its provenance is the whole scene), spectra.delta the density
    # of states and what shows it, never the runs, the force aggregations or the scaling fits
    scene_file = repo / "config" / "scenes" / "smoke.yaml"
    scene_text = scene_file.read_text()
    for old, new, planned in (("Tiny 2D systems", "Small 2D systems", {"scene_config", "summary"}),
                              ("delta: 0.35", "delta: 0.4", {"scene_config", "config_part", "agg_dos", "fig2",
                                                             "table1", "summary"})):
        assert scene_text.count(old) == 1, old
        scene_file.write_text(scene_text.replace(old, new))
        counts = _dry(repo, "--config", "scene=smoke")
        assert set(counts) - {"all"} == planned, (new, counts)
    scene_file.write_text(scene_text)
    for path in ("fig3.pdf", "tables/fits.json", "tables/dos_constructed.csv"):
        (out / path).unlink()
    counts = _dry(repo, "results/smoke/fig3.pdf")
    assert set(counts) == {"fits", "fig3"}, counts

    # an edit (new content: Snakemake compares checksums, a bare touch reruns nothing) reruns the
    # stages that import the module, and only those: forces.py -> the force aggregations and their
    # figures, not the runs; the factor -> the runs and everything after them
    forces = repo / "src" / "jamflow" / "analysis" / "forces.py"
    forces.write_text(forces.read_text() + "\n# an edit\n")
    counts = _dry(repo, "--config", "scene=smoke")
    assert {"agg_jammed_forces", "agg_flow_forces", "fig1", "fig4"} <= set(counts), counts
    assert "shear_jam" not in counts and "flow_run" not in counts, counts
    factor = repo / "src" / "jamflow" / "linalg" / "factor.py"
    factor.write_text(factor.read_text() + "\n# an edit\n")
    counts = _dry(repo, "--config", "scene=smoke")
    assert counts["shear_jam"] == 4 and counts["flow_run"] == 2, counts



def test_stage_sources_cover_what_each_stage_imports(tmp_path):
    """Editing any module a stage imports (directly or not, at module level or inside a
    function) must rerun that stage: checked with the standard library's modulefinder,
    which reads the bytecode of every function, against workflow_config's own closure."""
    from modulefinder import ModuleFinder
    from pathlib import Path

    from jamflow.pipeline.scenes import STAGE_ENTRIES, stage_sources

    src = Path(__file__).resolve().parents[1] / "src" / "jamflow"
    for stage, entries in STAGE_ENTRIES.items():
        script = tmp_path / f"{stage}.py"
        script.write_text("".join(f"import jamflow.{name[:-3].replace('/', '.')}\n" for name in entries))
        finder = ModuleFinder(path=[str(src.parent)])  # third-party modules are not followed
        finder.run_script(str(script))
        found = {Path(m.__file__).relative_to(src).as_posix() for name, m in finder.modules.items()
                 if name.startswith("jamflow") and m.__file__}
        listed = {Path(p).relative_to(src).as_posix() for p in stage_sources(stage, src)}
        assert found <= listed, f"stage {stage} misses {sorted(found - listed)}"
    # what the hand-written lists of 33b56a5 missed: forces.py (called by the aggregation) and, for
    # the runs, a module imported as `from . import x` (sparse_ldl then, the kernels now)
    assert "analysis/forces.py" in {Path(p).relative_to(src).as_posix() for p in stage_sources("aggregate", src)}
    assert {"linalg/factor_kernels.py", "linalg/cholmod_kernels.py"} <= {
        Path(p).relative_to(src).as_posix() for p in stage_sources("runs", src)}
