# Shared helpers: scene config file, numba warm-up, run lists (the checkpoint gate lives in runs.smk).
import json

import pandas as pd

R = "results/{scene}"


def jam_runs(wc):
    return wfc.shear_jam_runs(scene_cfg(wc))


def flow_run_list(wc):
    return wfc.flow_runs(scene_cfg(wc))


def jammed_runs(wc):
    """Runs whose outcome is 'jammed' (read after the `outcomes` checkpoint)."""
    table = pd.read_csv(checkpoints.outcomes.get(scene=wc.scene).output.csv, comment="#")
    ok = table[table.outcome == "jammed"]
    return [{"ens": e, "seed": int(s), "dim": int(d)} for e, s, d in zip(ok.ens, ok.seed, ok.dim)]


def per_jammed(pattern):
    """Input function: `pattern` (with {scene}, {ens}, {seed}) for every jammed run."""
    def inner(wc):
        return [pattern.format(scene=wc.scene, ens=r["ens"], seed=r["seed"]) for r in jammed_runs(wc)]
    return inner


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
