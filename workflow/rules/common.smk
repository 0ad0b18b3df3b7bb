# Shared helpers (every function of the workflow lives here): the scene, its config parts,
# source digests, run lists; the CLI as the shell function `jamflow`; the benchmarks' config.
import json
import shlex
import sys
from pathlib import Path

import pandas as pd

from jamflow.bench import cli as bcli
from jamflow.core.provenance import config_hash
from jamflow.pipeline import scenes
from snakemake.settings.types import DeploymentMethod

ROOT = Path(workflow.basedir)
SRC = ROOT / "src" / "jamflow"
R = "results/{scene}"

# The rules call the CLI as `jamflow ...`: a shell function of every job's shell prefix (so no
# rule reads a variable from outside it) that runs `python -m jamflow` with this interpreter,
# quoted (a checkout path may hold spaces or $(...)). Under --use-conda the rule's environment
# (workflow/envs/jamflow.yaml) has the locked packages but not jamflow: its python runs src/.
# The prefix also gives numba the job's threads (Snakemake exports OMP_NUM_THREADS and the BLAS
# thread counts of every job, not NUMBA_NUM_THREADS).
if DeploymentMethod.CONDA in workflow.deployment_settings.deployment_method:
    JAMFLOW = f"PYTHONPATH={shlex.quote(str(SRC.parent))} python -m jamflow"
else:
    JAMFLOW = f"{shlex.quote(sys.executable)} -m jamflow"
_BRACES = str.maketrans({"{": "{{", "}": "}}"})  # shell.prefix formats its text like a shell command
SHELL_PREFIX = (f'set -euo pipefail; export NUMBA_NUM_THREADS="$OMP_NUM_THREADS"; '
                f'jamflow() {{{{ {JAMFLOW.translate(_BRACES)} "$@"; }}}}; ')
ENV = "../envs/jamflow.yaml"  # the conda environment of each rule, relative to the rule files


def _load(scene=None):
    try:
        return scenes.load_scene(config, ROOT, scene)
    except scenes.ConfigError as exc:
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


def config_file(part):
    """The input of a stage that reads the part `part` of the scene (jamflow.pipeline.scenes.CONFIG_PARTS)."""
    return f"{R}/config/{part}.json"


def src_files(stage):
    """The source files of a stage (the import closure of what its command calls)."""
    return scenes.stage_sources(stage, SRC)


def src(stage):
    """The digest of a stage's source files (written by the stage_digest rule): one input per job
    instead of the ~25 files, which keeps the DAG of a large scene fast; it changes when a file's
    content changes, and only then."""
    return f"{R}/.sources/{stage}.sha256"



def jam_runs(wc):
    return scenes.shear_jam_runs(scene_cfg(wc))


def ensemble_params(wc):
    """{dim, n, phi} of the ensemble {ens}, looked up in the scene by its name: a job runs the
    exact phi the scene asks for (a folder name is never read back into parameters)."""
    return scenes.ensemble(scene_cfg(wc), wc.ens)


def batch_seeds(wc):
    """The seeds of the shear-jam batch {batch} of ensemble {ens}."""
    for b in scenes.jam_batches(scene_cfg(wc)):
        if b["ens"] == wc.ens and b["batch"] == wc.batch:
            return b["seeds"]
    raise ValueError(f"scene {wc.scene}: no shear-jam batch seeds{wc.batch} in ensemble {wc.ens}")


def batch_dir(scene, stage, run):
    """The folder of `stage` (runs/jam: rule shear_jam's output; prune, spectra/constructed)
    for the shear-jam batch of a run."""
    return f"results/{scene}/{stage}/{run['ens']}/seeds{run['batch']}"


def batch_file(scene, stage, run, suffix):
    """A run's file (seed<s><suffix>) inside its batch_dir."""
    return f"{batch_dir(scene, stage, run)}/seed{run['seed']}{suffix}"


