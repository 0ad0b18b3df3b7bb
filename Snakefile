# jamflow workflow: `snakemake --cores 2` regenerates results/<scene>/ (scene from config/config.yaml).
# Rules are thin: they call the `jamflow` CLI (python -m jamflow ...); the science lives in src/jamflow.
# Every rule's software: workflow/envs/jamflow.yaml (see there); helpers: workflow/rules/common.smk.
import os
import sys
from pathlib import Path


sys.path.insert(0, str(Path(workflow.basedir) / "src"))

configfile: "config/config.yaml"

# One HDF5 file per job; readers tolerate shared file systems without locking.
os.environ.setdefault("HDF5_USE_FILE_LOCKING", "FALSE")

include: "workflow/rules/common.smk"

shell.prefix(SHELL_PREFIX)

wildcard_constraints:
    scene=r"[A-Za-z0-9_-]+",
    ens=r"D[23]_N\d+_phi[0-9.e-]+",  # jamflow.pipeline.scenes.ENSEMBLE_PATTERN
    seed=r"\d+",
    batch=r"\d+-\d+",
    stage=r"[a-z_]+",

include: "workflow/rules/setup.smk"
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
