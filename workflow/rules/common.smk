# Shared helpers: scene config file, numba warm-up, run lists (the checkpoint gate lives in runs.smk).
import json

import pandas as pd

R = "results/{scene}"


def jam_runs(wc):
    return wfc.shear_jam_runs(scene_cfg(wc))


def ensemble_params(wc):
    """{dim, n, phi} of the ensemble {ens}, looked up in the scene by its name: a job runs the
    exact phi the scene asks for (a folder name is never read back into parameters)."""
    return wfc.ensemble(scene_cfg(wc), wc.ens)


def batch_seeds(wc):
    """The seeds of the shear-jam batch {batch} of ensemble {ens}."""
    for b in wfc.jam_batches(scene_cfg(wc)):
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
    return wfc.flow_runs(scene_cfg(wc))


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


# Snakemake does not set NUMBA_NUM_THREADS: every rule that runs numba / BLAS starts with this.
NUMBA_ENV = ("export NUMBA_NUM_THREADS={threads} OMP_NUM_THREADS={threads} OPENBLAS_NUM_THREADS={threads} "
             "MKL_NUM_THREADS={threads}; ")


rule scene_config:
    """The validated scene as JSON (input of every output that records provenance)."""
    output: R + "/config.json"
    params:
        digest=lambda wc: config_hash(scene_cfg(wc)),
        scene=lambda wc: json.dumps(scene_cfg(wc), sort_keys=True),
    localrule: True
    # a shell command, not a run: block (Snakemake runs those through an unquoted interpreter path)
    shell: "{JF} workflow write-json --out {output:q} --json {params.scene:q}"


rule stage_digest:
    """sha256 of a stage's source files (names within the package and contents)."""
    input: lambda wc: src_files(wc.stage)
    output: R + "/.sources/{stage}.sha256"
    localrule: True
    shell: "{JF} workflow digest --out {output:q} {input:q}"


rule warm_numba:
    """Compile the numba kernels once (cache=True) before parallel jobs race to compile them."""
    output: touch(R + "/.numba_warm")
    log: R + "/logs/warm_numba.log"
    threads: 1
    shell: "{JF} workflow warm > {log:q} 2>&1"
