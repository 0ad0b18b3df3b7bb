# jamflow workflow: `snakemake --cores 2` regenerates results/<scene>/ (scene from config/config.yaml).
# Rules are thin: they call the `jamflow` CLI (python -m jamflow ...); the science lives in src/jamflow.
import os
import shlex
import sys
from pathlib import Path


sys.path.insert(0, str(Path(workflow.basedir) / "src"))
from jamflow.core.provenance import config_hash
from jamflow.pipeline import scenes as wfc

configfile: "config/config.yaml"

# One HDF5 file per job; readers tolerate shared file systems without locking.
os.environ.setdefault("HDF5_USE_FILE_LOCKING", "FALSE")

ROOT = Path(workflow.basedir)
SRC = ROOT / "src" / "jamflow"
PY = sys.executable
JF = f"{shlex.quote(PY)} -m jamflow"  # quoted: a checkout path may hold spaces or $(...)


def _load(scene=None):
    try:
        return wfc.load_scene(config, ROOT, scene)
    except wfc.ConfigError as exc:
        print(f"jamflow config error: {exc}", file=sys.stderr)
        raise SystemExit(1)


SCENE = _load()
_SCENES = {SCENE["scene"]: SCENE}


def scene_cfg(wildcards):
    """Validated config of the scene named by the {scene} wildcard."""
    name = wildcards.scene
    if name not in _SCENES:
        _SCENES[name] = _load(name)
    return _SCENES[name]


def src_files(stage):
    """The source files of a stage (the import closure of what its command calls)."""
    return wfc.stage_sources(stage, SRC)


def src(stage):
    """The digest of a stage's source files (rule stage_digest): one input per job instead of
    the ~25 files, which keeps the DAG of a large scene fast; it changes when a file's content
    changes, and only then."""
    return f"{R}/.sources/{stage}.sha256"


wildcard_constraints:
    scene=r"[A-Za-z0-9_-]+",
    ens=r"D[23]_N\d+_phi[0-9.e-]+",  # jamflow.pipeline.scenes.ENSEMBLE_PATTERN
    seed=r"\d+",
    batch=r"\d+-\d+",
    stage=r"[a-z_]+",

include: "workflow/rules/common.smk"
include: "workflow/rules/runs.smk"
include: "workflow/rules/prune.smk"
include: "workflow/rules/spectra.smk"
include: "workflow/rules/flow.smk"
include: "workflow/rules/aggregate.smk"
include: "workflow/rules/figures.smk"
include: "workflow/rules/table.smk"
include: "workflow/rules/report.smk"
include: "workflow/rules/benchmarks.smk"
include: "workflow/rules/stress.smk"


rule all:
    default_target: True
    input:
        expand("results/{scene}/{name}", scene=SCENE["scene"],
               name=["fig1.pdf", "fig2.pdf", "fig3.pdf", "fig4.pdf", "table1.csv", "summary.json",
                     "jamming_strains.pdf", "finite_size.pdf", "finite_size.md"]),