def batch_dirs(stage, runs):
    """Input function: the batch folders of `stage` that hold the runs `runs(wc)`."""
    return lambda wc: sorted({batch_dir(wc.scene, stage, r) for r in runs(wc)})


def batch_files(stage, runs, suffix):
    """params: the files of the runs `runs(wc)` inside batch_dirs(stage, runs), quoted for a shell command."""
    return lambda wc: quoted(batch_file(wc.scene, stage, r, suffix) for r in runs(wc))


def quoted(paths):
    return " ".join(shlex.quote(str(p)) for p in paths)


def flow_run_list(wc):
    return scenes.flow_runs(scene_cfg(wc))


def jammed_runs(wc):
    """Runs whose outcome is 'jammed' (read after the `outcomes` checkpoint), with their batch."""
    table = pd.read_csv(checkpoints.outcomes.get(scene=wc.scene).output.csv, comment="#")
    ok = table[table.outcome == "jammed"]
    batch = {(r["ens"], r["seed"]): r["batch"] for r in jam_runs(wc)}
    return [{"ens": e, "seed": int(s), "dim": int(d), "batch": batch[(e, int(s))]}
            for e, s, d in zip(ok.ens, ok.seed, ok.dim)]


def pruned_runs(wc):
    """The jammed runs of the dimensions the scene prunes (prune.dims)."""
    dims = scene_cfg(wc)["prune"]["dims"]
    return [r for r in jammed_runs(wc) if r["dim"] in dims]


def per_flow(pattern):
    """Input function: `pattern` for every flow run of the scene."""
    def inner(wc):
        return [pattern.format(scene=wc.scene, ens=r["ens"], seed=r["seed"]) for r in flow_run_list(wc)]
    return inner


def engine_args(wc):
    eng = scene_cfg(wc).get("engine", {})
    return " ".join(f"--{k.replace('_', '-')} {shlex.quote(str(v))}" for k, v in eng.items())


def named(*keys):
    """params: 'key=path ...' for the named inputs of a figure rule."""
    return lambda wc, input: " ".join(shlex.quote(f"{k}={input[k]}") for k in keys)


def snapshot_run(wc):
    """Fig. 1a: the first jammed run of the snapshot dimension (else the first jammed run), or None."""
    runs = jammed_runs(wc)
    dim = scene_cfg(wc).get("snapshot", {}).get("dim", 2)
    pick = [r for r in runs if r["dim"] == dim] or runs
    return pick[0] if pick else None


def snapshot_named(wc, input):
    """params of fig1: its named tables and the snapshot's state file (inside input.snapshot_batch)."""
    run = snapshot_run(wc)
    snapshot = shlex.quote(f"snapshot={batch_file(wc.scene, 'runs/jam', run, '.h5')}") if run else "snapshot="
    return f"{named('pdf_table', 'stats')(wc, input)} {snapshot}"



# The benchmarks (workflow/rules/benchmarks.smk): config/benchmarks.yaml or $JAMFLOW_BENCHMARKS_CONFIG.
BENCH = "results/benchmarks"
BENCH_CONFIG = str(bcli.config_path(ROOT))
_BENCH = {}


def bench_cfg():
    """The validated benchmarks config, loaded when a benchmarks rule is first needed."""
    if not _BENCH:
        try:
            _BENCH.update(bcli.load_config(BENCH_CONFIG, ROOT))
        except scenes.ConfigError as exc:
            print(f"jamflow config error: {exc}", file=sys.stderr)
            raise SystemExit(1)
    return _BENCH


def section(name):
    """params: one section of the benchmarks config (its change reruns the rule)."""
    return lambda wc: json.dumps(bench_cfg()[name], sort_keys=True)


def scaling_point_files(wc=None):
    return [f"{BENCH}/scaling/D{p['dim']}_N{p['n']}.csv" for p in bcli.scaling_points(bench_cfg())]


def figures(name):
    return [f"{BENCH}/{name}.{ext}" for ext in ("md", "pdf", "png")]
